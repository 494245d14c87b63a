//! How far a map can be trusted, from what needs no ground truth:
//!
//! * `fit`: the final objective of the winning hypothesis (mean distance of the matches
//!   between the deformed source shell and the target, coordinates and normals, relative
//!   to the target's rms radius) — a map that had to be forced onto the target fits worse;
//! * `reversed`: the share of the source's area whose image triangles turn against the
//!   target's normals ([`reversed_fraction`]): 0 for an orientation-preserving map, 1 for a
//!   mirror image, the flipped share for a map with a flipped part;
//! * `coverage`: the share of the target's vertices that are some source vertex's image: a
//!   map that folds a part onto another leaves the rest of the target uncovered.
//!
//! `value = exp(−fit / 0.08) · clamp((coverage − 0.3) / 0.25, 0, 1)`, in `[0, 1]`. The
//! constants were chosen on the maps of `docs/experiments/fig7.md` (FAUST_r, TOSCA and TOSCA
//! non-isometric, 81 pairs): `fit` and `coverage` each rank the true errors with a Spearman
//! correlation near 0.9, `reversed` near 0.8 and adds nothing to them, so it is reported and
//! left out of `value`. Below [`CONFIDENCE_WARNING`] a map is likely to hold a flipped or
//! misplaced part; how well that holds on every evaluated pair is in the same page.

use faer::Mat;
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;

use crate::MatchError;
use crate::linalg::{kabsch, mul, rows, solve_spd, tmul};
use crate::shell::{Side, vertex_normals};

/// Maps with a [`Confidence::value`] below this are reported with a warning.
pub const CONFIDENCE_WARNING: f64 = 0.3;

/// The confidence of a map (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Confidence {
    /// In `[0, 1]`: higher is better.
    pub value: f64,
    /// The winner's final objective.
    pub fit: f64,
    /// Share of the source area mapped with reversed orientation.
    pub reversed: f64,
    /// Share of the target's vertices that are the image of some source vertex.
    pub coverage: f64,
}

/// The fit at which [`Confidence::value`] has fallen to 1/e.
const FIT_SCALE: f64 = 0.08;
/// [`Confidence::value`] is zero at or below this coverage …
const COVERAGE_ZERO: f64 = 0.3;
/// … and stops growing with it this much above.
const COVERAGE_RAMP: f64 = 0.25;

impl Confidence {
    fn from_parts(src: &TriMesh, dst: &TriMesh, images: &[usize], fit: f64) -> Self {
        let reversed = reversed_fraction(src, dst, images);
        let mut hit = vec![false; dst.n_vertices()];
        for &j in images {
            hit[j] = true;
        }
        let coverage = hit.iter().filter(|&&h| h).count() as f64 / dst.n_vertices().max(1) as f64;
        let value = (-fit / FIT_SCALE).exp() * ((coverage - COVERAGE_ZERO) / COVERAGE_RAMP).clamp(0.0, 1.0);
        Confidence { value: if value.is_finite() { value } else { 0.0 }, fit, reversed, coverage }
    }
}

/// The confidence of any point map `images` (every source vertex to a target vertex)
/// between two shapes with spectra of at least `k` eigenpairs: the source rigidly aligned
/// onto the images (weighted Kabsch), its shell `k` deformed by the smooth displacement in its
/// first `k` eigenfunctions that best sends every vertex to its image's place on the target's
/// shell (least squares), and `fit` the area-weighted mean distance that remains between the
/// deformed shell and the images, coordinates and normals (weight `normal_weight`), relative
/// to the target shell's rms radius. A map that a smooth orientation-preserving deformation
/// explains fits well; a flipped part, a swapped limb or a mirror image does not.
pub fn assess(
    src: (&TriMesh, &Spectrum),
    dst: (&TriMesh, &Spectrum),
    images: &[usize],
    k: usize,
    normal_weight: f64,
) -> Result<Confidence, MatchError> {
    let side_s = Side::new(src.0, src.1, "source")?;
    let side_d = Side::new(dst.0, dst.1, "target")?;
    if images.len() != side_s.n() || images.iter().any(|&j| j >= side_d.n()) {
        return Err(MatchError::BadInput {
            which: "source",
            why: format!(
                "the map has {} entries for {} vertices, or an image beyond {}",
                images.len(),
                side_s.n(),
                side_d.n()
            ),
        });
    }
    let k = k.min(side_s.phi.ncols()).min(side_d.phi.ncols());
    if k < 2 {
        return Err(MatchError::BadOption { name: "k", why: "the assessment needs at least 2 eigenpairs".into() });
    }
    let aligned = rows(side_d.x.as_ref(), images);
    let (r, t) = kabsch(side_s.x.as_ref(), aligned.as_ref(), &side_s.weights)?;
    let weights = crate::shell::shell_weights(k, k);
    let sx = side_s.shell(&weights, &r, t);
    let sy = side_d.shell(&weights, &crate::linalg::IDENTITY, [0.0; 3]);
    let phi = side_s.phi.subcols(0, k);
    let resid = Mat::from_fn(side_s.n(), 3, |i, c| sy[(images[i], c)] - sx[(i, c)]);
    let wphi = Mat::from_fn(side_s.n(), k, |i, j| side_s.weights[i] * phi[(i, j)]);
    let g = tmul(wphi.as_ref(), phi);
    let tau = solve_spd(&g, &tmul(wphi.as_ref(), resid.as_ref()), "the assessment's deformation")?;
    let morph = &sx + mul(phi, tau.as_ref());
    let (nx, ny) = (vertex_normals(side_s.mesh, morph.as_ref()), vertex_normals(side_d.mesh, sy.as_ref()));
    let scale = (sy.norm_l2() / (sy.nrows() as f64).sqrt()).max(1e-300);
    let fit = (0..side_s.n())
        .map(|i| {
            let j = images[i];
            let d: f64 = (0..3)
                .map(|c| {
                    (morph[(i, c)] - sy[(j, c)]).powi(2) + (normal_weight * scale * (nx[(i, c)] - ny[(j, c)])).powi(2)
                })
                .sum();
            side_s.weights[i] * d.sqrt()
        })
        .sum::<f64>()
        / scale;
    Ok(Confidence::from_parts(side_s.mesh, side_d.mesh, images, fit))
}

/// The share of `src`'s area (over faces whose three corners go to three distinct target
/// vertices) whose image triangle, with the corners in the source face's order, is oriented
/// against the target's vertex normals at its corners. Both meshes must be consistently
/// oriented; 0 when no face has a proper image.
pub fn reversed_fraction(src: &TriMesh, dst: &TriMesh, images: &[usize]) -> f64 {
    let pd = dst.positions();
    let pos = faer::Mat::from_fn(pd.len(), 3, |i, k| pd[i][k]);
    let n = vertex_normals(dst, pos.as_ref());
    let (mut reversed, mut proper) = (0.0, 0.0);
    for (f, face) in src.faces().iter().enumerate() {
        let [i, j, k] = face.map(|v| images[v]);
        if i == j || j == k || i == k {
            continue;
        }
        let (p, q, r) = (pd[i], pd[j], pd[k]);
        let e1 = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let e2 = [r[0] - p[0], r[1] - p[1], r[2] - p[2]];
        let cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
        let s: f64 = (0..3).map(|c| cr[c] * (n[(i, c)] + n[(j, c)] + n[(k, c)])).sum();
        let a = src.face_area(f);
        proper += a;
        if s < 0.0 {
            reversed += a;
        }
    }
    if proper > 0.0 { reversed / proper } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use modlat_mesh::primitives::icosphere;

    #[test]
    fn the_identity_keeps_orientation_and_a_mirror_reverses_it() {
        let sphere = icosphere(3);
        let n = sphere.n_vertices();
        let identity: Vec<usize> = (0..n).collect();
        assert_eq!(reversed_fraction(&sphere, &sphere, &identity), 0.0);
        // The mirror x ↦ −x of the sphere, as a vertex map: each vertex to the vertex nearest its reflection.
        let p = sphere.positions();
        let mirror: Vec<usize> = (0..n)
            .map(|i| {
                let q = [-p[i][0], p[i][1], p[i][2]];
                (0..n)
                    .min_by(|&a, &b| {
                        let d = |v: usize| (0..3).map(|k| (p[v][k] - q[k]).powi(2)).sum::<f64>();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap_or(0)
            })
            .collect();
        assert!(reversed_fraction(&sphere, &sphere, &mirror) > 0.99);
        // A rotation (vertex permutation by a quarter turn about z, nearest vertex) keeps it.
        let turn: Vec<usize> = (0..n)
            .map(|i| {
                let q = [-p[i][1], p[i][0], p[i][2]];
                (0..n)
                    .min_by(|&a, &b| {
                        let d = |v: usize| (0..3).map(|k| (p[v][k] - q[k]).powi(2)).sum::<f64>();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap_or(0)
            })
            .collect();
        assert!(reversed_fraction(&sphere, &sphere, &turn) < 0.01);
    }
}
