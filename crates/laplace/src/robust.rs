//! The robust Laplacian of Sharp & Crane 2020, *A Laplacian for Nonmanifold Triangle Meshes*
//! (SGP 2020), for meshes that are non-manifold, badly triangulated or not meshes at all.
//!
//! The construction, following the paper's sections:
//! 1. **Tufted cover** (§4.2): every face is taken twice, once per orientation, and around every
//!    edge its `k` incident faces are glued into a cyclic book — the back of face `i` to the front
//!    of face `i + 1`. The result is an edge-manifold, oriented, closed surface whatever the input
//!    (a boundary edge glues a face to its own back; a manifold mesh becomes two copies of itself).
//!    Vertices are not duplicated, so the cover's Laplacian is a |V| × |V| matrix.
//! 2. **Intrinsic mollification** (§4.5): with `δ = mollify_factor · mean edge length`, the
//!    smallest `ε ≥ 0` is added to every edge length such that every triangle satisfies the
//!    triangle inequality with margin `δ`; zero-area and needle faces get well-defined angles.
//! 3. **Intrinsic Delaunay** (§4.3, after Bobenko & Springborn 2007): edges of the cover whose
//!    opposite angles sum above π are flipped, intrinsically (only edge lengths change; the
//!    vertex positions are never moved), until every edge is Delaunay. The flip of an edge lays the
//!    two triangles out in the plane and measures the other diagonal.
//! 4. **Cotangent weights** on the intrinsic Delaunay triangulation, which are all non-negative,
//!    so `L` is a symmetric M-matrix: positive semi-definite, `L · 1 = 0`; the **lumped mass** is a
//!    third of the intrinsic area of every incident triangle. Both are halved, because the cover
//!    holds every face twice.
//!
//! **Point clouds** (§5): every point's `k` nearest neighbours are projected onto its tangent plane
//! (the two leading principal directions of the neighbourhood), and the triangles of the 2D
//! Delaunay triangulation incident on the point (its Voronoi cell's neighbours, found by
//! half-plane clipping) are kept. The union of all these local triangles is a highly non-manifold
//! mesh whose every triangle appears about three times; its tufted-cover Laplacian and mass are
//! divided by 3.
//!
//! Key decisions: all of this is done on plain arrays (no half-edge library), sequentially; a flip
//! whose layout is degenerate (non-finite or violating the triangle inequality) is skipped rather
//! than trusted, and the flip count is bounded, so no input can make it loop or produce NaN.

use faer::sparse::Triplet;
use modlat_mesh::TriMesh;

use crate::{LaplaceError, Mass, MassKind, SparseMat};

/// Which Laplace–Beltrami discretisation a spectrum is built on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaplacianKind {
    /// The cotangent Laplacian of the mesh as given ([`crate::cotan_laplacian`]).
    #[default]
    Cotan,
    /// The robust Laplacian of Sharp & Crane 2020 ([`robust_laplacian`], [`point_cloud_laplacian`]).
    Robust,
}

impl LaplacianKind {
    /// The lower-case name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cotan => "cotan",
            Self::Robust => "robust",
        }
    }
}

impl std::str::FromStr for LaplacianKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cotan" => Ok(Self::Cotan),
            "robust" => Ok(Self::Robust),
            other => Err(format!("unknown Laplacian {other:?} (cotan or robust)")),
        }
    }
}

/// Options of [`robust_laplacian`] and [`point_cloud_laplacian`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustOptions {
    /// Mollification margin `δ` as a fraction of the mean edge length (§4.5; the paper's 1e-5).
    pub mollify_factor: f64,
    /// Neighbours of every point of a point cloud (§5; the paper's 30).
    pub neighbors: usize,
    /// Upper bound on the number of intrinsic flips, as a multiple of the number of edges.
    pub max_flips_per_edge: usize,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self { mollify_factor: 1e-5, neighbors: 30, max_flips_per_edge: 100 }
    }
}

/// The robust `L` and lumped `M`, with what the construction did.
#[derive(Debug, Clone)]
pub struct RobustOperators {
    /// `L`, |V| × |V|, symmetric positive semi-definite, `L · 1 = 0`.
    pub stiffness: SparseMat,
    /// The lumped (diagonal) mass of the intrinsic triangulation.
    pub mass: Mass,
    /// Intrinsic edge flips performed.
    pub flips: usize,
    /// Flips skipped, summed over all passes: their layout was degenerate,
    /// or the flip budget was spent (an edge skipped in two passes counts twice).
    pub skipped_flips: usize,
    /// Passes over the edges until one flipped nothing (or the budget was spent).
    pub passes: usize,
    /// Edges of the cover left non-Delaunay at the end (0: the triangulation is
    /// intrinsic Delaunay and every cotangent weight is non-negative). Not an
    /// error: the operators are still symmetric, `L · 1 = 0`, with a few
    /// negative weights; [`RobustOperators::is_delaunay`] says which case it is.
    pub non_delaunay_edges: usize,
    /// Whether the flip budget (`max_flips_per_edge` × edges) ran out.
    pub budget_exhausted: bool,
    /// The length `ε` added to every edge by the mollification (0 when none was needed).
    pub mollify_epsilon: f64,
    /// Triangles of the input (for a point cloud: of the union of the local triangulations).
    pub n_triangles: usize,
}

impl RobustOperators {
    /// Whether the intrinsic triangulation ended Delaunay (no edge left to flip).
    pub fn is_delaunay(&self) -> bool {
        self.non_delaunay_edges == 0
    }
}

/// What the intrinsic Delaunay flips did.
struct FlipReport {
    flips: usize,
    skipped: usize,
    passes: usize,
    non_delaunay: usize,
    exhausted: bool,
}

/// The robust Laplacian of a triangle mesh (tufted cover, mollification, intrinsic Delaunay,
/// cotangent weights); see the module docs.
///
/// Accepts what [`crate::cotan_laplacian`] refuses: zero-area, duplicate and non-manifold faces.
/// Errors: a vertex no face uses ([`LaplaceError::ZeroMass`]: its row of `M` would be zero).
pub fn robust_laplacian(mesh: &TriMesh, options: &RobustOptions) -> Result<RobustOperators, LaplaceError> {
    tufted_laplacian(mesh.positions(), mesh.faces(), options, 1.0)
}

/// The robust Laplacian of a point cloud: the tufted-cover Laplacian of the union of the
/// local tangent-plane Delaunay triangulations of every point's `options.neighbors` nearest
/// neighbours, divided by 3 (§5). Also returns the union of the local triangles, with every
/// triangle once, as a mesh on the same points (for what needs faces, such as curvature).
///
/// Errors: fewer than 3 points, a non-finite coordinate, fewer than 2 neighbours asked for, or a
/// point no local triangle uses (e.g. all its neighbours coincide with it), named by index.
pub fn point_cloud_laplacian(
    points: &[[f64; 3]],
    options: &RobustOptions,
) -> Result<(RobustOperators, TriMesh), LaplaceError> {
    let n = points.len();
    if n < 3 {
        return Err(LaplaceError::BadInput { what: format!("a point cloud needs at least 3 points, found {n}") });
    }
    if let Some(v) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(LaplaceError::BadInput { what: format!("point {v} has a non-finite coordinate") });
    }
    if options.neighbors < 2 {
        return Err(LaplaceError::BadInput {
            what: format!("a point cloud Laplacian needs at least 2 neighbours per point, {} given", options.neighbors),
        });
    }
    let k = options.neighbors.min(n - 1);
    let neighbours = nearest_neighbours(points, k);
    let mut triangles = Vec::new();
    for (i, nb) in neighbours.iter().enumerate() {
        local_triangles(points, i, nb, &mut triangles);
    }
    let operators = tufted_laplacian(points, &triangles, options, 3.0)?;
    let mut unique: Vec<[usize; 3]> = triangles
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort_unstable();
            s
        })
        .collect();
    unique.sort_unstable();
    unique.dedup();
    let mesh = TriMesh::new(points.to_vec(), unique)
        .map_err(|e| LaplaceError::BadInput { what: format!("local triangulation of the point cloud: {e}") })?;
    Ok((operators, mesh))
}

/// The cover's half-edge arrays: cover face `c` has corners `3c..3c+3`; half-edge `h` runs from
/// corner `h` to the next corner of its face; `twin[h]` is the half-edge glued to it.
struct Cover {
    vertex: Vec<usize>,
    twin: Vec<usize>,
    length: Vec<f64>,
}

const fn next(h: usize) -> usize {
    if h % 3 == 2 { h - 2 } else { h + 1 }
}

const fn prev(h: usize) -> usize {
    if h.is_multiple_of(3) { h + 2 } else { h - 1 }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl Cover {
    /// The tufted cover of `faces` (§4.2), with Euclidean edge lengths.
    fn new(positions: &[[f64; 3]], faces: &[[usize; 3]]) -> Self {
        let nf = faces.len();
        let mut vertex = Vec::with_capacity(6 * nf);
        for f in faces {
            vertex.extend_from_slice(&[f[0], f[1], f[2]]);
            vertex.extend_from_slice(&[f[0], f[2], f[1]]);
        }
        let length: Vec<f64> =
            (0..vertex.len()).map(|h| distance(positions[vertex[h]], positions[vertex[next(h)]])).collect();
        // For every undirected edge, the half-edges on it, grouped by face: (min, max, face, h).
        let mut sides: Vec<(usize, usize, usize, usize)> = (0..vertex.len())
            .map(|h| {
                let (a, b) = (vertex[h], vertex[next(h)]);
                (a.min(b), a.max(b), h / 6, h)
            })
            .collect();
        sides.sort_unstable();
        let mut twin = vec![usize::MAX; vertex.len()];
        let mut start = 0;
        while start < sides.len() {
            let (a, b) = (sides[start].0, sides[start].1);
            let mut end = start;
            while end < sides.len() && sides[end].0 == a && sides[end].1 == b {
                end += 1;
            }
            // Each face on the edge has two half-edges on it (one per copy): `up` runs a → b,
            // `down` runs b → a. Glue the `down` of face i to the `up` of face i + 1, cyclically.
            let group = &sides[start..end];
            let faces_on_edge = group.len() / 2;
            let (mut up, mut down) = (Vec::with_capacity(faces_on_edge), Vec::with_capacity(faces_on_edge));
            for &(_, _, _, h) in group {
                if vertex[h] == a { up.push(h) } else { down.push(h) }
            }
            for i in 0..up.len().min(down.len()) {
                let (d, u) = (down[i], up[(i + 1) % up.len()]);
                twin[d] = u;
                twin[u] = d;
            }
            start = end;
        }
        Self { vertex, twin, length }
    }

    /// Area of the cover face of half-edge `h` by Heron's formula (stable form).
    fn area(&self, h: usize) -> f64 {
        let mut s = [self.length[h], self.length[next(h)], self.length[prev(h)]];
        s.sort_unstable_by(|x, y| y.total_cmp(x));
        let [a, b, c] = s;
        let q = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
        0.25 * q.max(0.0).sqrt()
    }

    /// Cotangent of the angle opposite half-edge `h` in its face.
    fn cot_opposite(&self, h: usize) -> f64 {
        let (a, b, c) = (self.length[next(h)], self.length[prev(h)], self.length[h]);
        let area = self.area(h);
        if area > 0.0 { (a * a + b * b - c * c) / (4.0 * area) } else { 0.0 }
    }

    fn is_delaunay(&self, h: usize) -> bool {
        let t = self.twin[h];
        self.cot_opposite(h) + self.cot_opposite(t) >= -1e-12
    }

    /// Flips the edge of `h` intrinsically; false (and nothing changed) when it cannot be laid out.
    fn flip(&mut self, h: usize) -> bool {
        let t = self.twin[h];
        let (fa, fb) = (h / 3, t / 3);
        if fa == fb {
            return false;
        }
        // Face A = (i, j, k) with h = i→j; face B = (j, i, l) with t = j→i.
        let (a1, a2, b1, b2) = (next(h), prev(h), next(t), prev(t));
        let (i, j, k, l) = (self.vertex[h], self.vertex[t], self.vertex[a2], self.vertex[b2]);
        // k = l (the two copies of a face glued along a boundary edge) gives a loop edge k–k:
        // legal in an intrinsic triangulation, and it adds nothing to L.
        let (lij, ljk, lki, lil, llj) =
            (self.length[h], self.length[a1], self.length[a2], self.length[b1], self.length[b2]);
        // Lay out i = (0, 0), j = (lij, 0), k above and l below the x axis.
        let place = |d_i: f64, d_j: f64, below: bool| {
            let x = (lij * lij + d_i * d_i - d_j * d_j) / (2.0 * lij);
            let y = (d_i * d_i - x * x).max(0.0).sqrt();
            (x, if below { -y } else { y })
        };
        let (pk, pl) = (place(lki, ljk, false), place(lil, llj, true));
        let lkl = ((pk.0 - pl.0).powi(2) + (pk.1 - pl.1).powi(2)).sqrt();
        let valid = |a: f64, b: f64, c: f64| a + b > c && b + c > a && c + a > b;
        if !(lkl.is_finite() && lkl > 0.0 && valid(lki, lil, lkl) && valid(llj, ljk, lkl)) {
            return false;
        }
        // New faces: A' = (k, i, l) over slots [a2, b1, new], B' = (l, j, k) over [b2, a1, new].
        let (na, nb) = (3 * fa, 3 * fb);
        let old = [a2, b1, b2, a1];
        let new = [na, na + 1, nb, nb + 1];
        let outer: Vec<(usize, f64)> = old.iter().map(|&o| (self.twin[o], self.length[o])).collect();
        let remap = |x: usize| old.iter().position(|&o| o == x).map_or(x, |p| new[p]);
        self.vertex[na..na + 3].copy_from_slice(&[k, i, l]);
        self.vertex[nb..nb + 3].copy_from_slice(&[l, j, k]);
        for (p, &(tw, len)) in outer.iter().enumerate() {
            let tw = remap(tw);
            self.twin[new[p]] = tw;
            self.twin[tw] = new[p];
            self.length[new[p]] = len;
        }
        let (ea, eb) = (na + 2, nb + 2);
        self.twin[ea] = eb;
        self.twin[eb] = ea;
        self.length[ea] = lkl;
        self.length[eb] = lkl;
        true
    }

    /// Flips to an intrinsic Delaunay triangulation. Passes over all edges repeat until one
    /// flips nothing (or the flip budget is spent); the report counts the flips skipped over all
    /// passes and the edges left non-Delaunay.
    fn delaunay(&mut self, max_flips: usize) -> FlipReport {
        let (mut flips, mut skipped, mut passes) = (0, 0, 0);
        loop {
            let before = flips;
            skipped += self.delaunay_pass(max_flips, &mut flips);
            passes += 1;
            if flips == before || flips >= max_flips {
                break;
            }
        }
        let non_delaunay = (0..self.vertex.len()).filter(|&h| h < self.twin[h] && !self.is_delaunay(h)).count();
        FlipReport { flips, skipped, passes, non_delaunay, exhausted: flips >= max_flips && non_delaunay > 0 }
    }

    /// One stack-driven pass: every edge, and the outer edges of every flipped pair; returns the
    /// flips skipped.
    fn delaunay_pass(&mut self, max_flips: usize, flips: &mut usize) -> usize {
        let mut queued = vec![true; self.vertex.len()];
        let mut stack: Vec<usize> = (0..self.vertex.len()).filter(|&h| h < self.twin[h]).collect();
        let mut skipped = 0;
        while let Some(h) = stack.pop() {
            let t = self.twin[h];
            queued[h] = false;
            queued[t] = false;
            if self.is_delaunay(h) {
                continue;
            }
            if *flips >= max_flips || !self.flip(h) {
                skipped += 1;
                continue;
            }
            *flips += 1;
            // The four outer edges of the new pair may have become non-Delaunay.
            for e in [h / 3 * 3, h / 3 * 3 + 1, t / 3 * 3, t / 3 * 3 + 1] {
                let e = e.min(self.twin[e]);
                if !queued[e] {
                    queued[e] = true;
                    queued[self.twin[e]] = true;
                    stack.push(e);
                }
            }
        }
        skipped
    }
}

/// `L` and lumped `M` of the tufted cover of `faces`, divided by `2 · multiplicity`.
fn tufted_laplacian(
    positions: &[[f64; 3]],
    faces: &[[usize; 3]],
    options: &RobustOptions,
    multiplicity: f64,
) -> Result<RobustOperators, LaplaceError> {
    let n = positions.len();
    if faces.is_empty() {
        return Err(LaplaceError::BadInput { what: "no triangles to build a Laplacian on".into() });
    }
    if let Some(v) = positions.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(LaplaceError::BadInput { what: format!("vertex {v} has a non-finite coordinate") });
    }
    if let Some(f) =
        faces.iter().position(|f| f.iter().any(|&v| v >= n) || f[0] == f[1] || f[1] == f[2] || f[0] == f[2])
    {
        return Err(LaplaceError::BadInput { what: format!("face {f} has an out-of-range or repeated index") });
    }
    let mut cover = Cover::new(positions, faces);
    // Mollification (§4.5): every triangle inequality holds with margin δ after adding ε.
    let mean = cover.length.iter().sum::<f64>() / cover.length.len() as f64;
    if !(mean.is_finite() && mean > 0.0) {
        return Err(LaplaceError::BadInput { what: "every edge has zero length (all vertices coincide)".into() });
    }
    let delta = options.mollify_factor * mean;
    let mut epsilon: f64 = 0.0;
    for h in 0..cover.length.len() {
        let (a, b, c) = (cover.length[h], cover.length[next(h)], cover.length[prev(h)]);
        epsilon = epsilon.max(delta - (b + c - a));
    }
    if epsilon > 0.0 {
        cover.length.iter_mut().for_each(|l| *l += epsilon);
    }
    let max_flips = options.max_flips_per_edge.saturating_mul(cover.length.len());
    let flipped = cover.delaunay(max_flips);
    let scale = 0.5 / multiplicity;
    let mut triplets = Vec::with_capacity(4 * cover.length.len());
    let mut diagonal = vec![0.0; n];
    for h in 0..cover.length.len() {
        let w = 0.5 * cover.cot_opposite(h) * scale;
        let (a, b) = (cover.vertex[h], cover.vertex[next(h)]);
        triplets.extend([Triplet::new(a, b, -w), Triplet::new(b, a, -w), Triplet::new(a, a, w), Triplet::new(b, b, w)]);
        if h.is_multiple_of(3) {
            let third = cover.area(h) * scale / 3.0;
            for c in 0..3 {
                diagonal[cover.vertex[h + c]] += third;
            }
        }
    }
    // Each undirected cover edge has two half-edges, each adding its own cotangent once: the weight
    // of an edge is (cot α + cot β) / 2, as for the cotangent Laplacian.
    if let Some(vertex) = diagonal.iter().position(|&m| !(m > 0.0 && m.is_finite())) {
        return Err(LaplaceError::ZeroMass { vertex });
    }
    let stiffness = SparseMat::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| LaplaceError::ShapeMismatch { what: format!("assembling the robust L: {e:?}") })?;
    if stiffness.val().iter().any(|v| !v.is_finite()) {
        return Err(LaplaceError::NonFinite { matrix: "robust L" });
    }
    let mass_triplets: Vec<_> = diagonal.iter().enumerate().map(|(i, &m)| Triplet::new(i, i, m)).collect();
    let matrix = SparseMat::try_new_from_triplets(n, n, &mass_triplets)
        .map_err(|e| LaplaceError::ShapeMismatch { what: format!("assembling the robust M: {e:?}") })?;
    let mass = Mass { kind: MassKind::Barycentric, diagonal, matrix };
    Ok(RobustOperators {
        stiffness,
        mass,
        flips: flipped.flips,
        skipped_flips: flipped.skipped,
        passes: flipped.passes,
        non_delaunay_edges: flipped.non_delaunay,
        budget_exhausted: flipped.exhausted,
        mollify_epsilon: epsilon.max(0.0),
        n_triangles: faces.len(),
    })
}

/// The `k` nearest other points of every point (brute force per point over a uniform grid).
fn nearest_neighbours(points: &[[f64; 3]], k: usize) -> Vec<Vec<usize>> {
    let grid = Grid::new(points, k);
    (0..points.len()).map(|i| grid.nearest(points, i, k)).collect()
}

/// A uniform grid of points with about `k` points per occupied cell.
struct Grid {
    lo: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    cells: std::collections::HashMap<[usize; 3], Vec<usize>>,
}

impl Grid {
    fn new(points: &[[f64; 3]], k: usize) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let extent: Vec<f64> = (0..3).map(|d| hi[d] - lo[d]).collect();
        let diagonal = extent.iter().map(|e| e * e).sum::<f64>().sqrt();
        // Cells of side such that a surface of the bounding box's size gives ~k points per cell.
        let cells_wanted = (points.len() as f64 / k.max(1) as f64).max(1.0);
        let area =
            (extent[0] * extent[1] + extent[1] * extent[2] + extent[0] * extent[2]).max(diagonal * diagonal * 1e-6);
        let mut cell = (area / cells_wanted).sqrt();
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0;
        }
        let dims = [0, 1, 2].map(|d| ((extent[d] / cell).floor() as usize).saturating_add(1).min(1 << 20));
        let mut cells: std::collections::HashMap<[usize; 3], Vec<usize>> = std::collections::HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(Self::key(lo, cell, dims, *p)).or_default().push(i);
        }
        Self { lo, cell, dims, cells }
    }

    fn key(lo: [f64; 3], cell: f64, dims: [usize; 3], p: [f64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|d| (((p[d] - lo[d]) / cell).floor().max(0.0) as usize).min(dims[d] - 1))
    }

    /// The `k` nearest points to point `i` (other than `i`), nearest first.
    fn nearest(&self, points: &[[f64; 3]], i: usize, k: usize) -> Vec<usize> {
        let p = points[i];
        let c = Self::key(self.lo, self.cell, self.dims, p);
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        let max_ring = self.dims.iter().copied().max().unwrap_or(1);
        for ring in 0..=max_ring {
            // A ring of more cells than there are points: scanning all points is cheaper.
            if (2 * ring + 1).saturating_pow(3) > 8 * points.len() {
                return brute_force_nearest(points, i, k);
            }
            // Every point outside the rings searched so far is at least (ring - 1) cells away.
            if best.len() == k {
                let reach = (ring as f64 - 1.0).max(0.0) * self.cell;
                if best[k - 1].0 <= reach * reach {
                    break;
                }
            }
            let r = ring as isize;
            for dx in -r..=r {
                for dy in -r..=r {
                    for dz in -r..=r {
                        if dx.abs().max(dy.abs()).max(dz.abs()) != r {
                            continue;
                        }
                        let q = [c[0] as isize + dx, c[1] as isize + dy, c[2] as isize + dz];
                        if q.iter().zip(self.dims).any(|(&x, d)| x < 0 || x >= d as isize) {
                            continue;
                        }
                        let Some(list) = self.cells.get(&[q[0] as usize, q[1] as usize, q[2] as usize]) else {
                            continue;
                        };
                        for &j in list {
                            if j == i {
                                continue;
                            }
                            let d2 = (0..3).map(|d| (points[j][d] - p[d]).powi(2)).sum::<f64>();
                            if best.len() < k || d2 < best[k - 1].0 {
                                let at = best.partition_point(|&(e, m)| (e, m) < (d2, j));
                                best.insert(at, (d2, j));
                                best.truncate(k);
                            }
                        }
                    }
                }
            }
        }
        best.into_iter().map(|(_, j)| j).collect()
    }
}

/// The `k` nearest points to point `i` (other than `i`) by scanning all points.
fn brute_force_nearest(points: &[[f64; 3]], i: usize, k: usize) -> Vec<usize> {
    let p = points[i];
    let mut all: Vec<(f64, usize)> = (0..points.len())
        .filter(|&j| j != i)
        .map(|j| ((0..3).map(|d| (points[j][d] - p[d]).powi(2)).sum::<f64>(), j))
        .collect();
    all.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(k);
    all.into_iter().map(|(_, j)| j).collect()
}

/// Appends the triangles of the tangent-plane Delaunay triangulation of `i` and its neighbours
/// that are incident on `i`: the neighbours whose bisectors bound `i`'s Voronoi cell, in angular
/// order, give a triangle for every two consecutive ones meeting at a cell vertex.
fn local_triangles(points: &[[f64; 3]], i: usize, neighbours: &[usize], out: &mut Vec<[usize; 3]>) {
    let p = points[i];
    let rel: Vec<[f64; 3]> = neighbours.iter().map(|&j| [0, 1, 2].map(|d| points[j][d] - p[d])).collect();
    let Some((e1, e2)) = tangent_basis(&rel) else { return };
    let flat: Vec<(f64, f64)> = rel
        .iter()
        .map(|r| (r[0] * e1[0] + r[1] * e1[1] + r[2] * e1[2], r[0] * e2[0] + r[1] * e2[1] + r[2] * e2[2]))
        .collect();
    let radius = flat.iter().map(|(x, y)| x.hypot(*y)).fold(0.0, f64::max);
    if !(radius > 0.0 && radius.is_finite()) {
        return;
    }
    // The cell starts as a box far outside the neighbourhood; edges carry the generator that made
    // them (`usize::MAX` for the box).
    const BOX: usize = usize::MAX;
    let b = 1e3 * radius;
    let mut cell: Vec<((f64, f64), usize)> = vec![((-b, -b), BOX), ((b, -b), BOX), ((b, b), BOX), ((-b, b), BOX)];
    for (m, &(qx, qy)) in flat.iter().enumerate() {
        let h = 0.5 * (qx * qx + qy * qy);
        if h <= 1e-24 * radius * radius {
            continue; // a point on top of i: no bisector
        }
        // Keep the half-plane x·q ≤ |q|²/2.
        let side = |v: (f64, f64)| v.0 * qx + v.1 * qy - h;
        let mut clipped = Vec::with_capacity(cell.len() + 1);
        for t in 0..cell.len() {
            let (v, label) = cell[t];
            let (w, _) = cell[(t + 1) % cell.len()];
            let (sv, sw) = (side(v), side(w));
            if sv <= 0.0 {
                clipped.push((v, label));
            }
            if (sv <= 0.0) != (sw <= 0.0) {
                let s = sv / (sv - sw);
                let x = (v.0 + s * (w.0 - v.0), v.1 + s * (w.1 - v.1));
                // Entering the kept side continues the old edge; leaving it starts the bisector.
                clipped.push((x, if sv <= 0.0 { m } else { label }));
            }
        }
        cell = clipped;
        if cell.len() < 3 {
            return;
        }
    }
    for t in 0..cell.len() {
        let (a, b) = (cell[t].1, cell[(t + 1) % cell.len()].1);
        if a != BOX && b != BOX && a != b {
            out.push([i, neighbours[a], neighbours[b]]);
        }
    }
}

/// The two leading principal directions of a neighbourhood (relative positions).
fn tangent_basis(rel: &[[f64; 3]]) -> Option<([f64; 3], [f64; 3])> {
    let mut c = [[0.0; 3]; 3];
    for r in rel {
        for a in 0..3 {
            for b in 0..3 {
                c[a][b] += r[a] * r[b];
            }
        }
    }
    // The normal is the eigenvector of the smallest eigenvalue: power iteration on (tr·I − C).
    let trace = c[0][0] + c[1][1] + c[2][2];
    if !(trace > 0.0 && trace.is_finite()) {
        return None;
    }
    let shifted = |v: [f64; 3]| [0, 1, 2].map(|a| trace * v[a] - (0..3).map(|b| c[a][b] * v[b]).sum::<f64>());
    let normalise = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.0 && n.is_finite() { Some(v.map(|x| x / n)) } else { None }
    };
    let mut normal = normalise([0.577_350_269, 0.577_350_27, 0.577_350_269_2])?;
    for _ in 0..100 {
        normal = normalise(shifted(normal)).unwrap_or(normal);
    }
    // Any unit vector orthogonal to the normal, and the third by the cross product.
    let pick = if normal[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let dot = pick[0] * normal[0] + pick[1] * normal[1] + pick[2] * normal[2];
    let e1 = normalise([0, 1, 2].map(|a| pick[a] - dot * normal[a]))?;
    let e2 = [
        normal[1] * e1[2] - normal[2] * e1[1],
        normal[2] * e1[0] - normal[0] * e1[2],
        normal[0] * e1[1] - normal[1] * e1[0],
    ];
    Some((e1, e2))
}
