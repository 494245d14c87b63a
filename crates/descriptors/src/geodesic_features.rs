//! Geodesic contextual features in the spirit of Kalogerakis, Hertzmann &
//! Singh 2010: the average geodesic distance and the distribution of
//! geodesic distances from every vertex ([`AverageGeodesic`], `agd`), and
//! geodesic shape contexts ([`GeodesicShapeContext`], `gsc`).
//!
//! Both read the geodesic distances from a fixed set of sample vertices
//! ([`GeodesicSamples`]): `S` vertices chosen by Euclidean farthest-point
//! sampling (started at the vertex farthest from the area centroid; every
//! connected component gets at least one), their heat-method distances to
//! every vertex (`modlat_geodesic::HeatSolver`, one factorisation, the
//! sources in parallel blocks), and per sample the area of its geodesic
//! Voronoi cell (the vertex areas of the vertices nearest to it). By symmetry
//! of the distance, `d(v, ·)` integrated over the surface is approximated by
//! the sum over the samples `s` of `w_s d(s, v)`: exact all-pairs distances
//! are |V| solves, the samples are `S`.
//!
//! * `agd`: per vertex, the area-weighted mean of `d(v, ·)` (the average
//!   geodesic distance of Hilaga et al. 2001), the root mean square, and
//!   quantiles of the distribution of `d(v, ·)` (linear interpolation of the
//!   weighted empirical distribution), all divided by `√area`, as the shape
//!   diameter function is. Points on other connected components do not
//!   count (their distance is infinite).
//! * `gsc`: per vertex `v` and radius `ρ` (in units of the shape's mean
//!   geodesic distance `D̄`, the area-weighted mean of the AGD), a
//!   [`DISTANCE_BINS`] × [`ANGLE_BINS`] histogram of the samples (weighted by
//!   their cell areas, divided by the area of `v`'s component) by geodesic
//!   distance `d(v, s)` on `[0, ρ D̄]` and by the angle `acos(n_v · n_s)`
//!   between the unit vertex normals on `[0, π]`. The binning is soft: a
//!   Gaussian of one bin's width around every bin centre, normalised over
//!   the angle bins (each sample spreads all its weight over them) and over
//!   the distance axis as a density (divided by `√(2π)`, so a sample well
//!   inside `[0, ρ D̄]` adds its weight to the distance bins' sum), not over
//!   the distance bins (a sample far beyond `ρ D̄` fades out instead of
//!   piling up in the last bin). Every bin is then a smooth, strictly
//!   positive function on the surface, so no column is constant on a shape
//!   that has no symmetry carrying every vertex to every other (on a sphere
//!   every column is constant, as every descriptor is).

use std::f64::consts::PI;

use faer::Mat;
use modlat_geodesic::{HeatOptions, HeatSolver};
use modlat_mesh::{TriMesh, connected_components, dot, norm, sub};
use rayon::prelude::*;

use crate::contextual::vertex_areas;
use crate::curvature::vertex_normals;
use crate::{Column, Descriptor, DescriptorError, DescriptorInput, Descriptors};

/// Default number of geodesic sample vertices of `agd` and `gsc`.
pub const GEODESIC_SAMPLES: usize = 256;
/// Distance bins per radius of a geodesic shape context.
pub const DISTANCE_BINS: usize = 5;
/// Normal-angle bins of a geodesic shape context.
pub const ANGLE_BINS: usize = 6;

/// `S` vertices by Euclidean farthest-point sampling: the first is the
/// vertex farthest from the area-weighted centroid, each next one the vertex
/// farthest from those chosen (ties by position, so the choice does not
/// depend on the vertex order); then every connected component without a
/// sample gets its vertex farthest from the samples. `count` is capped at
/// |V|.
pub fn farthest_point_samples(mesh: &TriMesh, count: usize) -> Vec<usize> {
    let points = mesh.positions();
    let n = points.len();
    if n == 0 || count == 0 {
        return Vec::new();
    }
    let areas = vertex_areas(mesh);
    let total: f64 = areas.iter().sum::<f64>().max(1e-300);
    let centroid = [0, 1, 2].map(|d| points.iter().zip(&areas).map(|(p, a)| a * p[d]).sum::<f64>() / total);
    let farthest = |score: &[f64], allowed: &dyn Fn(usize) -> bool| -> Option<usize> {
        (0..n).filter(|&v| allowed(v)).max_by(|&a, &b| {
            score[a].total_cmp(&score[b]).then_with(|| {
                let (p, q) = (points[a], points[b]);
                p[0].total_cmp(&q[0]).then(p[1].total_cmp(&q[1])).then(p[2].total_cmp(&q[2]))
            })
        })
    };
    let to_centroid: Vec<f64> = points.iter().map(|&p| dot(sub(p, centroid), sub(p, centroid))).collect();
    let Some(first) = farthest(&to_centroid, &|_| true) else {
        return Vec::new();
    };
    let mut samples = vec![first];
    let mut gap: Vec<f64> = points.iter().map(|&p| dot(sub(p, points[first]), sub(p, points[first]))).collect();
    while samples.len() < count.min(n) {
        let Some(next) = farthest(&gap, &|_| true) else { break };
        if gap[next] <= 0.0 {
            break; // only duplicates of chosen points are left
        }
        samples.push(next);
        let q = points[next];
        gap.par_iter_mut().zip(points.par_iter()).for_each(|(g, &p)| *g = g.min(dot(sub(p, q), sub(p, q))));
    }
    let components = connected_components(n, mesh.faces());
    let mut covered = vec![false; components.count()];
    for &s in &samples {
        covered[components.labels[s]] = true;
    }
    for (c, _) in covered.iter().enumerate().filter(|(_, done)| !**done) {
        if let Some(v) = farthest(&gap, &|v| components.labels[v] == c) {
            samples.push(v);
        }
    }
    samples
}

/// Geodesic distances from `S` sample vertices to every vertex, with the
/// areas the samples stand for (see the module docs).
#[derive(Debug, Clone)]
pub struct GeodesicSamples {
    /// The sample vertices.
    pub sources: Vec<usize>,
    /// Per sample, the area of its geodesic Voronoi cell (they sum to the
    /// mesh's area).
    pub weights: Vec<f64>,
    /// Row-major |V| × S: `distances[v * S + s] = d(sources[s], v)`
    /// (`f64::INFINITY` across connected components).
    pub distances: Vec<f64>,
    /// The mesh's total area.
    pub area: f64,
}

impl GeodesicSamples {
    /// Samples `count` vertices ([`farthest_point_samples`]) and solves the
    /// heat method from each.
    pub fn new(mesh: &TriMesh, count: usize, family: &str) -> Result<Self, DescriptorError> {
        if count == 0 {
            return Err(DescriptorError::BadParameter { family: family.into(), reason: "samples must be >= 1".into() });
        }
        let sources = farthest_point_samples(mesh, count);
        if sources.is_empty() {
            return Err(DescriptorError::BadParameter {
                family: family.into(),
                reason: "the mesh has no vertex".into(),
            });
        }
        let solver = HeatSolver::new(mesh, &HeatOptions::default())?;
        let d = solver.distances_from_each(&sources)?;
        let (n, s) = (mesh.n_vertices(), sources.len());
        let mut distances = vec![0.0; n * s];
        for j in 0..s {
            for (i, &x) in d.col(j).iter().enumerate() {
                distances[i * s + j] = x;
            }
        }
        let areas = vertex_areas(mesh);
        let mut weights = vec![0.0; s];
        for v in 0..n {
            let row = &distances[v * s..(v + 1) * s];
            let nearest = (0..s).filter(|&j| row[j].is_finite()).min_by(|&a, &b| row[a].total_cmp(&row[b]));
            if let Some(j) = nearest {
                weights[j] += areas[v];
            }
        }
        Ok(Self { sources, weights, distances, area: mesh.total_area() })
    }

    /// Number of samples `S`.
    pub fn len(&self) -> usize {
        self.sources.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// `d(sources[s], v)` for every sample `s`.
    pub fn row(&self, v: usize) -> &[f64] {
        let s = self.len();
        &self.distances[v * s..(v + 1) * s]
    }

    /// The area-weighted mean of `d(v, ·)` over `v`'s connected component.
    pub fn average(&self, v: usize) -> f64 {
        let (mut sum, mut w) = (0.0, 0.0);
        for (d, ws) in self.row(v).iter().zip(&self.weights) {
            if d.is_finite() {
                sum += ws * d;
                w += ws;
            }
        }
        if w > 0.0 { sum / w } else { 0.0 }
    }

    /// The mean geodesic distance `D̄`: the area-weighted mean of the AGD
    /// over the vertices (in mesh units).
    pub fn mean_distance(&self, mesh: &TriMesh) -> f64 {
        let areas = vertex_areas(mesh);
        let total: f64 = areas.iter().sum::<f64>().max(1e-300);
        (0..areas.len()).map(|v| areas[v] * self.average(v)).sum::<f64>() / total
    }
}

/// The `q`-quantile (0 ≤ q ≤ 1) of a weighted sample sorted by value:
/// linear interpolation between the midpoints of the weights' cumulative
/// sum.
fn weighted_quantile(sorted: &[(f64, f64)], total: f64, q: f64) -> f64 {
    let target = q * total;
    let mut below = 0.0;
    let mut previous: Option<(f64, f64)> = None; // (midpoint, value)
    for &(d, w) in sorted {
        let mid = below + 0.5 * w;
        if mid >= target {
            return match previous {
                Some((m0, d0)) if mid > m0 => d0 + (d - d0) * (target - m0) / (mid - m0),
                _ => d,
            };
        }
        previous = Some((mid, d));
        below += w;
    }
    sorted.last().map_or(0.0, |x| x.0)
}

fn check_samples(family: &str, samples: usize) -> Result<(), DescriptorError> {
    if samples == 0 {
        return Err(DescriptorError::BadParameter { family: family.into(), reason: "samples must be >= 1".into() });
    }
    Ok(())
}

/// Average geodesic distance, its root mean square and quantiles of the
/// geodesic distance distribution (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AverageGeodesic {
    /// How many moments come first: 0, 1 (the mean) or 2 (mean and root
    /// mean square).
    pub moments: usize,
    /// Quantiles of `d(v, ·)`, each in [0, 1] (one column each).
    pub quantiles: Vec<f64>,
    /// Number of geodesic sample vertices `S`.
    pub samples: usize,
}

impl AverageGeodesic {
    /// `count` columns: the mean, then the root mean square, then the
    /// `count − 2` quantiles `k / (count − 1)`, `k = 1 … count − 2` (for
    /// `count = 11`: the 10th, 20th, …, 90th percentiles).
    pub fn with_count(count: usize, samples: usize) -> Self {
        let quantiles = (1..count.saturating_sub(1)).map(|k| k as f64 / (count - 1) as f64).collect();
        Self { moments: count.min(2), quantiles, samples }
    }

    /// Number of columns.
    pub fn n_columns(&self) -> usize {
        self.moments + self.quantiles.len()
    }
}

impl Descriptor for AverageGeodesic {
    fn name(&self) -> &str {
        "agd"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_samples("agd", self.samples)?;
        if self.moments > 2 {
            return Err(DescriptorError::BadParameter {
                family: "agd".into(),
                reason: "moments must be 0, 1 or 2".into(),
            });
        }
        if let Some(q) = self.quantiles.iter().find(|q| !(0.0..=1.0).contains(*q)) {
            return Err(DescriptorError::BadParameter {
                family: "agd".into(),
                reason: format!("quantiles must lie in [0, 1], got {q}"),
            });
        }
        if self.n_columns() == 0 {
            return Err(DescriptorError::BadParameter { family: "agd".into(), reason: "no columns".into() });
        }
        let mesh = input.mesh_for("agd")?;
        let samples = GeodesicSamples::new(mesh, self.samples, "agd")?;
        let scale = samples.area.sqrt().max(1e-300);
        let m = self.n_columns();
        let rows: Vec<Vec<f64>> = (0..mesh.n_vertices())
            .into_par_iter()
            .map(|v| {
                let mut pairs: Vec<(f64, f64)> = samples
                    .row(v)
                    .iter()
                    .zip(&samples.weights)
                    .filter(|(d, w)| d.is_finite() && **w > 0.0)
                    .map(|(&d, &w)| (d, w))
                    .collect();
                let total: f64 = pairs.iter().map(|p| p.1).sum::<f64>().max(1e-300);
                let mut row = Vec::with_capacity(m);
                if self.moments >= 1 {
                    row.push(pairs.iter().map(|(d, w)| w * d).sum::<f64>() / total / scale);
                }
                if self.moments >= 2 {
                    row.push((pairs.iter().map(|(d, w)| w * d * d).sum::<f64>() / total).sqrt() / scale);
                }
                if !self.quantiles.is_empty() {
                    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
                    row.extend(self.quantiles.iter().map(|&q| weighted_quantile(&pairs, total, q) / scale));
                }
                row
            })
            .collect();
        let values = Mat::from_fn(mesh.n_vertices(), m, |i, j| rows[i][j]);
        let mut columns = Vec::with_capacity(m);
        for what in ["mean", "rms"].iter().take(self.moments) {
            columns.push(Column::named("agd", format!("agd[{what}]")));
        }
        columns.extend(self.quantiles.iter().map(|&q| Column::new("agd", &[("q", q)])));
        Descriptors::new(values, columns)
    }
}

/// `out[k] = exp(−(u − k)² / 2)` for `k = 0 … out.len()−1`, by the
/// recurrence `g_{k+1} = g_k · exp(u − k − ½)` (two exponentials per row).
/// Exact to rounding for `|u| ≲ 30`, which the callers guarantee.
pub(crate) fn gaussian_row(u: f64, out: &mut [f64]) {
    let mut g = (-0.5 * u * u).exp();
    let mut ratio = (u - 0.5).exp();
    let step = (-1.0f64).exp();
    for o in out.iter_mut() {
        *o = g;
        g *= ratio;
        ratio *= step;
    }
}

/// Geodesic shape contexts: per radius a soft histogram of geodesic
/// distance × normal angle (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeodesicShapeContext {
    /// Radii in units of the shape's mean geodesic distance `D̄` (> 0; one
    /// histogram each).
    pub radii: Vec<f64>,
    /// Distance bins on `[0, ρ D̄]`.
    pub distance_bins: usize,
    /// Angle bins on `[0, π]`.
    pub angle_bins: usize,
    /// Number of geodesic sample vertices `S`.
    pub samples: usize,
}

impl GeodesicShapeContext {
    /// Number of columns.
    pub fn n_columns(&self) -> usize {
        self.radii.len() * self.distance_bins * self.angle_bins
    }
}

/// Unit vertex normals (zero where the area-weighted sum vanishes).
pub(crate) fn unit_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    vertex_normals(mesh)
        .into_iter()
        .map(|n| {
            let l = norm(n);
            if l > 0.0 { n.map(|c| c / l) } else { [0.0; 3] }
        })
        .collect()
}

/// `1/√(2π)`: the distance kernels integrate to one bin width.
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// How far beyond the last distance bin centre (in bin widths) a sample
/// still counts: its Gaussian weight there is `exp(−32)`.
const DISTANCE_CUTOFF: f64 = 8.0;

impl Descriptor for GeodesicShapeContext {
    fn name(&self) -> &str {
        "gsc"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        check_samples("gsc", self.samples)?;
        let bad = |reason: String| DescriptorError::BadParameter { family: "gsc".into(), reason };
        if self.radii.is_empty() {
            return Err(bad("no radii".into()));
        }
        if let Some(r) = self.radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            return Err(bad(format!("radii must be finite and > 0, got {r}")));
        }
        if !(1..=64).contains(&self.distance_bins) || !(1..=64).contains(&self.angle_bins) {
            return Err(bad(format!(
                "bins must be between 1 and 64, got {} distance × {} angle",
                self.distance_bins, self.angle_bins
            )));
        }
        let mesh = input.mesh_for("gsc")?;
        let samples = GeodesicSamples::new(mesh, self.samples, "gsc")?;
        let normals = unit_normals(mesh);
        let mean = samples.mean_distance(mesh);
        if !(mean > 0.0 && mean.is_finite()) {
            return Err(bad(format!("the mean geodesic distance is {mean}; the mesh needs more than one point")));
        }
        let (nd, na) = (self.distance_bins, self.angle_bins);
        let widths: Vec<f64> = self.radii.iter().map(|r| r * mean / nd as f64).collect();
        let angle_width = PI / na as f64;
        let m = self.n_columns();
        let rows: Vec<Vec<f64>> = (0..mesh.n_vertices())
            .into_par_iter()
            .map(|v| {
                let mut acc = vec![0.0; m];
                let (mut gd, mut ga) = (vec![0.0; nd], vec![0.0; na]);
                let mut total = 0.0;
                for (s, (&d, &w)) in samples.row(v).iter().zip(&samples.weights).enumerate() {
                    if !d.is_finite() || w <= 0.0 {
                        continue;
                    }
                    total += w;
                    let c = dot(normals[v], normals[samples.sources[s]]).clamp(-1.0, 1.0);
                    gaussian_row(c.acos() / angle_width - 0.5, &mut ga);
                    let za: f64 = ga.iter().sum();
                    for (r, &width) in widths.iter().enumerate() {
                        let u = d / width - 0.5;
                        if u > nd as f64 - 1.0 + DISTANCE_CUTOFF {
                            continue;
                        }
                        gaussian_row(u, &mut gd);
                        let base = r * nd * na;
                        for (k, &x) in gd.iter().enumerate() {
                            let f = w * x * INV_SQRT_2PI / za;
                            let cell = &mut acc[base + k * na..base + (k + 1) * na];
                            for (a, &y) in cell.iter_mut().zip(&ga) {
                                *a += f * y;
                            }
                        }
                    }
                }
                let total = total.max(1e-300);
                acc.iter_mut().for_each(|a| *a /= total);
                acc
            })
            .collect();
        let values = Mat::from_fn(mesh.n_vertices(), m, |i, j| rows[i][j]);
        Descriptors::new(values, histogram_columns("gsc", &self.radii, ("d", nd), ("a", na)))
    }
}

/// The columns of one 2D histogram per radius, radius-major, then the first
/// bin index, then the second: `family` with parameters `r`, `a.0`, `b.0`.
pub(crate) fn histogram_columns(family: &str, radii: &[f64], a: (&str, usize), b: (&str, usize)) -> Vec<Column> {
    let mut columns = Vec::with_capacity(radii.len() * a.1 * b.1);
    for &r in radii {
        for k in 0..a.1 {
            for l in 0..b.1 {
                columns.push(Column::new(family, &[("r", r), (a.0, k as f64), (b.0, l as f64)]));
            }
        }
    }
    columns
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::{assert_rigid_and_order_invariant, bumpy_sphere};
    use modlat_mesh::primitives::{grid, icosphere};

    fn compute(d: &dyn Descriptor, mesh: &TriMesh) -> Descriptors {
        d.compute(&DescriptorInput::new().with_mesh(mesh)).unwrap()
    }

    #[test]
    fn on_a_sphere_the_distance_distribution_is_the_analytic_one() {
        // On a sphere of radius R the distances from any point have density
        // sin(d/R) / (2R) on [0, πR]: mean πR/2, mean square R²(π² − 4)/2,
        // q-quantile R acos(1 − 2q). Values are divided by √area = √(4π) R.
        let mesh = icosphere(4).map_positions(|p| p.map(|c| 2.0 * c)).unwrap();
        let d = compute(&AverageGeodesic::with_count(11, 256), &mesh);
        assert_eq!(d.len(), 11);
        assert_eq!(d.columns[0].name, "agd[mean]");
        assert_eq!(d.columns[2].name, "agd[q=0.1]");
        let r = (mesh.total_area() / (4.0 * PI)).sqrt();
        let scale = mesh.total_area().sqrt();
        let mut expected = vec![PI * r / 2.0, r * ((PI * PI - 4.0) / 2.0).sqrt()];
        expected.extend((1..10).map(|k| r * (1.0 - 2.0 * k as f64 / 10.0).acos()));
        for v in 0..mesh.n_vertices() {
            for (c, e) in expected.iter().enumerate() {
                let got = d.values[(v, c)] * scale;
                // The heat method (t = h²) and 256 samples: the moments
                // within 0.6 % of πR (0.4 % short on average: the heat
                // method's smoothing), the quantiles within 2.5 % (they step
                // with the samples' Voronoi cells).
                let tol = if c < 2 { 0.006 } else { 0.025 };
                assert!((got - e).abs() < tol * PI * r, "vertex {v}, column {c}: {got} vs {e}");
            }
        }
    }

    #[test]
    fn on_a_unit_square_the_agd_is_the_mean_euclidean_distance() {
        // Mean distance from the centre of the unit square to its points:
        // (√2 + ln(1 + √2)) / 6; from a corner: twice that.
        let mesh = grid(40, 40, 1.0, 1.0);
        let d = compute(&AverageGeodesic::with_count(1, 256), &mesh);
        assert_eq!(d.len(), 1);
        let centre_value = (2f64.sqrt() + (1.0 + 2f64.sqrt()).ln()) / 6.0;
        let centre = 20 + 20 * 41;
        let corner = 0;
        assert!((d.values[(centre, 0)] - centre_value).abs() < 0.01, "{}", d.values[(centre, 0)]);
        assert!((d.values[(corner, 0)] - 2.0 * centre_value).abs() < 0.02, "{}", d.values[(corner, 0)]);
        // Larger in the corners than at the centre; symmetric under x ↔ 1 − x.
        for v in 0..mesh.n_vertices() {
            let (i, j) = (v % 41, v / 41);
            let mirror = (40 - i) + j * 41;
            assert!((d.values[(v, 0)] - d.values[(mirror, 0)]).abs() < 0.01, "vertex {v}");
            assert!(d.values[(v, 0)] >= d.values[(centre, 0)] - 1e-3, "vertex {v}");
        }
    }

    #[test]
    fn agd_quantiles_increase_and_rigid_motions_and_vertex_order_change_nothing() {
        let mesh = bumpy_sphere(3);
        let agd = AverageGeodesic::with_count(6, 128);
        let a = compute(&agd, &mesh);
        for v in 0..mesh.n_vertices() {
            // mean ≤ rms; quantiles increasing.
            assert!(a.values[(v, 0)] <= a.values[(v, 1)] + 1e-12);
            for c in 2..5 {
                assert!(a.values[(v, c)] <= a.values[(v, c + 1)] + 1e-12, "vertex {v}, column {c}");
            }
        }
        // Every column varies over the shape.
        a.normalized_min_max().unwrap();
        assert_rigid_and_order_invariant(&mesh, |m| compute(&agd, m), 1e-6, 1.0);
    }

    #[test]
    fn samples_reach_every_component_and_cells_sum_to_the_area() {
        let small = icosphere(1).map_positions(|p| [0.2 * p[0] + 5.0, 0.2 * p[1], 0.2 * p[2]]).unwrap();
        let big = icosphere(3);
        let n = big.n_vertices();
        let mut positions = big.positions().to_vec();
        positions.extend_from_slice(small.positions());
        let mut faces = big.faces().to_vec();
        faces.extend(small.faces().iter().map(|f| f.map(|v| v + n)));
        let mesh = TriMesh::new(positions, faces).unwrap();
        // With 2 samples, farthest-point sampling lands both on the big
        // sphere's far side and the small sphere... ask for 1: the small
        // sphere still gets its own.
        let s = GeodesicSamples::new(&mesh, 1, "agd").unwrap();
        assert_eq!(s.len(), 2);
        assert!(s.sources.iter().any(|&v| v >= n) && s.sources.iter().any(|&v| v < n));
        assert!((s.weights.iter().sum::<f64>() - mesh.total_area()).abs() < 1e-9);
        let d = compute(&AverageGeodesic::with_count(3, 16), &mesh);
        d.check_finite().unwrap();
        // The small sphere's distances stay on it (its one sample is a
        // point of it): at most half its great circle, π 0.2, over √area.
        let bound = PI * 0.2 / mesh.total_area().sqrt();
        for v in n..mesh.n_vertices() {
            assert!(d.values[(v, 0)] <= 1.05 * bound, "{} vs {bound}", d.values[(v, 0)]);
        }
        // Duplicated requests are capped at |V|.
        assert_eq!(farthest_point_samples(&big, 10 * n).len(), n);
    }

    #[test]
    fn geodesic_shape_contexts_of_a_sphere_follow_the_analytic_density() {
        // On the unit sphere the angle between the normals equals the
        // distance, d ~ sin(d)/2 on [0, π] and D̄ = π/2: the expected bin is
        // ∫ sin(d)/2 · g_d(d) · g_a(d) dd with the soft-binning kernels.
        let mesh = icosphere(4);
        let gsc = GeodesicShapeContext { radii: vec![1.0, 2.0], distance_bins: 5, angle_bins: 6, samples: 256 };
        let d = compute(&gsc, &mesh);
        assert_eq!(d.len(), 60);
        let mean = PI / 2.0 * (mesh.total_area() / (4.0 * PI)).sqrt();
        let mut expected = vec![0.0; 60];
        let steps = 20000;
        let (mut gd, mut ga) = (vec![0.0; 5], vec![0.0; 6]);
        for i in 0..steps {
            let x = PI * (i as f64 + 0.5) / steps as f64;
            let p = x.sin() / 2.0 * PI / steps as f64;
            gaussian_row(x / (PI / 6.0) - 0.5, &mut ga);
            let za: f64 = ga.iter().sum();
            for (r, rho) in [1.0, 2.0].iter().enumerate() {
                gaussian_row(x / (rho * mean / 5.0) - 0.5, &mut gd);
                for k in 0..5 {
                    for l in 0..6 {
                        expected[r * 30 + k * 6 + l] += p * gd[k] * INV_SQRT_2PI * ga[l] / za;
                    }
                }
            }
        }
        let peak = expected.iter().copied().fold(0.0, f64::max);
        for v in (0..mesh.n_vertices()).step_by(37) {
            for (j, e) in expected.iter().enumerate() {
                let got = d.values[(v, j)];
                assert!(got > 0.0);
                assert!((got - e).abs() < 0.05 * peak, "vertex {v}, bin {j}: {got} vs {e}");
            }
        }
    }

    #[test]
    fn geodesic_shape_contexts_vary_everywhere_and_ignore_rigid_motions_and_vertex_order() {
        let mesh = bumpy_sphere(3);
        let gsc = GeodesicShapeContext { radii: vec![0.5, 3.0], distance_bins: 5, angle_bins: 6, samples: 128 };
        let a = compute(&gsc, &mesh);
        a.normalized_min_max().unwrap();
        assert_rigid_and_order_invariant(&mesh, |m| compute(&gsc, m), 1e-6, 1e-3);
        // The histograms at the whole-shape radius sum to about 1 (each
        // sample spreads its weight over the angle bins and, well inside
        // the range, over the distance bins).
        for v in 0..mesh.n_vertices() {
            let s: f64 = (30..60).map(|j| a.values[(v, j)]).sum();
            assert!((0.7..1.3).contains(&s), "vertex {v}: {s}");
        }
    }

    #[test]
    fn bad_parameters_are_named_errors() {
        let mesh = icosphere(1);
        let input = DescriptorInput::new().with_mesh(&mesh);
        let bad = |d: &dyn Descriptor| matches!(d.compute(&input), Err(DescriptorError::BadParameter { .. }));
        assert!(bad(&AverageGeodesic::with_count(3, 0)));
        assert!(bad(&AverageGeodesic { moments: 3, quantiles: vec![], samples: 8 }));
        assert!(bad(&AverageGeodesic { moments: 0, quantiles: vec![1.5], samples: 8 }));
        assert!(bad(&AverageGeodesic { moments: 0, quantiles: vec![], samples: 8 }));
        let gsc = GeodesicShapeContext { radii: vec![1.0], distance_bins: 5, angle_bins: 6, samples: 8 };
        assert!(bad(&GeodesicShapeContext { radii: vec![], ..gsc.clone() }));
        assert!(bad(&GeodesicShapeContext { radii: vec![-1.0], ..gsc.clone() }));
        assert!(bad(&GeodesicShapeContext { distance_bins: 0, ..gsc.clone() }));
        assert!(bad(&GeodesicShapeContext { samples: 0, ..gsc.clone() }));
        let none = DescriptorInput::new();
        assert!(matches!(gsc.compute(&none), Err(DescriptorError::MissingInput { .. })));
        assert!(matches!(AverageGeodesic::with_count(2, 8).compute(&none), Err(DescriptorError::MissingInput { .. })));
    }

    #[test]
    fn the_spec_language_names_the_geodesic_families() {
        use crate::{DescriptorSpec, ResolvedFamily};
        let spec = DescriptorSpec::parse("agd:11@samples=64,gsc:2@r=[0.5,2]").unwrap();
        assert_eq!(spec.n_columns(), 11 + 60);
        assert_eq!(DescriptorSpec::parse(&spec.to_string()).unwrap(), spec);
        assert_eq!(DescriptorSpec::from_toml(&spec.to_toml().unwrap()).unwrap(), spec);
        for bad in ["agd:3@t=[1,2]", "agd:3@r=[1,2]", "hks:3@samples=4", "agd:3@samples=0", "gsc:2@samples"] {
            assert!(DescriptorSpec::parse(bad).is_err(), "{bad}");
        }
        let mesh = bumpy_sphere(2);
        let (d, resolved) = spec.compute(&DescriptorInput::new().with_mesh(&mesh)).unwrap();
        assert_eq!((d.len(), resolved.n_columns()), (71, 71));
        let ResolvedFamily::Gsc(g) = &resolved.families[1] else { panic!("{resolved:?}") };
        assert_eq!(g.radii, vec![0.5, 2.0]);
        let ResolvedFamily::Agd(a) = &resolved.families[0] else { panic!("{resolved:?}") };
        assert_eq!((a.moments, a.quantiles.len(), a.samples), (2, 9, 64));
    }
}
