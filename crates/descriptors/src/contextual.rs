//! Contextual features in the spirit of Kalogerakis, Hertzmann & Singh 2010
//! (the training set of the paper's §4.2 and Table 2): principal curvatures
//! and derived quantities at several scales, PCA of local neighbourhoods at
//! several radii, and the shape diameter function.
//!
//! * [`PrincipalCurvatures`] (`princ`): at every diffusion time `t`, the
//!   mean and Gaussian curvature diffused by `(M + tL) u = M f`, and from
//!   them `κ₁,₂ = H ± √max(H² − K, 0)`; four columns per scale: κ₁, κ₂,
//!   curvedness `√((κ₁² + κ₂²)/2)` and shape index
//!   `(2/π) atan((κ₁ + κ₂)/(κ₁ − κ₂))` (±1 at umbilics, by the sign of H).
//! * [`LocalPca`] (`pca`): the eigenvalues `λ₁ ≥ λ₂ ≥ λ₃` of the
//!   area-weighted covariance of the vertices within Euclidean distance `r`;
//!   three columns per radius: `λ₂/λ₁`, `λ₃/λ₁` and `λ₃/(λ₁+λ₂+λ₃)`.
//! * [`ShapeDiameter`] (`sdf`): the shape diameter function (Shapira, Shamir
//!   & Cohen-Or 2008): rays in a 60° cone around the inward normal, the
//!   lengths within one standard deviation of their median averaged
//!   (weighted by the cosine of the angle to the normal), divided by
//!   `√area`; one column per diffusion time (t = 0 is the raw function).
//!   Rays are cast through a bounding-volume hierarchy of the faces built
//!   here (median splits, Möller–Trumbore intersection).

use std::f64::consts::PI;

use faer::Mat;
use modlat_mesh::{TriMesh, cross, dot, norm, sub};
use rayon::prelude::*;

use crate::curvature::{gaussian_curvature, mean_curvature, vertex_normals};
use crate::{Column, Descriptor, DescriptorError, DescriptorInput, Descriptors};

fn check_scales(family: &str, what: &str, v: &[f64]) -> Result<(), DescriptorError> {
    if v.is_empty() {
        return Err(DescriptorError::BadParameter { family: family.into(), reason: format!("no {what}") });
    }
    if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        return Err(DescriptorError::BadParameter {
            family: family.into(),
            reason: format!("{what} must be finite and >= 0, got {x}"),
        });
    }
    Ok(())
}

/// Principal curvatures and derived quantities at several diffusion times.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PrincipalCurvatures {
    /// Diffusion times, ≥ 0 (four columns each).
    pub times: Vec<f64>,
}

/// κ₁ ≥ κ₂, curvedness and shape index from H and K.
pub fn principal_from_mean_gauss(h: f64, k: f64) -> [f64; 4] {
    let d = (h * h - k).max(0.0).sqrt();
    let (k1, k2) = (h + d, h - d);
    let curvedness = ((k1 * k1 + k2 * k2) / 2.0).sqrt();
    let shape_index = if k1 - k2 > 1e-12 * curvedness.max(1e-300) {
        (2.0 / PI) * ((k1 + k2) / (k1 - k2)).atan()
    } else if h >= 0.0 {
        1.0
    } else {
        -1.0
    };
    [k1, k2, curvedness, shape_index]
}

impl Descriptor for PrincipalCurvatures {
    fn name(&self) -> &str {
        "princ"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_scales("princ", "times", &self.times)?;
        let mesh = input.mesh_for("princ")?;
        let ops = input.operators_for("princ")?;
        let n = mesh.n_vertices();
        let h = mean_curvature(mesh, &ops.stiffness, &ops.mass)?;
        let k = gaussian_curvature(mesh, &ops.mass)?;
        let both = Mat::from_fn(n, 2, |i, j| if j == 0 { h[i] } else { k[i] });
        let solved = ops.heat.diffuse_many(both.as_ref(), &self.times)?;
        let mut values = Mat::zeros(n, 4 * self.times.len());
        let mut columns = Vec::with_capacity(4 * self.times.len());
        for (s, (u, &t)) in solved.iter().zip(&self.times).enumerate() {
            for i in 0..n {
                let q = principal_from_mean_gauss(u[(i, 0)], u[(i, 1)]);
                for (c, x) in q.iter().enumerate() {
                    values[(i, 4 * s + c)] = *x;
                }
            }
            for what in ["k1", "k2", "curvedness", "shape_index"] {
                columns.push(Column::named("princ", format!("princ[{what},t={t:e}]")));
            }
        }
        Descriptors::new(values, columns)
    }
}

/// Vertex areas: a third of every incident face's area.
pub(crate) fn vertex_areas(mesh: &TriMesh) -> Vec<f64> {
    let mut a = vec![0.0; mesh.n_vertices()];
    for (f, face) in mesh.faces().iter().enumerate() {
        let third = mesh.face_area(f) / 3.0;
        for &v in face {
            a[v] += third;
        }
    }
    a
}

/// A uniform grid of vertices with cells of side `cell`.
pub(crate) struct Grid {
    cell: f64,
    lo: [f64; 3],
    dims: [usize; 3],
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Grid {
    pub(crate) fn new(points: &[[f64; 3]], cell: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let dims = [0, 1, 2].map(|d| (((hi[d] - lo[d]) / cell).floor() as usize + 1).min(1 << 10));
        let cell = (0..3).map(|d| (hi[d] - lo[d]) / dims[d] as f64).fold(cell, f64::max);
        let key = |p: &[f64; 3]| -> usize {
            let c = [0, 1, 2].map(|d| (((p[d] - lo[d]) / cell) as usize).min(dims[d] - 1));
            (c[2] * dims[1] + c[1]) * dims[0] + c[0]
        };
        let n_cells = dims[0] * dims[1] * dims[2];
        let mut count = vec![0usize; n_cells + 1];
        for p in points {
            count[key(p) + 1] += 1;
        }
        for i in 0..n_cells {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0; points.len()];
        for (i, p) in points.iter().enumerate() {
            let k = key(p);
            items[fill[k]] = i;
            fill[k] += 1;
        }
        Self { cell, lo, dims, start: count, items }
    }

    /// Calls `visit` with every point index in the cells within `r` of `p`.
    pub(crate) fn near(&self, p: &[f64; 3], r: f64, mut visit: impl FnMut(usize)) {
        let range = |d: usize| {
            let a = ((p[d] - r - self.lo[d]) / self.cell).floor().max(0.0) as usize;
            let b = (((p[d] + r - self.lo[d]) / self.cell).floor().max(0.0) as usize).min(self.dims[d] - 1);
            (a.min(self.dims[d] - 1), b)
        };
        let ((x0, x1), (y0, y1), (z0, z1)) = (range(0), range(1), range(2));
        for z in z0..=z1 {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let k = (z * self.dims[1] + y) * self.dims[0] + x;
                    for &i in &self.items[self.start[k]..self.start[k + 1]] {
                        visit(i);
                    }
                }
            }
        }
    }
}

/// Eigenvalues of a symmetric 3 × 3 matrix, descending (closed form).
fn sym3_eigenvalues(m: [[f64; 3]; 3]) -> [f64; 3] {
    let p1 = m[0][1].powi(2) + m[0][2].powi(2) + m[1][2].powi(2);
    let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    if p1 <= 1e-300 {
        let mut e = [m[0][0], m[1][1], m[2][2]];
        e.sort_by(|a, b| b.total_cmp(a));
        return e;
    }
    let p2 = (m[0][0] - q).powi(2) + (m[1][1] - q).powi(2) + (m[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (m[i][j] - if i == j { q } else { 0.0 }) / p));
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1]) - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * PI / 3.0).cos();
    [e1, 3.0 * q - e1 - e3, e3]
}

/// PCA of local neighbourhoods at several radii.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocalPca {
    /// Neighbourhood radii (absolute lengths, > 0; three columns each).
    pub radii: Vec<f64>,
}

impl Descriptor for LocalPca {
    fn name(&self) -> &str {
        "pca"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_scales("pca", "radii", &self.radii)?;
        if self.radii.iter().any(|&r| r <= 0.0) {
            return Err(DescriptorError::BadParameter { family: "pca".into(), reason: "radii must be > 0".into() });
        }
        let mesh = input.mesh_for("pca")?;
        let points = mesh.positions();
        let weights = vertex_areas(mesh);
        let r_max = self.radii.iter().copied().fold(0.0, f64::max);
        let grid = Grid::new(points, r_max);
        let nr = self.radii.len();
        let rows: Vec<Vec<f64>> = (0..points.len())
            .into_par_iter()
            .map(|v| {
                let p = points[v];
                // Weighted sums of 1, x and x xᵀ (centred on p) per radius.
                let mut acc = vec![[0.0f64; 10]; nr];
                grid.near(&p, r_max, |u| {
                    let d = sub(points[u], p);
                    let d2 = dot(d, d);
                    let w = weights[u];
                    for (s, &r) in self.radii.iter().enumerate() {
                        if d2 <= r * r {
                            let a = &mut acc[s];
                            a[0] += w;
                            a[1] += w * d[0];
                            a[2] += w * d[1];
                            a[3] += w * d[2];
                            a[4] += w * d[0] * d[0];
                            a[5] += w * d[0] * d[1];
                            a[6] += w * d[0] * d[2];
                            a[7] += w * d[1] * d[1];
                            a[8] += w * d[1] * d[2];
                            a[9] += w * d[2] * d[2];
                        }
                    }
                });
                let mut row = Vec::with_capacity(3 * nr);
                for a in &acc {
                    let sw = a[0].max(1e-300);
                    let m = [a[1] / sw, a[2] / sw, a[3] / sw];
                    let c = |i: usize, x: usize, y: usize| a[i] / sw - m[x] * m[y];
                    let cov = [
                        [c(4, 0, 0), c(5, 0, 1), c(6, 0, 2)],
                        [c(5, 0, 1), c(7, 1, 1), c(8, 1, 2)],
                        [c(6, 0, 2), c(8, 1, 2), c(9, 2, 2)],
                    ];
                    let [l1, l2, l3] = sym3_eigenvalues(cov).map(|x| x.max(0.0));
                    let (l1s, sum) = (l1.max(1e-300), (l1 + l2 + l3).max(1e-300));
                    row.extend([l2 / l1s, l3 / l1s, l3 / sum]);
                }
                row
            })
            .collect();
        let values = Mat::from_fn(points.len(), 3 * nr, |i, j| rows[i][j]);
        let mut columns = Vec::with_capacity(3 * nr);
        for &r in &self.radii {
            for what in ["l2/l1", "l3/l1", "l3/sum"] {
                columns.push(Column::named("pca", format!("pca[{what},r={r:e}]")));
            }
        }
        Descriptors::new(values, columns)
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Aabb {
    fn empty() -> Self {
        Self { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] }
    }
    fn grow(&mut self, p: [f64; 3]) {
        for (d, x) in p.into_iter().enumerate() {
            self.lo[d] = self.lo[d].min(x);
            self.hi[d] = self.hi[d].max(x);
        }
    }
    /// Whether the ray `o + t dir` (`inv` = 1/dir) meets the box for some `0 ≤ t ≤ t_max`.
    fn hit(&self, o: [f64; 3], inv: [f64; 3], t_max: f64) -> bool {
        let (mut t0, mut t1) = (0.0f64, t_max);
        for d in 0..3 {
            if !inv[d].is_finite() {
                // Parallel to this slab: inside it or never.
                if o[d] < self.lo[d] || o[d] > self.hi[d] {
                    return false;
                }
                continue;
            }
            let a = (self.lo[d] - o[d]) * inv[d];
            let b = (self.hi[d] - o[d]) * inv[d];
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return false;
            }
        }
        true
    }
}

/// A bounding-volume hierarchy over the faces of a mesh.
pub struct FaceBvh<'a> {
    mesh: &'a TriMesh,
    nodes: Vec<(Aabb, usize, usize)>, // box; leaf: (start, count) with count > 0; inner: (left, 0), right = left + 1
    order: Vec<usize>,
}

const LEAF: usize = 4;

impl<'a> FaceBvh<'a> {
    /// Builds the hierarchy by median splits along the longest axis of the face centroids.
    pub fn new(mesh: &'a TriMesh) -> Self {
        let centroids: Vec<[f64; 3]> = (0..mesh.n_faces())
            .map(|f| {
                let c = mesh.corners(f);
                [0, 1, 2].map(|d| (c[0][d] + c[1][d] + c[2][d]) / 3.0)
            })
            .collect();
        let mut bvh = Self { mesh, nodes: Vec::new(), order: (0..mesh.n_faces()).collect() };
        bvh.nodes.push((Aabb::empty(), 0, 0));
        let mut stack = vec![(0usize, 0usize, mesh.n_faces())];
        while let Some((node, start, end)) = stack.pop() {
            let mut bx = Aabb::empty();
            let mut cb = Aabb::empty();
            for &f in &bvh.order[start..end] {
                for p in mesh.corners(f) {
                    bx.grow(p);
                }
                cb.grow(centroids[f]);
            }
            if end - start <= LEAF {
                bvh.nodes[node] = (bx, start, end - start);
                continue;
            }
            let axis = (0..3).max_by(|&a, &b| (cb.hi[a] - cb.lo[a]).total_cmp(&(cb.hi[b] - cb.lo[b]))).unwrap_or(0);
            let mid = (start + end) / 2;
            bvh.order[start..end]
                .select_nth_unstable_by(mid - start, |&a, &b| centroids[a][axis].total_cmp(&centroids[b][axis]));
            let left = bvh.nodes.len();
            bvh.nodes.push((Aabb::empty(), 0, 0));
            bvh.nodes.push((Aabb::empty(), 0, 0));
            bvh.nodes[node] = (bx, left, 0);
            stack.push((left, start, mid));
            stack.push((left + 1, mid, end));
        }
        bvh
    }

    /// The nearest hit `t > t_min` of the ray `o + t dir` and the face hit.
    pub fn cast(&self, o: [f64; 3], dir: [f64; 3], t_min: f64) -> Option<(f64, usize)> {
        let inv = dir.map(|d| if d != 0.0 { 1.0 / d } else { f64::INFINITY });
        let mut best: Option<(f64, usize)> = None;
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let (bx, a, count) = self.nodes[n];
            let t_max = best.map_or(f64::INFINITY, |b| b.0);
            if !bx.hit(o, inv, t_max) {
                continue;
            }
            if count == 0 {
                stack.push(a);
                stack.push(a + 1);
                continue;
            }
            for &f in &self.order[a..a + count] {
                let [p0, p1, p2] = self.mesh.corners(f);
                let (e1, e2) = (sub(p1, p0), sub(p2, p0));
                let pv = cross(dir, e2);
                let det = dot(e1, pv);
                if det.abs() < 1e-300 {
                    continue;
                }
                let tv = sub(o, p0);
                let u = dot(tv, pv) / det;
                if !(0.0..=1.0).contains(&u) {
                    continue;
                }
                let qv = cross(tv, e1);
                let v = dot(dir, qv) / det;
                if v < 0.0 || u + v > 1.0 {
                    continue;
                }
                let t = dot(e2, qv) / det;
                if t > t_min && best.is_none_or(|b| t < b.0) {
                    best = Some((t, f));
                }
            }
        }
        best
    }
}

/// The shape diameter function at several diffusion times.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShapeDiameter {
    /// Diffusion times, ≥ 0 (0 = the raw function; one column each).
    pub times: Vec<f64>,
}

/// Ray directions of the SDF cone in a frame with the axis along z: the axis
/// and rings at 15°, 30°, 45° and 60° (8 rays each), with their angles.
fn cone() -> Vec<([f64; 3], f64)> {
    let mut rays = vec![([0.0, 0.0, 1.0], 0.0)];
    for (ring, deg) in [15.0f64, 30.0, 45.0, 60.0].iter().enumerate() {
        let th = deg.to_radians();
        for k in 0..8 {
            let ph = 2.0 * PI * (k as f64 + 0.5 * (ring % 2) as f64) / 8.0;
            rays.push(([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()], th));
        }
    }
    rays
}

/// The raw shape diameter of every vertex, divided by `√area` (0 where no ray hits).
pub fn shape_diameter(mesh: &TriMesh) -> Vec<f64> {
    let bvh = FaceBvh::new(mesh);
    let normals = vertex_normals(mesh);
    let scale = mesh.total_area().sqrt().max(1e-300);
    let eps = 1e-6 * mesh.bounding_box_diagonal();
    let rays = cone();
    (0..mesh.n_vertices())
        .into_par_iter()
        .map(|v| {
            let n = normals[v];
            let len = norm(n);
            if len <= 0.0 {
                return 0.0;
            }
            let axis = n.map(|c| -c / len);
            // An orthonormal frame around the inward normal.
            let helper = if axis[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
            let u = {
                let c = cross(axis, helper);
                let l = norm(c);
                c.map(|x| x / l)
            };
            let w = cross(axis, u);
            let p = mesh.positions()[v];
            let mut hits: Vec<(f64, f64)> = Vec::with_capacity(rays.len());
            for (d, th) in &rays {
                let dir = [0, 1, 2].map(|k| d[0] * u[k] + d[1] * w[k] + d[2] * axis[k]);
                let origin = [0, 1, 2].map(|k| p[k] + eps * dir[k]);
                if let Some((t, _)) = bvh.cast(origin, dir, eps) {
                    hits.push((t + eps, th.cos()));
                }
            }
            if hits.is_empty() {
                return 0.0;
            }
            let mut lengths: Vec<f64> = hits.iter().map(|h| h.0).collect();
            lengths.sort_by(f64::total_cmp);
            let median = lengths[lengths.len() / 2];
            let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
            let sd = (lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lengths.len() as f64).sqrt();
            let (mut sum, mut wsum) = (0.0, 0.0);
            for (l, c) in &hits {
                if (l - median).abs() <= sd + 1e-12 * median {
                    sum += c * l;
                    wsum += c;
                }
            }
            if wsum > 0.0 { sum / wsum / scale } else { median / scale }
        })
        .collect()
}

impl Descriptor for ShapeDiameter {
    fn name(&self) -> &str {
        "sdf"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_scales("sdf", "times", &self.times)?;
        let mesh = input.mesh_for("sdf")?;
        let ops = input.operators_for("sdf")?;
        let s = shape_diameter(mesh);
        let column = Mat::from_fn(s.len(), 1, |i, _| s[i]);
        let solved = ops.heat.diffuse_many(column.as_ref(), &self.times)?;
        let mut values = Mat::zeros(s.len(), self.times.len());
        for (j, u) in solved.iter().enumerate() {
            values.col_mut(j).copy_from(u.col(0));
        }
        let columns = self.times.iter().map(|&t| Column::new("sdf", &[("t", t)])).collect();
        Descriptors::new(values, columns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Operators;
    use modlat_laplace::MassKind;
    use modlat_mesh::primitives::{cylinder, grid, icosphere};

    fn input_of<'a>(mesh: &'a TriMesh, ops: &'a Operators) -> DescriptorInput<'a> {
        DescriptorInput::new().with_mesh(mesh).with_operators(ops)
    }

    #[test]
    fn principal_curvatures_of_sphere_and_cylinder_points() {
        let [k1, k2, c, si] = principal_from_mean_gauss(0.5, 0.25);
        assert!((k1 - 0.5).abs() < 1e-12 && (k2 - 0.5).abs() < 1e-12 && (c - 0.5).abs() < 1e-12 && si == 1.0);
        // Cylinder of radius 2: H = 1/4, K = 0 → κ = (1/2, 0), shape index 1/2.
        let [k1, k2, _, si] = principal_from_mean_gauss(0.25, 0.0);
        assert!((k1 - 0.5).abs() < 1e-12 && k2.abs() < 1e-12 && (si - 0.5).abs() < 1e-12);
        // A saddle H = 0, K = −1: κ = ±1, shape index 0.
        let [k1, k2, _, si] = principal_from_mean_gauss(0.0, -1.0);
        assert!((k1 - 1.0).abs() < 1e-12 && (k2 + 1.0).abs() < 1e-12 && si.abs() < 1e-12);
    }

    #[test]
    fn the_unit_sphere_has_both_curvatures_one() {
        let mesh = icosphere(3);
        let ops = Operators::new(&mesh, MassKind::Barycentric).unwrap();
        let d = PrincipalCurvatures { times: vec![0.0, 0.05] }.compute(&input_of(&mesh, &ops)).unwrap();
        assert_eq!(d.len(), 8);
        // Raw: κ₁,₂ = H ± √(H² − K) amplifies the noise of the discrete K at
        // the valence-5 vertices (and the lumped mass biases H there by ~15 %).
        // Diffused, both are 1 everywhere.
        let n = mesh.n_vertices();
        for v in 0..n {
            let (k1, k2) = (d.values[(v, 0)], d.values[(v, 1)]);
            assert!(((k1 + k2) / 2.0 - 1.0).abs() < 0.2 && k1 >= k2, "vertex {v}: {k1} {k2}");
            let (k1, k2, si) = (d.values[(v, 4)], d.values[(v, 5)], d.values[(v, 7)]);
            assert!((k1 - 1.0).abs() < 0.15 && (k2 - 1.0).abs() < 0.15, "vertex {v}: {k1} {k2}");
            assert!(si > 0.8, "vertex {v}: shape index {si}");
        }
        for c in [4, 5] {
            let mean = (0..n).map(|v| d.values[(v, c)]).sum::<f64>() / n as f64;
            assert!((mean - 1.0).abs() < 0.03, "column {c}: mean {mean}");
        }
    }

    #[test]
    fn a_cylinder_is_curved_one_way() {
        // Radius 2: κ₁ = 1/2, κ₂ = 0 away from the open ends.
        let mesh = cylinder(2.0, 6.0, 48, 24);
        let ops = Operators::new(&mesh, MassKind::Barycentric).unwrap();
        let d = PrincipalCurvatures { times: vec![0.0] }.compute(&input_of(&mesh, &ops)).unwrap();
        for v in 0..mesh.n_vertices() {
            let z = mesh.positions()[v][2];
            if (1.5..=4.5).contains(&z) {
                let (k1, k2, si) = (d.values[(v, 0)], d.values[(v, 1)], d.values[(v, 3)]);
                assert!((k1 - 0.5).abs() < 0.02 && k2.abs() < 1e-9, "vertex {v}: {k1} {k2}");
                assert!((si - 0.5).abs() < 0.01, "vertex {v}: shape index {si}");
            }
        }
    }

    #[test]
    fn local_pca_sees_a_plane_as_flat_and_a_whole_sphere_as_round() {
        let plane = grid(30, 30, 1.0, 1.0);
        let ops = Operators::new(&plane, MassKind::Barycentric).unwrap();
        let d = LocalPca { radii: vec![0.1, 0.2] }.compute(&input_of(&plane, &ops)).unwrap();
        assert_eq!(d.len(), 6);
        for v in 0..plane.n_vertices() {
            let p = plane.positions()[v];
            for s in 0..2 {
                assert!(d.values[(v, 3 * s + 1)].abs() < 1e-9 && d.values[(v, 3 * s + 2)].abs() < 1e-9);
            }
            // Away from the border the disk is isotropic: λ₂ ≈ λ₁.
            if (0.3..=0.7).contains(&p[0]) && (0.3..=0.7).contains(&p[1]) {
                assert!(d.values[(v, 3)] > 0.9, "vertex {v}: {}", d.values[(v, 3)]);
            }
        }
        let sphere = icosphere(3);
        let ops = Operators::new(&sphere, MassKind::Barycentric).unwrap();
        let d = LocalPca { radii: vec![0.1, 2.5] }.compute(&input_of(&sphere, &ops)).unwrap();
        for v in 0..sphere.n_vertices() {
            // A small cap is nearly flat; the whole sphere is isotropic (λ₃/Σ = 1/3).
            assert!(d.values[(v, 1)] < 0.01, "vertex {v}: {}", d.values[(v, 1)]);
            assert!((d.values[(v, 5)] - 1.0 / 3.0).abs() < 0.01, "vertex {v}: {}", d.values[(v, 5)]);
        }
    }

    #[test]
    fn the_bvh_finds_the_same_hits_as_brute_force() {
        let mesh = icosphere(3);
        let bvh = FaceBvh::new(&mesh);
        for k in 0..40 {
            let a = k as f64 * 0.7;
            let dir = [a.cos() * (0.3 * a).sin(), a.sin() * (0.3 * a).sin(), (0.3 * a).cos()];
            let l = norm(dir);
            let dir = dir.map(|c| c / l);
            let (t, _) = bvh.cast([0.0, 0.0, 0.0], dir, 1e-9).unwrap();
            let mut best = f64::INFINITY;
            for f in 0..mesh.n_faces() {
                let one = FaceBvh {
                    mesh: &mesh,
                    nodes: vec![(Aabb { lo: [-9.0; 3], hi: [9.0; 3] }, f, 1)],
                    order: (0..mesh.n_faces()).collect(),
                };
                if let Some((s, _)) = one.cast([0.0; 3], dir, 1e-9) {
                    best = best.min(s);
                }
            }
            assert!((t - best).abs() < 1e-12, "ray {k}: {t} vs {best}");
            assert!((0.95..=1.0 + 1e-12).contains(&t), "ray {k}: {t}");
        }
    }

    #[test]
    fn the_shape_diameter_is_scale_free_and_shrinks_on_a_flat_shape() {
        let unit = icosphere(3);
        let big = unit.map_positions(|p| p.map(|c| 2.0 * c)).unwrap();
        let (a, b) = (shape_diameter(&unit), shape_diameter(&big));
        let sqrt_pi = PI.sqrt();
        for v in 0..unit.n_vertices() {
            assert!((a[v] - b[v]).abs() < 1e-9 * a[v].max(1.0), "vertex {v}");
            // Chords 2R cos θ over √(4πR²): between cos 60° / √π and 1 / √π.
            assert!(a[v] > 0.5 / sqrt_pi && a[v] <= 1.0 / sqrt_pi + 1e-3, "vertex {v}: {}", a[v]);
        }
        // Squashed 5× along z: the poles see a much thinner shape.
        let flat = unit.map_positions(|p| [p[0], p[1], 0.2 * p[2]]).unwrap();
        let f = shape_diameter(&flat);
        let pole =
            (0..unit.n_vertices()).max_by(|&i, &j| unit.positions()[i][2].total_cmp(&unit.positions()[j][2])).unwrap();
        assert!(f[pole] < 0.5 * a[pole], "{} vs {}", f[pole], a[pole]);
        // Through the spec: one raw column.
        let ops = Operators::new(&unit, MassKind::Barycentric).unwrap();
        let d = ShapeDiameter { times: vec![0.0] }.compute(&input_of(&unit, &ops)).unwrap();
        assert!((d.values[(0, 0)] - a[0]).abs() < 1e-9);
    }

    #[test]
    fn the_spec_language_names_the_contextual_families() {
        use crate::DescriptorSpec;
        let spec = DescriptorSpec::parse("princ:3,pca:2@r=[0.01,0.1],sdf:2").unwrap();
        assert_eq!(spec.n_columns(), 3 * 4 + 2 * 3 + 2);
        assert_eq!(DescriptorSpec::parse(&spec.to_string()).unwrap(), spec);
        assert!(DescriptorSpec::parse("pca:2@t=[0.1,1]").is_err());
        assert!(DescriptorSpec::parse("hks:2@r=[0.1,1]").is_err());
        let mesh = icosphere(2);
        let ops = Operators::new(&mesh, MassKind::Barycentric).unwrap();
        let (d, resolved) = spec.compute(&input_of(&mesh, &ops)).unwrap();
        assert_eq!((d.len(), resolved.n_columns()), (20, 20));
    }
}
