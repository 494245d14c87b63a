//! Boundary refinement of a transferred labelling on the target's own
//! geometry: the carried soft indicators are diffused on the target with a
//! Laplacian whose edge weights drop across concave creases, then the argmax
//! gives the labels — so that the cuts between parts move onto the creases
//! where segmentations put them (the minima rule that the smoothness terms of
//! Kalogerakis, Hertzmann & Singh 2010 and Shapira et al. 2010 encode as
//! dihedral-angle-weighted costs of a CRF).
//!
//! The diffusion runs on the faces (the dual graph: the boundaries between
//! parts run along edges, so the creases separate faces): with `M` the face
//! areas and `L_w` the dual-graph Laplacian (the weight of the two faces of an
//! edge = edge length / centroid distance × `exp(−d_e / sharpness)`, with
//! the angular distance of Katz & Tal
//! 2003 `d_e = η (1 − cos θ_e)`, `θ_e` the angle between the two face
//! normals, `η = 1` on concave and `convex` on convex edges), one implicit
//! diffusion step `(M + t L_w) U = M F` with `t = time · area` smooths the
//! indicators `F` within the parts and hardly across their creases. The
//! matrix is factorised once per target and solved for every labelling.

use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, MatRef};
use modlat_laplace::Cholesky;
use modlat_mesh::{EdgeMap, TriMesh, cross, dot, norm, sub};

use crate::{SegmentError, argmax};

/// Parameters of [`BoundaryRefiner`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineOptions {
    /// Diffusion time as a fraction of the target's area (`t = time · area`;
    /// `√t` is the length over which a misplaced boundary is repaired).
    pub time: f64,
    /// Angular distance at which an edge's weight falls by `e`; `inf` gives
    /// plain (crease-blind) diffusion.
    pub sharpness: f64,
    /// The factor `η` of convex edges' angular distance (concave edges: 1).
    pub convex: f64,
    /// Diffusion steps: after each, the labels are re-hardened (argmax) and
    /// diffused again (a threshold dynamics that carries a boundary further
    /// than one step, and pins it at creases).
    pub steps: usize,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions { time: 2e-3, sharpness: 0.05, convex: 0.1, steps: 1 }
    }
}

impl RefineOptions {
    fn check(&self) -> Result<(), SegmentError> {
        let bad = |name, value, range| Err(SegmentError::BadParameter { name, value, range });
        if !(self.time > 0.0 && self.time.is_finite()) {
            return bad("refine.time", self.time, "finite and > 0");
        }
        if self.sharpness.is_nan() || self.sharpness <= 0.0 {
            return bad("refine.sharpness", self.sharpness, "> 0 (inf allowed)");
        }
        if !(0.0..=1.0).contains(&self.convex) {
            return bad("refine.convex", self.convex, "[0, 1]");
        }
        if self.steps == 0 {
            return bad("refine.steps", 0.0, ">= 1");
        }
        Ok(())
    }
}

/// An edge `(a, b)` (a < b) and its crease factor.
pub type EdgeFactor = ((usize, usize), f64);

/// Edges `(a, b)` (a < b) of `mesh` with their crease factor
/// `exp(−d_e / sharpness)` in `(0, 1]`: 1 on flat edges and on boundary
/// edges, small across sharp concave creases (module docs).
pub fn crease_factors(mesh: &TriMesh, options: &RefineOptions) -> Result<Vec<EdgeFactor>, SegmentError> {
    options.check()?;
    let normals: Vec<[f64; 3]> = (0..mesh.n_faces())
        .map(|f| {
            let p = mesh.corners(f);
            let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
            let l = norm(n);
            if l > 0.0 && l.is_finite() { [n[0] / l, n[1] / l, n[2] / l] } else { [0.0; 3] }
        })
        .collect();
    let faces = mesh.faces();
    let positions = mesh.positions();
    let edges = EdgeMap::from_faces(faces);
    let mut out = Vec::with_capacity(edges.len());
    // In edge order, not the hash map's: the matrix assembled from these
    // sums its diagonal in this order, and the same input must give the
    // same bits (and the same argmax at ties) in every process.
    let mut sorted: Vec<_> = edges.iter().collect();
    sorted.sort_unstable_by_key(|(edge, _)| *edge);
    for ((a, b), incident) in sorted {
        let factor = if let [f, g] = *incident {
            let (nf, ng) = (normals[f], normals[g]);
            // The corner of g opposite the edge: above f's plane = concave.
            let opposite = faces[g].iter().copied().find(|&v| v != a && v != b).unwrap_or(a);
            let height = dot(nf, sub(positions[opposite], positions[a]));
            let eta = if height > 0.0 { 1.0 } else { options.convex };
            let distance = eta * (1.0 - dot(nf, ng).clamp(-1.0, 1.0));
            (-distance / options.sharpness).exp()
        } else {
            1.0
        };
        out.push(((a, b), factor));
    }
    Ok(out)
}

/// `(M + t L_w)` on the faces, factorised once, with the face areas
/// (module docs).
#[derive(Debug, Clone)]
pub struct BoundaryRefiner {
    faces: Vec<[usize; 3]>,
    n_vertices: usize,
    mass: Vec<f64>,
    factor: Cholesky,
    steps: usize,
}

impl BoundaryRefiner {
    /// Assembles and factorises the diffusion on the faces of `mesh` (module docs).
    pub fn new(mesh: &TriMesh, options: &RefineOptions) -> Result<Self, SegmentError> {
        let factors = crease_factors(mesh, options)?;
        let n = mesh.n_faces();
        if n == 0 {
            return Err(SegmentError::NoLabels { what: "the target has no faces" });
        }
        let area = mesh.total_area();
        let mean_edge = mesh.mean_edge_length();
        if !(area > 0.0 && area.is_finite() && mean_edge > 0.0) {
            return Err(SegmentError::BadParameter { name: "target area", value: area, range: "finite and > 0" });
        }
        // Degenerate faces keep a tiny mass and centroid distance, so that
        // the matrix stays positive definite and finite.
        let mass: Vec<f64> = (0..n).map(|f| mesh.face_area(f).max(1e-12 * area / n as f64)).collect();
        let centroids: Vec<[f64; 3]> = (0..n)
            .map(|f| {
                let p = mesh.corners(f);
                [0, 1, 2].map(|c| (p[0][c] + p[1][c] + p[2][c]) / 3.0)
            })
            .collect();
        let edges = EdgeMap::from_faces(mesh.faces());
        let t = options.time * area;
        let positions = mesh.positions();
        let mut triplets: Vec<Triplet<usize, usize, f64>> = (0..n).map(|f| Triplet::new(f, f, mass[f])).collect();
        for ((a, b), factor) in factors {
            let [f, g] = *edges.faces_of(a, b) else { continue };
            let length = norm(sub(positions[a], positions[b]));
            let distance = norm(sub(centroids[f], centroids[g])).max(1e-3 * mean_edge);
            let w = t * factor * length / distance;
            triplets.extend([
                Triplet::new(f, g, -w),
                Triplet::new(g, f, -w),
                Triplet::new(f, f, w),
                Triplet::new(g, g, w),
            ]);
        }
        let fail = |reason: String| SegmentError::Factorisation { reason };
        let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| fail(format!("assembling: {e:?}")))?;
        let factor = Cholesky::new(&matrix, "M + t L_w").map_err(|e| fail(e.to_string()))?;
        Ok(Self { faces: mesh.faces().to_vec(), n_vertices: mesh.n_vertices(), mass, factor, steps: options.steps })
    }

    /// The diffused face indicators `U = (M + t L_w)⁻¹ M F` (|F| × labels).
    pub fn diffuse(&self, face_soft: MatRef<'_, f64>) -> Result<Mat<f64>, SegmentError> {
        let n = self.mass.len();
        if face_soft.nrows() != n {
            return Err(SegmentError::ShapeMismatch {
                what: "face indicators (rows = faces)",
                expected: n,
                found: face_soft.nrows(),
            });
        }
        if let Some((row, column)) = (0..face_soft.ncols())
            .flat_map(|j| (0..n).map(move |i| (i, j)))
            .find(|&(i, j)| !face_soft[(i, j)].is_finite())
        {
            return Err(SegmentError::NonFinite { row, column });
        }
        let mut u = Mat::from_fn(n, face_soft.ncols(), |i, j| self.mass[i] * face_soft[(i, j)]);
        self.factor.solve_in_place(u.as_mut());
        Ok(u)
    }

    /// The refined labelling: a label column (of `vertex_soft`, |V| ×
    /// labels) per face, after `steps` rounds of diffusion and argmax; the
    /// face indicators start as the means of their corners' (module docs).
    pub fn refine(&self, vertex_soft: MatRef<'_, f64>) -> Result<Vec<usize>, SegmentError> {
        if vertex_soft.nrows() != self.n_vertices {
            return Err(SegmentError::ShapeMismatch {
                what: "soft labels (rows = vertices)",
                expected: self.n_vertices,
                found: vertex_soft.nrows(),
            });
        }
        let f = Mat::from_fn(self.faces.len(), vertex_soft.ncols(), |i, j| {
            self.faces[i].iter().map(|&v| vertex_soft[(v, j)]).sum::<f64>() / 3.0
        });
        let mut u = self.diffuse(f.as_ref())?;
        for _ in 1..self.steps {
            let hard = argmax(u.as_ref())?;
            let f = Mat::from_fn(u.nrows(), u.ncols(), |i, j| f64::from(hard[i] == j));
            u = self.diffuse(f.as_ref())?;
        }
        argmax(u.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use modlat_mesh::primitives::grid;

    /// A grid `[0, 4] × [0, 1]` folded along `x = 2` into a valley (concave
    /// when seen from the side the normals point to) or a ridge.
    fn folded(valley: bool) -> TriMesh {
        let g = grid(80, 20, 4.0, 1.0);
        let s = if valley { 1.0 } else { -1.0 };
        let flat_normal_up = {
            let p = g.corners(0);
            cross(sub(p[1], p[0]), sub(p[2], p[0]))[2] > 0.0
        };
        let s = if flat_normal_up { s } else { -s };
        g.map_positions(|p| [p[0], p[1], s * (p[0] - 2.0).abs()]).unwrap()
    }

    #[test]
    fn crease_factors_are_small_only_across_a_concave_fold() {
        let o = RefineOptions::default();
        for valley in [true, false] {
            let mesh = folded(valley);
            let f = crease_factors(&mesh, &o).unwrap();
            let on_fold = |(a, b): (usize, usize)| {
                let (pa, pb) = (mesh.positions()[a], mesh.positions()[b]);
                (pa[0] - 2.0).abs() < 1e-9 && (pb[0] - 2.0).abs() < 1e-9
            };
            let crossing: Vec<f64> = f.iter().filter(|(e, _)| on_fold(*e)).map(|(_, w)| *w).collect();
            assert!(crossing.len() >= 19);
            // 90° fold: 1 − cos = 1, so exp(−1/0.05) concave, exp(−0.1/0.05) convex.
            let expected = if valley { (-20.0f64).exp() } else { (-2.0f64).exp() };
            for w in crossing {
                assert!((w - expected).abs() < 1e-9 * expected.max(1e-12) + 1e-15, "{w} vs {expected}");
            }
            // Flat edges elsewhere: factor 1.
            let flat = f.iter().filter(|(e, _)| !on_fold(*e)).all(|(_, w)| *w > 1.0 - 1e-9);
            assert!(flat);
        }
    }

    #[test]
    fn the_boundary_moves_onto_a_concave_crease() {
        // Truth: left half (x < 2) label 0, right half label 1, split by a
        // valley at x = 2. The transferred boundary is misplaced at x = 2.25.
        let mesh = folded(true);
        let label = |x: f64| usize::from(x > 2.25);
        let f = Mat::from_fn(mesh.n_vertices(), 2, |i, j| f64::from(label(mesh.positions()[i][0]) == j));
        let x = |f: usize| mesh.corners(f).iter().map(|p| p[0]).sum::<f64>() / 3.0;
        let options = RefineOptions { time: 0.1, ..Default::default() };
        let got = BoundaryRefiner::new(&mesh, &options).unwrap().refine(f.as_ref()).unwrap();
        for (face, &l) in got.iter().enumerate() {
            assert_eq!(l, usize::from(x(face) > 2.0), "face at x = {}", x(face));
        }
        // Crease-blind diffusion of the same time leaves the boundary near 2.25.
        let blind = RefineOptions { sharpness: f64::INFINITY, ..options };
        let blind = BoundaryRefiner::new(&mesh, &blind).unwrap().refine(f.as_ref()).unwrap();
        let moved = blind.iter().enumerate().filter(|&(face, &l)| x(face) > 2.0 && x(face) < 2.2 && l == 1).count();
        assert_eq!(moved, 0, "crease-blind diffusion should not move the boundary to the crease");
        // Several steps carry a boundary further than one step of the same time.
        let far = |x: f64| usize::from(x > 2.5);
        let f = Mat::from_fn(mesh.n_vertices(), 2, |i, j| f64::from(far(mesh.positions()[i][0]) == j));
        let wrong = |steps: usize| {
            let r = BoundaryRefiner::new(&mesh, &RefineOptions { steps, ..options }).unwrap();
            let got = r.refine(f.as_ref()).unwrap();
            got.iter().enumerate().filter(|&(face, &l)| l != usize::from(x(face) > 2.0)).count()
        };
        let (one, five) = (wrong(1), wrong(5));
        assert!(one > 0 && five < one, "one step: {one} wrong faces, five steps: {five}");
    }

    #[test]
    fn diffusion_preserves_the_mass_of_every_indicator_and_partitions_unity() {
        let mesh = folded(false);
        let n = mesh.n_faces();
        let f = Mat::from_fn(n, 3, |i, j| f64::from(i % 3 == j));
        let r = BoundaryRefiner::new(&mesh, &RefineOptions::default()).unwrap();
        let u = r.diffuse(f.as_ref()).unwrap();
        for j in 0..3 {
            let before: f64 = (0..n).map(|i| r.mass[i] * f[(i, j)]).sum();
            let after: f64 = (0..n).map(|i| r.mass[i] * u[(i, j)]).sum();
            assert!((before - after).abs() < 1e-9 * before);
        }
        for i in 0..n {
            let s: f64 = (0..3).map(|j| u[(i, j)]).sum();
            assert!((s - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn bad_parameters_and_sizes_are_refused() {
        let mesh = folded(true);
        assert!(BoundaryRefiner::new(&mesh, &RefineOptions { time: 0.0, ..Default::default() }).is_err());
        assert!(BoundaryRefiner::new(&mesh, &RefineOptions { convex: 2.0, ..Default::default() }).is_err());
        assert!(BoundaryRefiner::new(&mesh, &RefineOptions { steps: 0, ..Default::default() }).is_err());
        let r = BoundaryRefiner::new(&mesh, &RefineOptions::default()).unwrap();
        assert!(matches!(r.diffuse(Mat::zeros(3, 2).as_ref()), Err(SegmentError::ShapeMismatch { .. })));
        assert!(matches!(r.refine(Mat::zeros(3, 2).as_ref()), Err(SegmentError::ShapeMismatch { .. })));
        let mut f = Mat::zeros(mesh.n_faces(), 2);
        f[(5, 1)] = f64::NAN;
        assert!(matches!(r.diffuse(f.as_ref()), Err(SegmentError::NonFinite { row: 5, column: 1 })));
    }
}
