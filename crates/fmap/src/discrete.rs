//! Discrete optimisation of a pair of point maps (Ren, Melzi, Wonka &
//! Ovsjanikov, "Discrete Optimization for Shape Matching", SGP 2021), in its
//! bijective ZoomOut form: ZoomOut's spectral upsampling, with both
//! directions of the map optimised together so that each keeps the other
//! honest.
//!
//! Shapes `a` and `b` (bases `Φa`, `Φb`, mass matrices `Ma`, `Mb`), point
//! maps `T_ab` (every vertex of `a` to one of `b`, matrix `Π_ab`) and `T_ba`,
//! functional maps `C_ab` (coefficients on `a` to coefficients on `b`: a
//! function `Φa x` pulled back along `T_ba` is `≈ Φb C_ab x`) and `C_ba`. For
//! each basis size `k = k_start, k_start + step, …, k_end`:
//!
//! 1. **Functional maps from point maps.** `C_ab` minimises
//!    `‖Φb C − Π_ba Φa‖²_Mb + w ‖Π_ab Φb C − Φa‖²_Ma` (`w` = bijectivity /
//!    coupling): the pull-back of `a`'s basis along `T_ba` (ZoomOut's term),
//!    and the same map composed with `T_ab` giving back `a`'s basis. Its normal
//!    equations are the k × k system
//!    `(I + w Gᵀ Ma G) C = Φbᵀ Mb Π_ba Φa + w Gᵀ Ma Φa`, `G = Π_ab Φb`
//!    (`Φbᵀ Mb Φb = I`). `C_ba` the same with the roles swapped.
//! 2. **Point maps from functional maps.** `T_ba` minimises
//!    `c ‖Π_ba Φa C_abᵀ − Φb‖² + b ‖Π_ba Φa C_ba − Φb‖²`: the orthogonality
//!    form of the coupling (ZoomOut's nearest neighbours, `C Φa[i, :]ᵀ ≈
//!    Φb[j, :]ᵀ`) and bijectivity (a delta at `j` carried to `a` by `C_ba` is
//!    again a delta at `T_ba(j)`). Both terms are squared distances between
//!    rows. The two blocks share their query `q = Φb[j, :]`, so for rows
//!    `p₁`, `p₂` of `Φa C_abᵀ` and `Φa C_ba`
//!    `c ‖q − p₁‖² + b ‖q − p₂‖² = (c + b) (‖q − m‖² + e²)` with
//!    `m = (c p₁ + b p₂) / (c + b)` and `e = √(cb) ‖p₁ − p₂‖ / (c + b)`: each
//!    vertex of `b` takes the nearest row of `[m, e]` to its own `[Φb, 0]`,
//!    one exact search in k + 1 dimensions ([`crate::nearest_rows`]) instead
//!    of the 2k of the stacked terms. `T_ab` the same with the
//!    roles swapped.
//!
//! With both weights 1 this is the paper's "bijective ZoomOut", the variant
//! its experiments recommend for refining functional-map initialisations.

use faer::prelude::Solve;
use faer::{Mat, MatRef, Side};
use modlat_laplace::Spectrum;
use modlat_transfer::PointMap;

use crate::basis::{a_b, at_b, basis, mass_times};
use crate::zoomout::point_map;
use crate::{FmapError, ZoomOutOptions, nearest_rows};

/// Options of [`discrete_zoomout`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscreteOptions {
    /// Basis sizes, as ZoomOut's.
    pub schedule: ZoomOutOptions,
    /// Weight `c` of the coupling term (module docs).
    pub coupling: f64,
    /// Weight `b` of the bijectivity term (module docs).
    pub bijectivity: f64,
}

impl Default for DiscreteOptions {
    /// k from 20 to 100 by 5, both weights 1 (bijective ZoomOut).
    fn default() -> Self {
        Self { schedule: ZoomOutOptions::default(), coupling: 1.0, bijectivity: 1.0 }
    }
}

/// What [`discrete_zoomout`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DiscreteReport {
    /// Basis size of every iteration.
    pub sizes: Vec<usize>,
    /// Vertices of `a` whose image changed at every iteration.
    pub changed_ab: Vec<usize>,
    /// Vertices of `b` whose image changed at every iteration.
    pub changed_ba: Vec<usize>,
}

/// The result of [`discrete_zoomout`].
#[derive(Debug, Clone)]
pub struct Discrete {
    /// The refined map from `a` to `b`.
    pub ab: PointMap,
    /// The refined map from `b` to `a`.
    pub ba: PointMap,
    /// Iterations.
    pub report: DiscreteReport,
}

/// Rows `images` of `m` (|images| × cols).
fn gather(m: MatRef<'_, f64>, images: &[usize]) -> Mat<f64> {
    Mat::from_fn(images.len(), m.ncols(), |i, j| m[(images[i], j)])
}

/// The points `[m, e]` of step 2 (module docs) from the rows of `p1` and
/// `p2` (n × k) and the weights `c`, `b`: n × (k + 1).
fn merged_points(p1: MatRef<'_, f64>, p2: MatRef<'_, f64>, c: f64, b: f64) -> Mat<f64> {
    let k = p1.ncols();
    let (wc, wb) = (c / (c + b), b / (c + b));
    let scale = (c * b).sqrt() / (c + b);
    Mat::from_fn(p1.nrows(), k + 1, |i, j| {
        if j < k {
            wc * p1[(i, j)] + wb * p2[(i, j)]
        } else {
            scale * (0..k).map(|l| (p1[(i, l)] - p2[(i, l)]).powi(2)).sum::<f64>().sqrt()
        }
    })
}

/// Step 1 of the module docs: `C` (k × k) carrying coefficients on the shape
/// of `phi_x` to those on the shape of `phi_y`, from the maps `xy` (every
/// vertex of x to y) and `yx`.
fn functional_map(
    phi_x: MatRef<'_, f64>,
    (phi_y, mass_phi_y): (MatRef<'_, f64>, MatRef<'_, f64>),
    xy: &[usize],
    yx: &[usize],
    w: f64,
    spectrum_x: &Spectrum,
) -> Result<Mat<f64>, FmapError> {
    let k = phi_x.ncols();
    // Π_yx Φx and G = Π_xy Φy.
    let pulled = gather(phi_x, yx);
    let g = gather(phi_y, xy);
    let mass_g = mass_times(&spectrum_x.mass, g.as_ref());
    let gtg = at_b(g.as_ref(), mass_g.as_ref());
    let lhs = Mat::from_fn(k, k, |i, j| w * gtg[(i, j)] + if i == j { 1.0 } else { 0.0 });
    let coupled = at_b(mass_phi_y, pulled.as_ref());
    let bij = at_b(mass_g.as_ref(), phi_x);
    let rhs = Mat::from_fn(k, k, |i, j| coupled[(i, j)] + w * bij[(i, j)]);
    let llt = lhs.llt(Side::Lower).map_err(|e| FmapError::Numerical {
        step: "discrete optimisation's functional-map system (Cholesky)",
        why: format!("the {k} × {k} system I + w Gᵀ M G is not positive definite ({e:?})"),
    })?;
    Ok(llt.solve(rhs.as_ref()))
}

/// Discrete optimisation of the pair of maps `ab` (every vertex of `a` to
/// `b`) and `ba` by bijective ZoomOut (module docs). Both spectra need
/// `options.schedule.k_end` eigenpairs.
pub fn discrete_zoomout(
    a: &Spectrum,
    b: &Spectrum,
    ab: &PointMap,
    ba: &PointMap,
    options: &DiscreteOptions,
) -> Result<Discrete, FmapError> {
    let sizes = options.schedule.sizes()?;
    for (name, value) in [("discrete coupling", options.coupling), ("discrete bijectivity", options.bijectivity)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(FmapError::BadParameter { name, value });
        }
    }
    if options.coupling <= 0.0 {
        return Err(FmapError::BadParameter { name: "discrete coupling (must be positive)", value: options.coupling });
    }
    for (map, from, to, what) in [(ab, a, b, "a → b"), (ba, b, a, "b → a")] {
        if map.from_vertices() != from.n_vertices() || map.to_vertices() != to.n_vertices() {
            return Err(FmapError::ShapeMismatch {
                what: format!(
                    "the {what} map goes from {} to {} vertices, the shapes have {} and {}",
                    map.from_vertices(),
                    map.to_vertices(),
                    from.n_vertices(),
                    to.n_vertices()
                ),
            });
        }
    }
    let k_end = *sizes.last().ok_or(FmapError::EmptyBasis)?;
    let full_a = basis(a, k_end, "source")?;
    let full_b = basis(b, k_end, "target")?;
    let (mass_a, mass_b) = (mass_times(&a.mass, full_a), mass_times(&b.mass, full_b));
    let w = options.bijectivity / options.coupling;
    let (mut t_ab, mut t_ba) = (ab.images().to_vec(), ba.images().to_vec());
    let (mut changed_ab, mut changed_ba) = (Vec::with_capacity(sizes.len()), Vec::with_capacity(sizes.len()));
    for &k in &sizes {
        let (phi_a, phi_b) = (full_a.subcols(0, k), full_b.subcols(0, k));
        let (ma, mb) = (mass_a.as_ref().subcols(0, k), mass_b.as_ref().subcols(0, k));
        let (c_ab, c_ba) = rayon::join(
            || functional_map(phi_a, (phi_b, mb), &t_ab, &t_ba, w, a),
            || functional_map(phi_b, (phi_a, ma), &t_ba, &t_ab, w, b),
        );
        let (c_ab, c_ba) = (c_ab?, c_ba?);
        // T_ba: rows of b against [m, e] of Φa C_abᵀ and Φa C_ba; T_ab symmetric.
        let search = |phi_x: MatRef<'_, f64>, c_xy: &Mat<f64>, c_yx: &Mat<f64>, phi_y: MatRef<'_, f64>| {
            let (p1, p2) = (a_b(phi_x, c_xy.transpose()), a_b(phi_x, c_yx.as_ref()));
            let points = merged_points(p1.as_ref(), p2.as_ref(), options.coupling, options.bijectivity);
            let queries = Mat::from_fn(phi_y.nrows(), k + 1, |i, j| if j < k { phi_y[(i, j)] } else { 0.0 });
            nearest_rows(queries.as_ref(), points.as_ref())
        };
        let (next_ba, next_ab) =
            rayon::join(|| search(phi_a, &c_ab, &c_ba, phi_b), || search(phi_b, &c_ba, &c_ab, phi_a));
        let (next_ba, next_ab) = (next_ba?, next_ab?);
        changed_ab.push(next_ab.iter().zip(&t_ab).filter(|(x, y)| x != y).count());
        changed_ba.push(next_ba.iter().zip(&t_ba).filter(|(x, y)| x != y).count());
        (t_ab, t_ba) = (next_ab, next_ba);
    }
    Ok(Discrete {
        ab: point_map(t_ab, b.n_vertices())?,
        ba: point_map(t_ba, a.n_vertices())?,
        report: DiscreteReport { sizes, changed_ab, changed_ba },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The merged search of step 2 ranks rows exactly as the two stacked
    /// terms do: `c ‖q − p₁‖² + b ‖q − p₂‖² = (c + b) ‖[q, 0] − [m, e]‖²`.
    #[test]
    fn merged_points_reproduce_the_weighted_sum_of_the_two_terms() {
        let (n, k) = (7, 5);
        let value = |i: usize, j: usize, s: usize| (((i * 31 + j * 17 + s * 7) % 23) as f64 - 11.0) / 7.0;
        let p1 = Mat::from_fn(n, k, |i, j| value(i, j, 1));
        let p2 = Mat::from_fn(n, k, |i, j| value(i, j, 2) * 0.5);
        let q: Vec<f64> = (0..k).map(|j| value(3, j, 5)).collect();
        for (c, b) in [(1.0, 1.0), (1.0, 0.0), (2.0, 0.5), (0.3, 4.0)] {
            let merged = merged_points(p1.as_ref(), p2.as_ref(), c, b);
            for i in 0..n {
                let stacked: f64 =
                    (0..k).map(|j| c * (q[j] - p1[(i, j)]).powi(2) + b * (q[j] - p2[(i, j)]).powi(2)).sum();
                let mut flat: f64 = (0..k).map(|j| (q[j] - merged[(i, j)]).powi(2)).sum();
                flat += merged[(i, k)].powi(2);
                assert!(((c + b) * flat - stacked).abs() <= 1e-12 * stacked.max(1.0), "{c} {b} row {i}");
            }
        }
    }
}
