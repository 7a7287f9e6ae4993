//! Fuzzes the glTF/GLB importer: any bytes must import or give an error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = engine::import::import_gltf_slice(data, None, std::path::Path::new("fuzz.glb"));
});
