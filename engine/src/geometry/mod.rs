//! Triangle meshes and the procedural shapes and terrain the asset generator and tests build.

mod convexity;
mod mesh;
mod obj;
pub mod shapes;
mod subdivide;
mod terrain;

pub use convexity::is_convex;
pub use mesh::{Mesh, MeshError};
pub use obj::{ObjError, parse_obj};
pub use subdivide::loop_subdivide;
pub use terrain::{TerrainSettings, heightfield, terrain_height};
