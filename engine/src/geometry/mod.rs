//! Triangle meshes and the procedural shapes the asset generator and tests build.

mod mesh;
mod obj;
pub mod shapes;
mod subdivide;

pub use mesh::{Mesh, MeshError};
pub use obj::{ObjError, parse_obj};
pub use subdivide::loop_subdivide;
