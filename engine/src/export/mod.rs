//! Writing scenes as binary glTF: the asset generator and the tests build their input
//! files with this, so what ships in `assets/` and what the tests import go through the
//! same importer users' files do.

mod glb;

pub use glb::{ExportObject, ExportScene, ExportTexture, write_glb};
