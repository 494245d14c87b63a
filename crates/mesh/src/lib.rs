//! Triangle meshes for modlat: the [`TriMesh`] type, adjacency, connected
//! components, boundary loops, a validation report that names every problem
//! with its element index, and explicit repairs that report the vertex map
//! they applied.
//!
//! Key decision: a [`TriMesh`] only guarantees what every algorithm needs to
//! not crash — finite coordinates and in-range, pairwise distinct face
//! indices. Everything else (zero-area faces, non-manifold edges, unused
//! vertices, several components) is *reported* by [`validate`], and fixed only
//! when the caller asks [`repair`] to, so data attached to the original
//! vertices is never silently lost.
//!
//! ```
//! use modlat_mesh::TriMesh;
//! let mesh = TriMesh::new(
//!     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
//!     vec![[0, 1, 2]],
//! ).unwrap();
//! assert_eq!(mesh.n_vertices(), 3);
//! assert!((mesh.total_area() - 0.5).abs() < 1e-15);
//! assert!(mesh.validate().is_clean());
//! ```

mod error;
mod geometry;
pub mod primitives;
mod repair;
mod topology;
mod validate;

pub use error::MeshError;
pub use geometry::{cross, dot, norm, sub};
pub use repair::{RepairOptions, RepairReport, VertexMap, repair};
pub use topology::{Components, EdgeMap, boundary_loops, connected_components, vertex_neighbors};
pub use validate::{Problem, ValidationReport, ZERO_AREA_RELATIVE, validate};

/// A triangle mesh with `f64` vertex positions.
///
/// Rows are vertices: every per-vertex quantity in modlat is indexed like
/// [`TriMesh::positions`]. Faces are counter-clockwise index triples.
///
/// Invariants (checked by [`TriMesh::new`]): every coordinate is finite, every
/// face index is `< n_vertices`, and the three indices of a face differ.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    positions: Vec<[f64; 3]>,
    faces: Vec<[usize; 3]>,
}

impl TriMesh {
    /// Builds a mesh, rejecting what no algorithm can work with: non-finite
    /// coordinates, out-of-range indices and faces that repeat an index.
    ///
    /// Other problems are allowed here and listed by [`TriMesh::validate`].
    pub fn new(positions: Vec<[f64; 3]>, faces: Vec<[usize; 3]>) -> Result<Self, MeshError> {
        let n = positions.len();
        if let Some(vertex) = positions.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(MeshError::NonFiniteCoordinate { vertex });
        }
        for (face, f) in faces.iter().enumerate() {
            if let Some(&index) = f.iter().find(|&&i| i >= n) {
                return Err(MeshError::IndexOutOfRange { face, index, n_vertices: n });
            }
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return Err(MeshError::RepeatedIndex { face, indices: *f });
            }
        }
        if faces.is_empty() {
            return Err(MeshError::NoFaces);
        }
        Ok(Self { positions, faces })
    }

    /// Vertex positions, |V| rows.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }

    /// Faces as counter-clockwise vertex index triples, |F| rows.
    pub fn faces(&self) -> &[[usize; 3]] {
        &self.faces
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of faces |F|.
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }

    /// The three corner positions of face `f`.
    pub fn corners(&self, f: usize) -> [[f64; 3]; 3] {
        let [a, b, c] = self.faces[f];
        [self.positions[a], self.positions[b], self.positions[c]]
    }

    /// Area of face `f`.
    pub fn face_area(&self, f: usize) -> f64 {
        geometry::triangle_area(self.corners(f))
    }

    /// Sum of the face areas.
    pub fn total_area(&self) -> f64 {
        (0..self.n_faces()).map(|f| self.face_area(f)).sum()
    }

    /// Length of the diagonal of the axis-aligned bounding box.
    pub fn bounding_box_diagonal(&self) -> f64 {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.positions {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        norm(sub(hi, lo))
    }

    /// Mean edge length over all face edges (each interior edge counted twice).
    pub fn mean_edge_length(&self) -> f64 {
        let mut sum = 0.0;
        for f in 0..self.n_faces() {
            let [a, b, c] = self.corners(f);
            sum += norm(sub(a, b)) + norm(sub(b, c)) + norm(sub(c, a));
        }
        sum / (3 * self.n_faces()) as f64
    }

    /// A copy with every position mapped through `map` (e.g. a rigid motion).
    ///
    /// Fails if `map` produces a non-finite coordinate.
    pub fn map_positions(&self, map: impl Fn([f64; 3]) -> [f64; 3]) -> Result<Self, MeshError> {
        Self::new(self.positions.iter().map(|&p| map(p)).collect(), self.faces.clone())
    }

    /// A copy whose vertex `i` is this mesh's vertex `order[i]`, with faces
    /// renumbered to match. `order` must be a permutation of `0..|V|`.
    pub fn permute_vertices(&self, order: &[usize]) -> Result<Self, MeshError> {
        let n = self.n_vertices();
        let mut inverse = vec![usize::MAX; n];
        if order.len() != n {
            return Err(MeshError::NotAPermutation { len: order.len(), n_vertices: n });
        }
        for (new, &old) in order.iter().enumerate() {
            if old >= n || inverse[old] != usize::MAX {
                return Err(MeshError::NotAPermutation { len: order.len(), n_vertices: n });
            }
            inverse[old] = new;
        }
        let positions = order.iter().map(|&old| self.positions[old]).collect();
        let faces = self.faces.iter().map(|f| f.map(|i| inverse[i])).collect();
        Self::new(positions, faces)
    }

    /// The validation report of this mesh (see [`validate`]).
    pub fn validate(&self) -> ValidationReport {
        validate(&self.positions, &self.faces)
    }

    /// Splits the mesh into its parts (positions, faces).
    pub fn into_parts(self) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        (self.positions, self.faces)
    }
}
