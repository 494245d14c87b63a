//! How far a map can be trusted, from what needs no ground truth:
//!
//! * `fit`: the final objective of the winning hypothesis (mean distance of the matches
//!   between the deformed source shell and the target, coordinates and normals, relative
//!   to the target's rms radius) — a map that had to be forced onto the target fits worse;
//! * `reversed`: the share of the source's area whose image triangles turn against the
//!   target's normals ([`reversed_fraction`]): 0 for an orientation-preserving map, 1 for a
//!   mirror image, the flipped share for a map with a flipped part;
//! * `agreement`: the share of the source's area that the winner and the runner-up send
//!   to within 5 % of √area of each other (1 when only one hypothesis was refined): two
//!   different starts ending on the same map make it likelier to be right;
//! * `margin`: the runner-up's final objective over the winner's (≥ 1).
//!
//! `value = exp(−fit / 0.03) · (1 − min(1, 4 · reversed))`, in `[0, 1]`; the constants and
//! how well `value` ranks the true errors are measured in `docs/experiments/fig7.md`. Below
//! [`CONFIDENCE_WARNING`] a map is likely to hold a flipped or misplaced part.

use modlat_mesh::TriMesh;

use crate::shell::{Side, vertex_normals};

/// Maps with a [`Confidence::value`] below this are reported with a warning.
pub const CONFIDENCE_WARNING: f64 = 0.3;

/// The confidence of a map (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Confidence {
    /// In `[0, 1]`: higher is better.
    pub value: f64,
    /// The winner's final objective.
    pub fit: f64,
    /// Share of the source area mapped with reversed orientation.
    pub reversed: f64,
    /// Share of the source area on which the winner and the runner-up agree.
    pub agreement: f64,
    /// The runner-up's objective over the winner's (infinite without a runner-up).
    pub margin: f64,
}

impl Confidence {
    pub(crate) fn of(sides: (&Side, &Side), map: &[usize], runner_up: Option<&[usize]>, fit: f64, second: Option<f64>) -> Self {
        let (src, dst) = sides;
        let reversed = reversed_fraction(src.mesh, dst.mesh, map);
        let agreement = runner_up.map_or(1.0, |other| {
            let r2 = 0.05f64.powi(2);
            (0..src.n())
                .filter(|&i| (0..3).map(|k| (dst.x[(map[i], k)] - dst.x[(other[i], k)]).powi(2)).sum::<f64>() <= r2)
                .map(|i| src.weights[i])
                .sum()
        });
        let margin = second.map_or(f64::INFINITY, |s| if fit > 0.0 { s / fit } else { f64::INFINITY });
        let value = (-fit / 0.03).exp() * (1.0 - (4.0 * reversed).min(1.0));
        Confidence { value: if value.is_finite() { value } else { 0.0 }, fit, reversed, agreement, margin }
    }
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
