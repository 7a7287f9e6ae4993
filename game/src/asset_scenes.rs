//! The paper's scenes as glTF, generated (never hand-edited) by `game make-assets`:
//! a glass sphere, a glass cube, a glass triangular prism, a polished metal ring and
//! the Stanford bunny in glass (Loop-subdivided twice to 58,784 triangles), each on a
//! checkered diffuse floor with a camera and a directional light; a glass ball over a
//! fractal terrain; a showcase of several moving emitters at once; a building
//! (colonnade, wall, fountain) like the paper's fourth scene; and the glass sphere on a
//! floor of textured flagstones (a PNG base-colour texture). Objects float 1 cm above
//! the floor: a face lying exactly in the floor plane would z-fight with it.

use std::f32::consts::PI;
use std::path::Path;

use anyhow::{Context, Result};
use engine::export::{ExportObject, ExportScene, ExportTexture, write_glb};
use engine::geometry::{Mesh, TerrainSettings, heightfield, loop_subdivide, parse_obj, shapes, terrain_height};
use engine::scene::{DirectionalLight, KeyframeAnimation, KeyframeInterpolation, KeyframeTrack, Material, Transform};
use glam::{Quat, Vec2, Vec3};

use crate::tile_texture::tile_texture_png;

/// Clear glass, index 1.5.
const GLASS: Material = Material::Dielectric {
    ior: 1.5,
    absorption: Vec3::ZERO,
};
/// The floor's two checker albedos: light and dark squares of 1 m.
const FLOOR_ALBEDOS: [f32; 2] = [0.8, 0.6];
/// Gap between an object's lowest point and the floor (m).
const LIFT: f32 = 0.01;
/// Irradiance of each scene's sun, W/m^2.
const SUN_IRRADIANCE: f32 = 3.0;

fn staged(object: ExportObject, eye: Vec3, target: Vec3, to_light: Vec3) -> ExportScene {
    let floor = |parity: u32| ExportObject {
        name: format!("Floor {parity}"),
        mesh: shapes::checker_floor(&format!("Floor {parity}"), 10.0, 20, parity),
        material: Material::Diffuse {
            albedo: Vec3::splat(FLOOR_ALBEDOS[parity as usize]),
        },
        transform: Transform::IDENTITY,
        animation: None,
        base_color_texture: None,
    };
    let object = ExportObject {
        transform: Transform {
            translation: object.transform.translation + Vec3::Y * LIFT,
            ..object.transform
        },
        ..object
    };
    ExportScene {
        objects: vec![floor(0), floor(1), object],
        camera: Some((Transform::looking_at(eye, target, Vec3::Y), 40f32.to_radians())),
        lights: vec![(
            Transform::looking_at(to_light.normalize(), Vec3::ZERO, Vec3::Y),
            DirectionalLight {
                irradiance: SUN_IRRADIANCE,
                color: Vec3::ONE,
            },
        )],
    }
}

fn object(name: &str, mesh: Mesh, material: Material, transform: Transform) -> ExportObject {
    ExportObject {
        name: name.into(),
        mesh,
        material,
        transform,
        animation: None,
        base_color_texture: None,
    }
}

/// The bunny from its OBJ source: two Loop subdivisions, scaled to 1.6 m tall,
/// centred and standing on the floor.
fn bunny(source: &Path) -> Result<Mesh> {
    let text = std::fs::read_to_string(source).with_context(|| format!("reading {}", source.display()))?;
    let coarse = parse_obj("Bunny", &text).with_context(|| format!("parsing {}", source.display()))?;
    let mut mesh = loop_subdivide(&loop_subdivide(&coarse));
    let (lo, hi) = mesh.bounds().context("the bunny OBJ has no vertices")?;
    let scale = 1.6 / (hi.y - lo.y);
    let offset = Vec3::new(-(lo.x + hi.x) * 0.5, -lo.y, -(lo.z + hi.z) * 0.5);
    for p in &mut mesh.positions {
        *p = (*p + offset) * scale;
    }
    Ok(mesh)
}

/// Every asset scene, by file stem.
pub fn asset_scenes(bunny_source: &Path) -> Result<Vec<(&'static str, ExportScene)>> {
    let sun = Vec3::new(0.35, 1.0, 0.25);
    let eye = Vec3::new(0.0, 3.0, 6.0);
    let target = Vec3::new(0.0, 0.7, 0.0);
    let spin = |degrees: f32| Quat::from_rotation_y(degrees * PI / 180.0);
    Ok(vec![
        (
            "sphere",
            staged(
                object(
                    "Glass sphere",
                    shapes::icosphere("Glass sphere", 1.0, 5),
                    GLASS,
                    Transform::from_translation(Vec3::Y),
                ),
                eye,
                target,
                sun,
            ),
        ),
        (
            "cube",
            staged(
                object(
                    "Glass cube",
                    shapes::cuboid("Glass cube", Vec3::splat(0.8)),
                    GLASS,
                    Transform {
                        translation: Vec3::new(0.0, 0.8, 0.0),
                        rotation: spin(30.0),
                        scale: Vec3::ONE,
                    },
                ),
                eye,
                target,
                sun,
            ),
        ),
        (
            "prism",
            staged(
                object(
                    "Glass prism",
                    shapes::triangular_prism("Glass prism", 0.9, 1.1),
                    GLASS,
                    Transform {
                        translation: Vec3::new(0.0, 0.45, 0.0),
                        rotation: spin(25.0),
                        scale: Vec3::ONE,
                    },
                ),
                eye,
                target,
                sun,
            ),
        ),
        (
            "ring",
            staged(
                object(
                    "Metal ring",
                    shapes::open_cylinder("Metal ring", 1.0, 0.3, 256),
                    Material::Metal {
                        reflectance: Vec3::new(0.95, 0.93, 0.88),
                    },
                    Transform::from_translation(Vec3::new(0.0, 0.3, 0.0)),
                ),
                Vec3::new(0.0, 4.2, 3.6),
                Vec3::new(0.0, 0.2, 0.0),
                Vec3::new(1.0, 0.45, 0.0),
            ),
        ),
        (
            "bunny",
            staged(
                object("Glass bunny", bunny(bunny_source)?, GLASS, Transform::IDENTITY),
                eye,
                target,
                sun,
            ),
        ),
        ("terrain", terrain(sun)),
        ("showcase", showcase(Vec3::new(1.0, 0.55, 0.35))),
        ("building", building()),
        ("tiles", tiles(eye, target)?),
    ])
}

/// Metres of floor one repeat of the flagstone texture covers.
const TILE_TEXTURE_METRES: f32 = 2.5;

/// The sphere's glass ball on a floor of textured flagstones, lit from behind so its
/// caustic falls on the stones in view. The ball is the sphere asset's mesh and
/// material, so with the same sidecar it shares that asset's baked volume.
fn tiles(eye: Vec3, target: Vec3) -> Result<ExportScene> {
    let floor_mesh = shapes::floor("Flagstones", 10.0);
    let uvs = floor_mesh
        .positions
        .iter()
        .map(|p| Vec2::new(p.x, p.z) / TILE_TEXTURE_METRES)
        .collect();
    let floor = ExportObject {
        base_color_texture: Some(ExportTexture {
            png: tile_texture_png()?,
            uvs,
        }),
        ..object(
            "Flagstones",
            floor_mesh,
            Material::Diffuse { albedo: Vec3::ONE },
            Transform::IDENTITY,
        )
    };
    let ball = object(
        "Glass sphere",
        shapes::icosphere("Glass sphere", 1.0, 5),
        GLASS,
        Transform::from_translation(Vec3::Y * (1.0 + LIFT)),
    );
    let to_light = Vec3::new(-0.3, 1.0, -0.9).normalize();
    Ok(ExportScene {
        objects: vec![floor, ball],
        camera: Some((Transform::looking_at(eye, target, Vec3::Y), 40f32.to_radians())),
        lights: vec![(
            Transform::looking_at(to_light, Vec3::ZERO, Vec3::Y),
            DirectionalLight {
                irradiance: SUN_IRRADIANCE,
                color: Vec3::ONE,
            },
        )],
    })
}

/// `parts` placed by their transforms and merged into one mesh.
fn merged(name: &str, parts: &[(Mesh, Transform)]) -> Mesh {
    let mut mesh = Mesh {
        name: name.to_owned(),
        ..Mesh::default()
    };
    for (part, transform) in parts {
        let offset = mesh.positions.len() as u32;
        let affine = transform.to_affine();
        mesh.positions
            .extend(part.positions.iter().map(|&p| affine.transform_point3(p)));
        mesh.normals
            .extend(part.normals.iter().map(|&n| (transform.rotation * n).normalize()));
        mesh.triangles
            .extend(part.triangles.iter().map(|t| t.map(|i| i + offset)));
    }
    mesh
}

/// The paper's "Building" column: a colonnade in front of a wall with framed windows
/// (about 3,000 diffuse triangles), a metal fountain rim, and a glass ball and a glass
/// cube on pedestals.
fn building() -> ExportScene {
    let at = |x: f32, y: f32, z: f32| Transform::from_translation(Vec3::new(x, y, z));
    let bar = |half: Vec3| shapes::cuboid("bar", half);
    let mut parts = vec![
        (bar(Vec3::new(5.0, 2.0, 0.15)), at(0.0, 2.0, -3.0)),
        (bar(Vec3::new(5.2, 0.15, 0.4)), at(0.0, 3.15, -1.8)),
        (bar(Vec3::new(5.2, 0.08, 1.0)), at(0.0, 0.08, -2.2)),
    ];
    for column in 0..6 {
        let x = -4.0 + 1.6 * column as f32;
        parts.push((shapes::open_cylinder("column", 0.22, 1.42, 96), at(x, 1.58, -1.8)));
        parts.push((bar(Vec3::new(0.3, 0.06, 0.3)), at(x, 0.22, -1.8)));
        parts.push((bar(Vec3::new(0.3, 0.06, 0.3)), at(x, 2.94, -1.8)));
    }
    for (column, row) in (0..5).flat_map(|c| (0..2).map(move |r| (c, r))) {
        let (x, y) = (-3.2 + 1.6 * column as f32, 1.1 + 1.5 * row as f32);
        let z = -2.8;
        parts.push((bar(Vec3::new(0.45, 0.05, 0.06)), at(x, y + 0.55, z)));
        parts.push((bar(Vec3::new(0.45, 0.05, 0.06)), at(x, y - 0.55, z)));
        parts.push((bar(Vec3::new(0.05, 0.5, 0.06)), at(x - 0.4, y, z)));
        parts.push((bar(Vec3::new(0.05, 0.5, 0.06)), at(x + 0.4, y, z)));
    }
    let pedestal = |x: f32| (bar(Vec3::new(0.3, 0.5, 0.3)), at(x, 0.5, 0.6));
    parts.extend([pedestal(-2.3), pedestal(2.3)]);
    let stone = Material::Diffuse {
        albedo: Vec3::new(0.75, 0.72, 0.66),
    };
    let mut scene = staged(
        object(
            "Fountain rim",
            shapes::open_cylinder("Fountain rim", 0.8, 0.2, 192),
            Material::Metal {
                reflectance: Vec3::new(0.95, 0.9, 0.8),
            },
            at(0.0, 0.2, 0.8),
        ),
        Vec3::new(0.0, 2.6, 7.0),
        Vec3::new(0.0, 1.2, -0.5),
        Vec3::new(0.5, 0.9, 0.8),
    );
    scene.objects.extend([
        object("Facade", merged("Facade", &parts), stone, Transform::IDENTITY),
        object(
            "Glass ball",
            shapes::icosphere("Glass ball", 0.4, 3),
            GLASS,
            at(-2.3, 1.0 + 0.4 + LIFT, 0.6),
        ),
        object(
            "Glass cube",
            shapes::cuboid("Glass cube", Vec3::splat(0.3)),
            GLASS,
            Transform {
                translation: Vec3::new(2.3, 1.3 + LIFT, 0.6),
                rotation: Quat::from_rotation_y(0.6),
                scale: Vec3::ONE,
            },
        ),
    ]);
    scene
}

/// A keyframed full turn about +Y every `seconds` (five keys a quarter turn apart, so
/// each slerp takes the intended way round), at `translation`.
fn turning(translation: Vec3, base: Quat, seconds: f32) -> KeyframeAnimation {
    let (times, rotations): (Vec<f32>, Vec<Quat>) = (0..=4)
        .map(|k| {
            (
                seconds * k as f32 / 4.0,
                Quat::from_rotation_y(PI * 0.5 * k as f32) * base,
            )
        })
        .unzip();
    KeyframeAnimation {
        translation: Some(
            KeyframeTrack::new(vec![0.0], vec![translation], KeyframeInterpolation::Step).expect("one key"),
        ),
        rotation: Some(KeyframeTrack::new(times, rotations, KeyframeInterpolation::Linear).expect("increasing")),
        scale: None,
        duration: seconds,
    }
}

/// Several emitters at once on the checkered floor: a glass ball circling the others,
/// a turning glass cube and prism, and a still metal ring, under a low sun.
fn showcase(sun: Vec3) -> ExportScene {
    let (keys, seconds, radius, height) = (32u32, 16.0f32, 2.3f32, 0.6 + LIFT);
    let (times, positions): (Vec<f32>, Vec<Vec3>) = (0..=keys)
        .map(|k| {
            let angle = 2.0 * PI * k as f32 / keys as f32;
            (
                seconds * k as f32 / keys as f32,
                Vec3::new(radius * angle.cos(), height, radius * angle.sin()),
            )
        })
        .unzip();
    let circling = KeyframeAnimation {
        translation: Some(KeyframeTrack::new(times, positions, KeyframeInterpolation::Linear).expect("increasing")),
        rotation: None,
        scale: None,
        duration: seconds,
    };
    let mut scene = staged(
        object(
            "Metal ring",
            shapes::open_cylinder("Metal ring", 0.7, 0.25, 192),
            Material::Metal {
                reflectance: Vec3::new(0.95, 0.93, 0.88),
            },
            Transform::from_translation(Vec3::new(0.0, 0.25, 0.9)),
        ),
        Vec3::new(0.0, 4.6, 7.2),
        Vec3::new(0.0, 0.3, 0.0),
        sun,
    );
    let cube_at = Vec3::new(-1.3, 0.5 + LIFT, -0.8);
    let prism_at = Vec3::new(1.3, 0.45 + LIFT, -0.8);
    scene.objects.extend([
        ExportObject {
            animation: Some(circling.clone()),
            ..object(
                "Glass ball",
                shapes::icosphere("Glass ball", 0.6, 4),
                GLASS,
                Transform::from_translation(Vec3::new(radius, height, 0.0)),
            )
        },
        ExportObject {
            animation: Some(turning(cube_at, Quat::from_rotation_x(0.3), 12.0)),
            ..object(
                "Glass cube",
                shapes::cuboid("Glass cube", Vec3::splat(0.5)),
                GLASS,
                Transform {
                    translation: cube_at,
                    rotation: Quat::from_rotation_x(0.3),
                    scale: Vec3::ONE,
                },
            )
        },
        ExportObject {
            animation: Some(turning(prism_at, Quat::IDENTITY, 20.0)),
            ..object(
                "Glass prism",
                shapes::triangular_prism("Glass prism", 0.55, 0.7),
                GLASS,
                Transform::from_translation(prism_at),
            )
        },
    ]);
    scene
}

/// Height of the terrain ball's centre over the ground below it (m).
const BALL_HOVER: f32 = 1.25;

/// A loop of `keys` positions on a circle (centre `centre`, radius `radius`, in XZ)
/// hovering over the terrain, one full turn in `seconds` (a glTF animation).
fn hover_path(settings: &TerrainSettings, centre: Vec3, radius: f32, keys: u32, seconds: f32) -> KeyframeAnimation {
    let (times, positions): (Vec<f32>, Vec<Vec3>) = (0..=keys)
        .map(|k| {
            let angle = 2.0 * PI * k as f32 / keys as f32;
            let (x, z) = (centre.x + radius * angle.cos(), centre.z + radius * angle.sin());
            (
                seconds * k as f32 / keys as f32,
                Vec3::new(x, terrain_height(settings, x, z) + BALL_HOVER, z),
            )
        })
        .unzip();
    KeyframeAnimation {
        translation: Some(
            KeyframeTrack::new(times, positions, KeyframeInterpolation::Linear).expect("increasing key times"),
        ),
        rotation: None,
        scale: None,
        duration: seconds,
    }
}

/// A fractal heightfield of 115,200 triangles (the paper's figure 9 receiver) with a
/// glass ball hovering over it on a 20 s loop: its focus crosses slopes and valleys.
fn terrain(sun: Vec3) -> ExportScene {
    let settings = TerrainSettings::default();
    let ball_radius = 0.7;
    let path = hover_path(&settings, Vec3::new(0.0, 0.0, 0.2), 1.3, 40, 20.0);
    let ball_centre = path.translation.as_ref().map_or(Vec3::ZERO, |t| t.values()[0]);
    ExportScene {
        objects: vec![
            object(
                "Terrain",
                heightfield("Terrain", &settings),
                Material::Diffuse {
                    albedo: Vec3::new(0.78, 0.7, 0.55),
                },
                Transform::IDENTITY,
            ),
            ExportObject {
                animation: Some(path),
                ..object(
                    "Glass ball",
                    shapes::icosphere("Glass ball", ball_radius, 5),
                    GLASS,
                    Transform::from_translation(ball_centre),
                )
            },
        ],
        camera: Some((
            Transform::looking_at(Vec3::new(0.0, 4.0, 6.5), Vec3::new(0.3, 0.0, 0.0), Vec3::Y),
            40f32.to_radians(),
        )),
        lights: vec![(
            Transform::looking_at(sun.normalize(), Vec3::ZERO, Vec3::Y),
            DirectionalLight {
                irradiance: SUN_IRRADIANCE,
                color: Vec3::ONE,
            },
        )],
    }
}

/// Writes every asset scene into `out_dir` as `NAME.glb`; returns the paths written.
pub fn write_asset_scenes(out_dir: &Path, bunny_source: &Path) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    for (name, scene) in asset_scenes(bunny_source)? {
        let path = out_dir.join(format!("{name}.glb"));
        let temporary = out_dir.join(format!(".{name}.glb.tmp"));
        std::fs::write(&temporary, write_glb(&scene)).with_context(|| format!("writing {}", temporary.display()))?;
        std::fs::rename(&temporary, &path).with_context(|| format!("renaming to {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
