//! Camera rays' first hits by rasterization (`engine/src/render/visibility.rs`) against
//! tracing them: the same images, in the asset scenes and in views that make the
//! rasterizer clip (a room around the camera, a wall a millimetre in front of it, a
//! floor reaching behind it).

use engine::geometry::shapes;
use engine::prelude::*;
use glam::Vec3;
use system_tests::{GLASS, add_camera, add_light, add_mesh, assets_dir, differing_pixels, diffuse, runtime};

/// How many pixels of the first frame of the world `build` makes differ (in any bit)
/// between rasterized and traced camera hits, and whether the image shows anything.
fn differing_between_modes(build: impl Fn() -> Runtime) -> (usize, bool) {
    let render = |hits: CameraRayHits| {
        let mut runtime = build();
        runtime.settings_mut().camera_hits = hits;
        runtime.run_frame();
        runtime.framebuffer().pixels.clone()
    };
    let traced = render(CameraRayHits::Traced);
    let rasterized = render(CameraRayHits::Rasterized);
    (
        differing_pixels(&traced, &rasterized),
        traced.iter().any(|p| p.max_element() > 0.05),
    )
}

/// The asset scenes (instances, merged static objects, a 115k-triangle terrain, glass
/// and metal) at a size that is not a whole number of tiles: every pixel is the same.
#[test]
fn rasterized_camera_hits_render_the_asset_scenes_as_traced_ones() {
    for scene in ["sphere.glb", "showcase.glb", "terrain.glb", "building.glb"] {
        let (differing, lit) = differing_between_modes(|| {
            let mut rt = runtime(100, 75);
            rt.load_gltf(&assets_dir().join(scene)).expect("asset scene imports");
            rt
        });
        assert!(lit, "{scene}: the image is black");
        assert_eq!(differing, 0, "{scene}: {differing} of 7500 pixels differ");
    }
}

/// Views where triangles cross the planes the rasterizer clips at: a camera between
/// two walls that cross the image's edges, above a floor that reaches behind the eye,
/// with a glass ball and a box in front; and a wall 1 mm in front of a second camera,
/// filling its view.
#[test]
fn rasterized_camera_hits_survive_clipping() {
    let scene = |eye: Vec3, target: Vec3, fov: f32| {
        let mut rt = runtime(64, 48);
        add_mesh(
            &mut rt,
            shapes::floor("floor", 20.0),
            diffuse(0.6),
            Transform::from_translation(Vec3::new(0.0, -2.0, 0.0)),
        );
        for x in [-3.0, 3.0] {
            add_mesh(
                &mut rt,
                shapes::cuboid("wall", Vec3::new(0.1, 2.0, 6.0)),
                diffuse(0.7),
                Transform::from_translation(Vec3::new(x, 0.0, 0.0)),
            );
        }
        add_mesh(
            &mut rt,
            shapes::icosphere("ball", 0.5, 3),
            GLASS,
            Transform::from_translation(Vec3::new(0.0, -1.0, -1.5)),
        );
        add_mesh(
            &mut rt,
            shapes::cuboid("box", Vec3::splat(0.3)),
            diffuse(0.8),
            Transform::from_translation(Vec3::new(1.0, -1.7, -0.8)),
        );
        add_light(&mut rt, Vec3::new(0.3, 1.0, 0.2), 3.0);
        add_camera(&mut rt, eye, target, fov);
        rt
    };
    let between = || scene(Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, -1.0, -1.5), 100.0);
    let (differing, lit) = differing_between_modes(between);
    assert!(lit, "the view between the walls is black");
    assert_eq!(differing, 0, "between the walls: {differing} of 3072 pixels differ");
    // The left wall's lit face at x = -2.9, a millimetre away.
    let at_wall = || scene(Vec3::new(-2.899, 0.1, 0.2), Vec3::new(-4.0, 0.1, 0.2), 30.0);
    let (differing, lit) = differing_between_modes(at_wall);
    assert!(lit, "the wall is black");
    assert_eq!(differing, 0, "at the wall: {differing} of 3072 pixels differ");
}
