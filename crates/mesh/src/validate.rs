//! The validation report: every problem of a mesh, named with its element index.

use std::collections::HashMap;
use std::fmt;

use serde::Serialize;

use crate::geometry::{cross, dot, norm, sub};
use crate::topology::{EdgeMap, connected_components};

/// A face counts as zero-area when its area is at most this fraction of the
/// square of its longest edge (a needle or a cap whose cotangents blow up).
pub const ZERO_AREA_RELATIVE: f64 = 1e-12;

/// One problem found by [`validate`], with the index of the element at fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Problem {
    /// A vertex has a NaN or infinite coordinate.
    NonFiniteCoordinate {
        /// Vertex index.
        vertex: usize,
    },
    /// A face index points past the last vertex.
    IndexOutOfRange {
        /// Face index.
        face: usize,
        /// The bad vertex index.
        index: usize,
    },
    /// A face uses the same vertex more than once.
    RepeatedIndex {
        /// Face index.
        face: usize,
    },
    /// A face has (numerically) zero area; see [`ZERO_AREA_RELATIVE`].
    ZeroAreaFace {
        /// Face index.
        face: usize,
        /// Its area.
        area: f64,
    },
    /// A face has the same vertex set as an earlier face.
    DuplicateFace {
        /// Face index of the repeat.
        face: usize,
        /// Face index of the first occurrence.
        first: usize,
    },
    /// An edge is shared by more than two faces.
    NonManifoldEdge {
        /// Smaller vertex of the edge.
        a: usize,
        /// Larger vertex of the edge.
        b: usize,
        /// Number of faces on the edge.
        faces: usize,
    },
    /// The faces around a vertex form more than one fan (a "bow tie").
    NonManifoldVertex {
        /// Vertex index.
        vertex: usize,
        /// Number of separate fans.
        fans: usize,
    },
    /// Two faces sharing an edge traverse it in the same direction.
    InconsistentOrientation {
        /// Smaller vertex of the edge.
        a: usize,
        /// Larger vertex of the edge.
        b: usize,
    },
    /// A vertex is used by no face.
    UnreferencedVertex {
        /// Vertex index.
        vertex: usize,
    },
    /// The mesh has more than one connected component.
    SeveralComponents {
        /// Number of components (of referenced vertices).
        count: usize,
        /// Their vertex counts, decreasing.
        sizes: Vec<usize>,
    },
}

impl Problem {
    /// Whether a [`crate::TriMesh`] cannot hold a mesh with this problem.
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            Problem::NonFiniteCoordinate { .. } | Problem::IndexOutOfRange { .. } | Problem::RepeatedIndex { .. }
        )
    }

    /// A short machine name of the kind of problem (`"zero_area_face"`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Problem::NonFiniteCoordinate { .. } => "non_finite_coordinate",
            Problem::IndexOutOfRange { .. } => "index_out_of_range",
            Problem::RepeatedIndex { .. } => "repeated_index",
            Problem::ZeroAreaFace { .. } => "zero_area_face",
            Problem::DuplicateFace { .. } => "duplicate_face",
            Problem::NonManifoldEdge { .. } => "non_manifold_edge",
            Problem::NonManifoldVertex { .. } => "non_manifold_vertex",
            Problem::InconsistentOrientation { .. } => "inconsistent_orientation",
            Problem::UnreferencedVertex { .. } => "unreferenced_vertex",
            Problem::SeveralComponents { .. } => "several_components",
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::NonFiniteCoordinate { vertex } => write!(f, "vertex {vertex}: non-finite coordinate"),
            Problem::IndexOutOfRange { face, index } => write!(f, "face {face}: vertex index {index} out of range"),
            Problem::RepeatedIndex { face } => write!(f, "face {face}: repeats a vertex index"),
            Problem::ZeroAreaFace { face, area } => write!(f, "face {face}: zero area ({area:.3e})"),
            Problem::DuplicateFace { face, first } => write!(f, "face {face}: duplicates face {first}"),
            Problem::NonManifoldEdge { a, b, faces } => write!(f, "edge ({a}, {b}): non-manifold, on {faces} faces"),
            Problem::NonManifoldVertex { vertex, fans } => {
                write!(f, "vertex {vertex}: non-manifold, {fans} separate fans of faces")
            }
            Problem::InconsistentOrientation { a, b } => {
                write!(f, "edge ({a}, {b}): its two faces have opposite orientations")
            }
            Problem::UnreferencedVertex { vertex } => write!(f, "vertex {vertex}: used by no face"),
            Problem::SeveralComponents { count, sizes } => {
                let shown: Vec<String> = sizes.iter().take(8).map(|s| s.to_string()).collect();
                let more = if sizes.len() > 8 { ", ..." } else { "" };
                write!(f, "mesh: {count} connected components (vertices: {}{more})", shown.join(", "))
            }
        }
    }
}

/// Everything [`validate`] found, plus summary counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Number of vertices.
    pub n_vertices: usize,
    /// Number of faces.
    pub n_faces: usize,
    /// Number of distinct edges.
    pub n_edges: usize,
    /// Number of boundary edges (used by exactly one face).
    pub n_boundary_edges: usize,
    /// Number of connected components of referenced vertices.
    pub n_components: usize,
    /// Euler characteristic V - E + F (of referenced vertices).
    pub euler_characteristic: i64,
    /// Every problem, grouped by kind in the order of [`Problem`], each
    /// group in increasing element order.
    pub problems: Vec<Problem>,
}

impl ValidationReport {
    /// Whether no problem was found.
    pub fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }

    /// Whether some problem prevents building a [`crate::TriMesh`].
    pub fn has_fatal(&self) -> bool {
        self.problems.iter().any(Problem::is_fatal)
    }

    /// Number of problems of the given kind (see [`Problem::kind`]).
    pub fn count(&self, kind: &str) -> usize {
        self.problems.iter().filter(|p| p.kind() == kind).count()
    }

    /// Problems of one kind.
    pub fn of_kind<'a>(&'a self, kind: &'a str) -> impl Iterator<Item = &'a Problem> + 'a {
        self.problems.iter().filter(move |p| p.kind() == kind)
    }
}

impl fmt::Display for ValidationReport {
    /// A human-readable report; at most 10 problems of each kind are listed.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} vertices, {} faces, {} edges ({} on a boundary), {} component(s), Euler characteristic {}",
            self.n_vertices,
            self.n_faces,
            self.n_edges,
            self.n_boundary_edges,
            self.n_components,
            self.euler_characteristic
        )?;
        if self.problems.is_empty() {
            return write!(f, "no problems found");
        }
        writeln!(f, "{} problem(s):", self.problems.len())?;
        let mut shown: HashMap<&str, usize> = HashMap::new();
        for p in &self.problems {
            let n = shown.entry(p.kind()).or_default();
            *n += 1;
            if *n <= 10 {
                writeln!(f, "  {p}")?;
            } else if *n == 11 {
                writeln!(f, "  ... {} more of kind {}", self.count(p.kind()) - 10, p.kind())?;
            }
        }
        Ok(())
    }
}

/// Checks raw mesh data and names every problem with its element index.
///
/// Works on data that a [`crate::TriMesh`] would reject, so a reader can
/// report everything wrong with a file at once. Checks: non-finite
/// coordinates, out-of-range and repeated indices, zero-area faces, duplicate
/// faces (same vertex set), non-manifold edges and vertices, inconsistent
/// orientation, unreferenced vertices, several components.
pub fn validate(positions: &[[f64; 3]], faces: &[[usize; 3]]) -> ValidationReport {
    let n = positions.len();
    let mut problems = Vec::new();
    for (vertex, p) in positions.iter().enumerate() {
        if p.iter().any(|c| !c.is_finite()) {
            problems.push(Problem::NonFiniteCoordinate { vertex });
        }
    }
    // Faces whose indices are usable for geometry and topology.
    let mut usable = vec![true; faces.len()];
    for (face, f) in faces.iter().enumerate() {
        for &index in f {
            if index >= n {
                problems.push(Problem::IndexOutOfRange { face, index });
                usable[face] = false;
            }
        }
    }
    for (face, f) in faces.iter().enumerate() {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            problems.push(Problem::RepeatedIndex { face });
            usable[face] = false;
        }
    }
    for (face, f) in faces.iter().enumerate() {
        if !usable[face] {
            continue;
        }
        let [a, b, c] = f.map(|i| positions[i]);
        if [a, b, c].iter().flatten().any(|x| !x.is_finite()) {
            continue;
        }
        let area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
        let longest = [sub(b, a), sub(c, b), sub(a, c)].map(|e| dot(e, e)).into_iter().fold(0.0, f64::max);
        if area <= ZERO_AREA_RELATIVE * longest || longest == 0.0 {
            problems.push(Problem::ZeroAreaFace { face, area });
        }
    }
    let mut seen: HashMap<[usize; 3], usize> = HashMap::with_capacity(faces.len());
    for (face, f) in faces.iter().enumerate() {
        if !usable[face] {
            continue;
        }
        let mut key = *f;
        key.sort_unstable();
        if let Some(&first) = seen.get(&key) {
            problems.push(Problem::DuplicateFace { face, first });
        } else {
            seen.insert(key, face);
        }
    }
    let good: Vec<[usize; 3]> = faces.iter().zip(&usable).filter(|(_, u)| **u).map(|(f, _)| *f).collect();
    let edges = EdgeMap::from_faces(&good);
    let mut edge_list: Vec<((usize, usize), &[usize])> = edges.iter().collect();
    edge_list.sort_unstable_by_key(|(e, _)| *e);
    let mut n_boundary_edges = 0;
    for &((a, b), fs) in &edge_list {
        match fs.len() {
            1 => n_boundary_edges += 1,
            2 => {}
            k => problems.push(Problem::NonManifoldEdge { a, b, faces: k }),
        }
    }
    problems.extend(non_manifold_vertices(n, &good));
    for &((a, b), fs) in &edge_list {
        if let [f0, f1] = fs {
            let dir = |f: &[usize; 3]| (0..3).any(|e| f[e] == a && f[(e + 1) % 3] == b);
            if dir(&good[*f0]) == dir(&good[*f1]) {
                problems.push(Problem::InconsistentOrientation { a, b });
            }
        }
    }
    let mut referenced = vec![false; n];
    for f in &good {
        for &i in f {
            referenced[i] = true;
        }
    }
    for (vertex, r) in referenced.iter().enumerate() {
        if !r {
            problems.push(Problem::UnreferencedVertex { vertex });
        }
    }
    let comps = connected_components(n, &good);
    let mut sizes: Vec<usize> = vec![0; comps.count()];
    for (v, &l) in comps.labels.iter().enumerate() {
        if referenced[v] {
            sizes[l] += 1;
        }
    }
    sizes.retain(|&s| s > 0);
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    if sizes.len() > 1 {
        problems.push(Problem::SeveralComponents { count: sizes.len(), sizes: sizes.clone() });
    }
    let n_ref = referenced.iter().filter(|&&r| r).count() as i64;
    ValidationReport {
        n_vertices: n,
        n_faces: faces.len(),
        n_edges: edges.len(),
        n_boundary_edges,
        n_components: sizes.len(),
        euler_characteristic: n_ref - edges.len() as i64 + good.len() as i64,
        problems,
    }
}

/// Vertices whose incident faces split into several edge-connected fans.
fn non_manifold_vertices(n: usize, faces: &[[usize; 3]]) -> Vec<Problem> {
    let mut incident: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (f, face) in faces.iter().enumerate() {
        for &v in face {
            incident[v].push(f);
        }
    }
    let mut out = Vec::new();
    for (vertex, fs) in incident.iter().enumerate() {
        if fs.len() < 2 {
            continue;
        }
        // Union the faces around `vertex` that share an edge through it.
        let mut group: Vec<usize> = (0..fs.len()).collect();
        fn root(g: &mut [usize], mut x: usize) -> usize {
            while g[x] != x {
                g[x] = g[g[x]];
                x = g[x];
            }
            x
        }
        let mut by_other: HashMap<usize, usize> = HashMap::new();
        for (slot, &f) in fs.iter().enumerate() {
            for &w in &faces[f] {
                if w == vertex {
                    continue;
                }
                if let Some(&other) = by_other.get(&w) {
                    let (ra, rb) = (root(&mut group, slot), root(&mut group, other));
                    group[ra] = rb;
                } else {
                    by_other.insert(w, slot);
                }
            }
        }
        let fans = (0..fs.len()).filter(|&s| root(&mut group, s) == s).count();
        if fans > 1 {
            out.push(Problem::NonManifoldVertex { vertex, fans });
        }
    }
    out
}
