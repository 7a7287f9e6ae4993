//! Import errors: each names the file and the element that caused it.

use crate::geometry::MeshError;

/// Why a glTF file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The JSON or GLB container is malformed or fails glTF validation.
    #[error("{file}: not a valid glTF document: {message}")]
    Document {
        /// The file.
        file: String,
        /// What the parser said.
        message: String,
    },
    /// A buffer cannot be loaded.
    #[error("{file}: buffer {buffer}: {message}")]
    Buffer {
        /// The file.
        file: String,
        /// Index of the buffer.
        buffer: usize,
        /// What is wrong.
        message: String,
    },
    /// An accessor cannot be read.
    #[error("{file}: accessor {accessor} ({role} of mesh {mesh} primitive {primitive}): {message}")]
    Accessor {
        /// The file.
        file: String,
        /// Index of the accessor.
        accessor: usize,
        /// What the accessor holds ("POSITION", "indices", ...).
        role: &'static str,
        /// Index of the mesh.
        mesh: usize,
        /// Index of the primitive in the mesh.
        primitive: usize,
        /// What is wrong.
        message: String,
    },
    /// A primitive's geometry is unusable.
    #[error("{file}: mesh {mesh} primitive {primitive}: {source}")]
    Mesh {
        /// The file.
        file: String,
        /// Index of the mesh.
        mesh: usize,
        /// Index of the primitive.
        primitive: usize,
        /// What is wrong.
        source: MeshError,
    },
    /// A node is unusable (non-finite or singular transform, cycle, too deep).
    #[error("{file}: node {node}: {message}")]
    Node {
        /// The file.
        file: String,
        /// Index of the node.
        node: usize,
        /// What is wrong.
        message: String,
    },
    /// An animation channel is unreadable (bad accessor, times not increasing, counts
    /// that do not match).
    #[error("{file}: animation {animation} channel {channel}: {message}")]
    Animation {
        /// The file.
        file: String,
        /// Index of the animation.
        animation: usize,
        /// Index of the channel.
        channel: usize,
        /// What is wrong.
        message: String,
    },
    /// A material has values outside their range.
    #[error("{file}: material {material}: {message}")]
    Material {
        /// The file.
        file: String,
        /// Index of the material.
        material: usize,
        /// What is wrong.
        message: String,
    },
    /// Beyond a stated size limit; refused before allocating.
    #[error("{file}: {what} is {count}, above the limit of {limit}")]
    TooLarge {
        /// The file.
        file: String,
        /// What was counted.
        what: String,
        /// The count found.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// Nothing in the scene can be rendered.
    #[error("{file}: the scene holds no triangles to render")]
    NoGeometry {
        /// The file.
        file: String,
    },
}
