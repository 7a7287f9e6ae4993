//! Ray tracing on the CPU: acceleration structures, the camera, the tile-parallel
//! pixel loop, the light-transport integrators behind one interface, and image output.

mod accel;
mod camera;
pub mod film;
pub mod integrators;
mod merged_objects;
mod photon_map;
mod scene;
mod specular_path;
mod tracer;
mod triangle_packet;
mod visibility;
mod wide_bvh;

pub use accel::{BlasCache, MeshBvh, update_acceleration};
pub(crate) use accel::{LocalHit, traversal_ray};
pub use camera::PreparedCamera;
pub use integrators::{Integrator, IntegratorKind};
pub use merged_objects::{MERGE_TRIANGLE_LIMIT, MergedObjectsCache};
pub use photon_map::{CausticPhotonMap, PhotonMapSettings};
pub use scene::{BaseColorScale, FrameChange, Instance, PreparedLight, RaysOnConvex, RenderScene, SurfaceHit};
pub use specular_path::{PathVertex, follow_specular_path};
pub use tracer::{render_image, trace_frame};
pub use wide_bvh::MAX_PACKET_RAYS;
pub(crate) use wide_bvh::TraceRay;
