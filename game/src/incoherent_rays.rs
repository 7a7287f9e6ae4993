//! The incoherent rays `game bench rays` times beside the camera and shadow rays:
//! the glass and metal paths that the Whitted integrator traces after the
//! camera rays' first hits, and the photon rays of one light sample of a bake. Both
//! come from the engine's own code (the integrator's and the baker's ray recorders),
//! packet by packet in the order they trace them.

use std::path::Path;
use std::sync::Mutex;

use anyhow::{Context, Result};
use engine::caustics::{BakeSettings, photon_ray_packets};
use engine::import::{ObjectKind, SceneDescription};
use engine::prelude::*;
use engine::render::integrators::{Integrator, WhittedIntegrator};
use engine::render::{MAX_PACKET_RAYS, MeshBvh, RaysOnConvex, RenderScene};
use glam::{Vec3, Vec3A};

/// Photons per light sample when recording a bake's rays: a quarter of the default
/// bake's, enough for a stable rate.
const RECORDED_PHOTONS: u64 = 65_536;

/// Rays as `(origin, direction)`, in the packets they were traced in.
pub type RayPackets = Vec<Vec<(Vec3A, Vec3A)>>;

/// A packet of the integrator's rays, with the convex instances its rays start on.
pub struct PathPacket {
    /// `(origin, direction)`, world space.
    pub rays: Vec<(Vec3A, Vec3A)>,
    /// As [`RenderScene::intersect_packet_from_convex`] is given them.
    pub convex: Vec<RaysOnConvex>,
}

/// The packets of rays after the camera rays that the Whitted integrator of `settings`
/// traces for the camera-ray packets `blocks` (world space; reflected and refracted rays
/// of glass and metal, generation by generation, in packets of up to
/// [`MAX_PACKET_RAYS`]).
pub fn specular_path_packets(
    scene: &RenderScene,
    blocks: &[Vec<(Vec3A, Vec3A)>],
    settings: &RenderSettings,
) -> Vec<PathPacket> {
    let packets = Mutex::new(Vec::new());
    let record = |rays: &[(Vec3A, Vec3A)], convex: &[RaysOnConvex]| {
        if let Ok(mut packets) = packets.lock() {
            packets.push(PathPacket {
                rays: rays.to_vec(),
                convex: convex.to_vec(),
            });
        }
    };
    let integrator = WhittedIntegrator {
        max_depth: settings.max_depth,
        background: settings.background,
        photon_map: None,
        pixel_spread: 0.0,
        ray_recorder: Some(&record),
    };
    let mut radiance = [Vec3::ZERO; MAX_PACKET_RAYS];
    // One block after the other: the packets come in the blocks' order.
    for block in blocks {
        integrator.radiance_packet(scene, block, &mut radiance[..block.len()]);
    }
    packets.into_inner().unwrap_or_default()
}

/// A bake's photon rays on one mesh, in the mesh's frame.
pub struct PhotonRays {
    /// The object the photons were shot at.
    pub object: String,
    /// The mesh's triangles (mesh frame), for Embree.
    pub triangles: Vec<[Vec3; 3]>,
    /// The mesh's BVH, as the bake builds it.
    pub bvh: MeshBvh,
    /// The rays, in the bake's packets.
    pub packets: RayPackets,
}

/// The photon rays of one light sample of the bake of the scene's glass or metal mesh
/// with the most triangles (the model's bake settings at [`RECORDED_PHOTONS`] photons),
/// the light arriving from `to_light` (world); `None` when the scene has no such mesh.
pub fn photon_rays(path: &Path, description: &SceneDescription, to_light: Vec3A) -> Result<Option<PhotonRays>> {
    let largest = description
        .objects
        .iter()
        .filter_map(|object| match object.kind {
            ObjectKind::Mesh { mesh, material } => {
                let material = description.materials[material].material;
                material
                    .is_specular()
                    .then_some((object, &description.meshes[mesh].mesh, material))
            }
            _ => None,
        })
        .max_by_key(|(_, mesh, _)| mesh.triangles.len());
    let Some((object, mesh, material)) = largest else {
        return Ok(None);
    };
    let settings = BakeSettings {
        photons_per_sample: RECORDED_PHOTONS,
        ..BakeSettings::for_model(path)?
    };
    let local_to_light = object.world.inverse().transform_vector3a(to_light);
    let bvh = MeshBvh::build(std::sync::Arc::new(mesh.clone()));
    let packets = photon_ray_packets(&bvh, material, &settings, local_to_light)
        .with_context(|| format!("recording the photon rays of '{}'", object.name))?;
    let triangles = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| mesh.positions[i as usize]))
        .collect();
    Ok(Some(PhotonRays {
        object: object.name.clone(),
        triangles,
        bvh,
        packets,
    }))
}
