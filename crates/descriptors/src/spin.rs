//! Spin images (Johnson & Hebert 1999), one of the contextual features of
//! Kalogerakis, Hertzmann & Singh 2010 (`spin`).
//!
//! At a vertex `p` with unit normal `n`, every vertex `x` of the surface
//! within the cylindrical support of radius `r` (`α ≤ r`, `|β| ≤ r`) is
//! placed at `α = |(x − p) − β n|`, the radial distance from the normal
//! line, and `β = n · (x − p)`, the signed height along the normal, and
//! binned on an [`SPIN_ALPHA_BINS`] × [`SPIN_BETA_BINS`] image over
//! `[0, r] × [−r, r]`, weighted by its vertex area; the image is divided by
//! the area in the support, so it is the distribution of the support's
//! area over `(α, β)`. The support radius is a fraction of the shape's
//! `√area` (the shape-relative scale of the SDF and the AGD), so columns
//! correspond across shapes of any size; several radii give several scales.
//!
//! Binning is soft: each point spreads its weight over the bins with a
//! Gaussian of one bin's width around each bin centre, normalised over the
//! bins of each axis (Johnson & Hebert spread by bilinear weights over the
//! four nearest bins). For speed the points are binned bilinearly on a grid
//! four times finer and the fine histogram is spread by the kernel at the
//! fine bins' centres (two small matrix products per vertex): the kernel is
//! then exact at the fine centres and linearly interpolated between them,
//! within a few 1e-3 of a point's exact weights. The Gaussian never vanishes, so every bin is strictly
//! positive on every vertex: a bin no point reaches on any vertex of the
//! shape (e.g. straight above a vertex of a convex shape) is not an
//! exact-zero constant column, which min-max normalisation would refuse,
//! but a smooth, tiny function dominated by the nearest populated bins.
//! Neighbours come from the uniform grid of the `pca` family; vertices in
//! parallel (rayon).

use faer::Mat;
use modlat_mesh::{dot, sub};
use rayon::prelude::*;

use crate::contextual::{Grid, vertex_areas};
use crate::geodesic_features::{gaussian_row, histogram_columns, unit_normals};
use crate::{Descriptor, DescriptorError, DescriptorInput, Descriptors};

/// Fine bins per bin: points are first binned bilinearly on a grid
/// `SUB` times finer, then spread by the soft-binning kernel evaluated at the
/// fine bins' centres.
const SUB: usize = 4;

/// The soft-binning kernel from fine bins to `bins` bins, `bins × (SUB·bins
/// + 2)` row-major: entry `(k, j)` is the weight bin `k` takes from a point
/// at the centre of fine bin `j` (fine bins padded by one on each side),
/// `exp(−(u − k)²/2)` normalised over `k`, `u` the centre in bin units.
fn sub_bin_kernel(bins: usize) -> Vec<f64> {
    let fine = SUB * bins + 2;
    let mut out = vec![0.0; bins * fine];
    let mut g = vec![0.0; bins];
    for j in 0..fine {
        let u = (j as f64 - 0.5) / SUB as f64 - 0.5;
        gaussian_row(u, &mut g);
        let z: f64 = g.iter().sum();
        for k in 0..bins {
            out[k * fine + j] = g[k] / z;
        }
    }
    out
}

/// Radial (α) bins of a spin image.
pub const SPIN_ALPHA_BINS: usize = 10;
/// Height (β) bins of a spin image.
pub const SPIN_BETA_BINS: usize = 10;

/// Spin images at several support radii (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpinImages {
    /// Support radii as fractions of `√area` (> 0; one image each).
    pub radii: Vec<f64>,
    /// Bins of α on `[0, r]`.
    pub alpha_bins: usize,
    /// Bins of β on `[−r, r]`.
    pub beta_bins: usize,
}

impl SpinImages {
    /// Images of the default layout ([`SPIN_ALPHA_BINS`] × [`SPIN_BETA_BINS`]).
    pub fn new(radii: Vec<f64>) -> Self {
        Self { radii, alpha_bins: SPIN_ALPHA_BINS, beta_bins: SPIN_BETA_BINS }
    }

    /// Number of columns.
    pub fn n_columns(&self) -> usize {
        self.radii.len() * self.alpha_bins * self.beta_bins
    }
}

impl Descriptor for SpinImages {
    fn name(&self) -> &str {
        "spin"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let bad = |reason: String| DescriptorError::BadParameter { family: "spin".into(), reason };
        if self.radii.is_empty() {
            return Err(bad("no radii".into()));
        }
        if let Some(r) = self.radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            return Err(bad(format!("radii must be finite and > 0, got {r}")));
        }
        if !(1..=64).contains(&self.alpha_bins) || !(1..=64).contains(&self.beta_bins) {
            return Err(bad(format!("bins must be between 1 and 64, got {} × {}", self.alpha_bins, self.beta_bins)));
        }
        let mesh = input.mesh_for("spin")?;
        let points = mesh.positions();
        let normals = unit_normals(mesh);
        let areas = vertex_areas(mesh);
        let scale = mesh.total_area().sqrt();
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(bad(format!("the mesh's area is {}", mesh.total_area())));
        }
        let radii: Vec<f64> = self.radii.iter().map(|r| r * scale).collect();
        let r_max = radii.iter().copied().fold(0.0, f64::max);
        // The cylinder's corners lie √2 r from p.
        let reach = r_max * std::f64::consts::SQRT_2;
        // Cells of a quarter of the reach scan about 2.25³ reach³ instead of
        // 3³ with cells of the reach; at least 1 % of the diagonal, so that
        // a tiny radius cannot ask for millions of cells.
        let grid = Grid::new(points, (0.25 * reach).max(0.01 * mesh.bounding_box_diagonal()));
        let (na, nb) = (self.alpha_bins, self.beta_bins);
        let (ka, kb) = (sub_bin_kernel(na), sub_bin_kernel(nb));
        let (ha, hb) = (SUB * na + 2, SUB * nb + 2);
        let per = na * nb;
        let m = self.n_columns();
        let rows: Vec<Vec<f64>> = (0..points.len())
            .into_par_iter()
            .map(|v| {
                let (p, n) = (points[v], normals[v]);
                // Per radius the fine histogram (ha × hb, bilinear weights).
                let mut fine = vec![0.0; radii.len() * ha * hb];
                let mut support = vec![0.0; radii.len()];
                grid.near(&p, reach, |u| {
                    let d = sub(points[u], p);
                    let beta = dot(d, n);
                    let alpha = (dot(d, d) - beta * beta).max(0.0).sqrt();
                    let w = areas[u];
                    for (s, &r) in radii.iter().enumerate() {
                        if alpha > r || beta.abs() > r {
                            continue;
                        }
                        support[s] += w;
                        // Fine coordinates: fine bin j (padded by one on each
                        // side) is centred at j + ½ − 1 in units of a fine bin.
                        let ca = alpha / r * (SUB * na) as f64 + 0.5;
                        let cb = (beta + r) / (2.0 * r) * (SUB * nb) as f64 + 0.5;
                        let (ia, ib) = (ca.floor(), cb.floor());
                        let (fa, fb) = (ca - ia, cb - ib);
                        let (ia, ib) = ((ia as usize).min(ha - 2), (ib as usize).min(hb - 2));
                        let h = &mut fine[s * ha * hb..];
                        h[ia * hb + ib] += w * (1.0 - fa) * (1.0 - fb);
                        h[ia * hb + ib + 1] += w * (1.0 - fa) * fb;
                        h[(ia + 1) * hb + ib] += w * fa * (1.0 - fb);
                        h[(ia + 1) * hb + ib + 1] += w * fa * fb;
                    }
                });
                let mut acc = vec![0.0; m];
                let mut half = vec![0.0; ha * nb];
                for (s, &total) in support.iter().enumerate() {
                    // The vertex itself is always in its support.
                    let inv = 1.0 / total.max(1e-300);
                    let h = &fine[s * ha * hb..(s + 1) * ha * hb];
                    // half = h Kbᵀ (ha × nb), image = Ka half (na × nb).
                    half.iter_mut().for_each(|x| *x = 0.0);
                    for i in 0..ha {
                        let row = &h[i * hb..(i + 1) * hb];
                        for l in 0..nb {
                            half[i * nb + l] = row.iter().zip(&kb[l * hb..(l + 1) * hb]).map(|(a, b)| a * b).sum();
                        }
                    }
                    let image = &mut acc[s * per..(s + 1) * per];
                    for k in 0..na {
                        for i in 0..ha {
                            let c = ka[k * ha + i] * inv;
                            if c == 0.0 {
                                continue;
                            }
                            for (x, y) in image[k * nb..(k + 1) * nb].iter_mut().zip(&half[i * nb..(i + 1) * nb]) {
                                *x += c * y;
                            }
                        }
                    }
                }
                acc
            })
            .collect();
        let values = Mat::from_fn(points.len(), m, |i, j| rows[i][j]);
        Descriptors::new(values, histogram_columns("spin", &self.radii, ("a", na), ("b", nb)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::{assert_rigid_and_order_invariant, bumpy_sphere};
    use modlat_mesh::TriMesh;
    use modlat_mesh::primitives::{grid, icosphere};

    fn compute(d: &SpinImages, mesh: &TriMesh) -> Descriptors {
        d.compute(&DescriptorInput::new().with_mesh(mesh)).unwrap()
    }

    /// The soft-binning weights of one axis at coordinate `u` (in bins).
    fn kernel(u: f64, bins: usize) -> Vec<f64> {
        let mut g = vec![0.0; bins];
        gaussian_row(u, &mut g);
        let z: f64 = g.iter().sum();
        g.iter().map(|x| x / z).collect()
    }

    #[test]
    fn a_flat_plane_puts_all_mass_at_zero_height_with_the_disk_law_in_alpha() {
        // On the plane β = 0 for every point; inside a disk of radius r the
        // area at radial distance α has density 2α/r². Unit square: √area = 1.
        let mesh = grid(60, 60, 1.0, 1.0);
        let r = 0.2;
        let d = compute(&SpinImages::new(vec![r]), &mesh);
        assert_eq!(d.len(), 100);
        let kb = kernel(r / (2.0 * r / 10.0) - 0.5, 10);
        let steps = 4000;
        let mut ka = [0.0; 10];
        for i in 0..steps {
            let a = r * (i as f64 + 0.5) / steps as f64;
            let density = 2.0 * a / (r * r) * r / steps as f64;
            for (e, k) in ka.iter_mut().zip(kernel(a / (r / 10.0) - 0.5, 10)) {
                *e += density * k;
            }
        }
        let mut checked = 0;
        for v in 0..mesh.n_vertices() {
            let p = mesh.positions()[v];
            let image = |k: usize, l: usize| d.values[(v, k * 10 + l)];
            // The β marginal is exactly the kernel at β = 0, everywhere.
            for (l, b) in kb.iter().enumerate() {
                let marginal: f64 = (0..10).map(|k| image(k, l)).sum();
                // (The fine bins interpolate the kernel: within 4e-3.)
                assert!((marginal - b).abs() < 4e-3, "vertex {v}, β bin {l}: {marginal} vs {b}");
                // The same at every vertex, to rounding: all mass at β = 0.
                let first: f64 = (0..10).map(|k| d.values[(0, k * 10 + l)]).sum();
                assert!((marginal - first).abs() < 1e-12, "vertex {v}, β bin {l}");
            }
            // Away from the border the support is a whole disk: α follows 2α/r².
            if (0.25..=0.75).contains(&p[0]) && (0.25..=0.75).contains(&p[1]) {
                checked += 1;
                for (k, a) in ka.iter().enumerate() {
                    let marginal: f64 = (0..10).map(|l| image(k, l)).sum();
                    // The grid's vertices in a disk of 12 spacings fluctuate
                    // by about a ring of them (the lattice-point count of a
                    // disk), most of it in the outer bins.
                    let tol = if k < 8 { 0.01 } else { 0.02 };
                    assert!((marginal - a).abs() < tol, "vertex {v}, α bin {k}: {marginal} vs {a}");
                }
            }
        }
        assert!(checked > 500);
    }

    #[test]
    fn spin_images_are_distributions_rigid_and_order_invariant_and_never_constant() {
        let mesh = bumpy_sphere(3);
        let spin = SpinImages::new(vec![0.05, 0.15]);
        let a = compute(&spin, &mesh);
        assert_eq!(a.len(), 200);
        for v in 0..mesh.n_vertices() {
            for s in 0..2 {
                let sum: f64 = (0..100).map(|j| a.values[(v, 100 * s + j)]).sum();
                assert!((sum - 1.0).abs() < 1e-12, "vertex {v}: {sum}");
            }
        }
        a.normalized_min_max().unwrap();
        assert_rigid_and_order_invariant(&mesh, |m| compute(&spin, m), 1e-9, 1e-6);
    }

    #[test]
    fn on_a_sphere_the_image_is_that_of_a_spherical_cap() {
        // On the unit sphere a point at angle θ from p sits at α = sin θ,
        // β = cos θ − 1 (outward normals); with r < 1 the cylindrical support
        // is the cap θ ≤ asin r (β ≥ −r holds there for r ≤ 0.8), of area
        // density sin θ dθ up to 2π.
        let mesh = icosphere(4);
        let radius = 0.15; // of √area
        let r = radius * mesh.total_area().sqrt();
        let d = compute(&SpinImages::new(vec![radius]), &mesh);
        let theta_max = r.asin();
        let steps = 4000;
        let mut expected = vec![0.0; 100];
        let mut total = 0.0;
        for i in 0..steps {
            let th = theta_max * (i as f64 + 0.5) / steps as f64;
            let w = th.sin();
            total += w;
            let ka = kernel(th.sin() / (r / 10.0) - 0.5, 10);
            let kb = kernel((th.cos() - 1.0 + r) / (2.0 * r / 10.0) - 0.5, 10);
            for k in 0..10 {
                for l in 0..10 {
                    expected[k * 10 + l] += w * ka[k] * kb[l];
                }
            }
        }
        expected.iter_mut().for_each(|e| *e /= total);
        for v in (0..mesh.n_vertices()).step_by(41) {
            for (j, e) in expected.iter().enumerate() {
                let got = d.values[(v, j)];
                assert!((got - e).abs() < 0.01, "vertex {v}, bin {j}: {got} vs {e}");
            }
        }
    }

    #[test]
    fn bad_parameters_are_named_errors() {
        let mesh = icosphere(1);
        let input = DescriptorInput::new().with_mesh(&mesh);
        for spin in [
            SpinImages::new(vec![]),
            SpinImages::new(vec![0.0]),
            SpinImages::new(vec![f64::NAN]),
            SpinImages { alpha_bins: 0, ..SpinImages::new(vec![0.1]) },
            SpinImages { beta_bins: 100, ..SpinImages::new(vec![0.1]) },
        ] {
            assert!(matches!(spin.compute(&input), Err(DescriptorError::BadParameter { .. })), "{spin:?}");
        }
        assert!(matches!(
            SpinImages::new(vec![0.1]).compute(&DescriptorInput::new()),
            Err(DescriptorError::MissingInput { .. })
        ));
    }

    #[test]
    fn the_spec_language_names_spin_images() {
        use crate::{DescriptorSpec, ResolvedFamily};
        let spec = DescriptorSpec::parse("spin:2@r=[0.05,0.1]").unwrap();
        assert_eq!(spec.n_columns(), 200);
        assert_eq!(DescriptorSpec::parse(&spec.to_string()).unwrap(), spec);
        for bad in ["spin:1@t=[1,2]", "spin:1@samples=3", "spin:1@r=[0,1]", "spin:0"] {
            assert!(DescriptorSpec::parse(bad).is_err(), "{bad}");
        }
        let mesh = bumpy_sphere(2);
        let resolved =
            DescriptorSpec::parse("spin:1").unwrap().resolve(&DescriptorInput::new().with_mesh(&mesh)).unwrap();
        let ResolvedFamily::Spin(s) = &resolved.families[0] else { panic!("{resolved:?}") };
        assert!((s.radii[0] - 0.1).abs() < 1e-12);
        let d = resolved.compute(&DescriptorInput::new().with_mesh(&mesh)).unwrap();
        assert_eq!(d.len(), 100);
        assert_eq!(d.columns[12].name, "spin[r=0.1,a=1,b=2]");
    }
}
