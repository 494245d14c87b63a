//! The error type of the mesh crate.

/// Why a [`crate::TriMesh`] could not be built or changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// A vertex has a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFiniteCoordinate {
        /// Index of the offending vertex.
        vertex: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {n_vertices} vertices")]
    IndexOutOfRange {
        /// Index of the offending face.
        face: usize,
        /// The out-of-range vertex index.
        index: usize,
        /// Number of vertices of the mesh.
        n_vertices: usize,
    },
    /// A face uses one vertex twice.
    #[error("face {face} repeats a vertex index: {indices:?}")]
    RepeatedIndex {
        /// Index of the offending face.
        face: usize,
        /// Its three indices.
        indices: [usize; 3],
    },
    /// The mesh has no faces.
    #[error("the mesh has no faces")]
    NoFaces,
    /// A vertex order is not a permutation of `0..n_vertices`.
    #[error("vertex order of length {len} is not a permutation of 0..{n_vertices}")]
    NotAPermutation {
        /// Length of the given order.
        len: usize,
        /// Number of vertices of the mesh.
        n_vertices: usize,
    },
    /// A repair would leave no faces at all.
    #[error("repair removed every face: nothing is left")]
    NothingLeft,
}
