//! The engine as a library: load a glTF file, bake (or load from the cache) the
//! caustic volume of every glass and metal object, trace one frame and write it.
//!
//! ```sh
//! cargo run --release -p engine --example render_gltf -- assets/sphere.glb sphere.png
//! ```

use std::path::PathBuf;

use engine::Runtime;
use engine::render::film::write_png;
use engine::scene::RenderSettings;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let (Some(scene), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: render_gltf SCENE.glb OUT.png".into());
    };
    let mut runtime = Runtime::new(RenderSettings {
        width: 480,
        height: 360,
        ..RenderSettings::default()
    });
    runtime.load_gltf_with_caustics(&scene)?;
    runtime.run_frame();
    write_png(&out, runtime.framebuffer(), 1.0)?;
    println!("wrote {}", out.display());
    Ok(())
}
