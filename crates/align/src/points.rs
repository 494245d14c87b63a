//! Point sets of the alignment: area-weighted, centred, unit-area vertex
//! positions, nearest neighbours between them, and the symmetric matching.

use faer::Mat;
use modlat_mesh::TriMesh;

use crate::AlignError;

/// A point in 3D.
pub(crate) type P3 = [f64; 3];

/// Area-weighted vertex positions of `mesh`, centred on their centroid and
/// scaled to unit total area, with the weights (a third of the incident face
/// areas per vertex, summing to 1).
pub(crate) fn normalised_points(mesh: &TriMesh, what: &'static str) -> Result<(Vec<P3>, Vec<f64>), AlignError> {
    let area = mesh.total_area();
    if !(area > 0.0 && area.is_finite()) {
        return Err(AlignError::Input { what, why: format!("total area {area} is not positive") });
    }
    let mut w = vec![0.0; mesh.n_vertices()];
    for (f, face) in mesh.faces().iter().enumerate() {
        for &v in face {
            w[v] += mesh.face_area(f) / (3.0 * area);
        }
    }
    let p = mesh.positions();
    let c = [0, 1, 2].map(|k| p.iter().zip(&w).map(|(x, w)| w * x[k]).sum::<f64>());
    let s = 1.0 / area.sqrt();
    Ok((p.iter().map(|x| [0, 1, 2].map(|k| (x[k] - c[k]) * s)).collect(), w))
}

/// The points as the rows of a |P| × 3 matrix.
pub(crate) fn rows(points: &[P3]) -> Mat<f64> {
    Mat::from_fn(points.len(), 3, |i, k| points[i][k])
}

/// For every query point, the index of its nearest point.
pub(crate) fn nearest(queries: &[P3], points: &[P3]) -> Result<Vec<usize>, AlignError> {
    Ok(modlat_fmap::nearest_rows(rows(queries).as_ref(), rows(points).as_ref())?)
}

pub(crate) fn distance(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The mean symmetric nearest-neighbour distance of weighted point sets, given the matches both ways.
pub(crate) fn symmetric_residual(
    fixed: &[P3],
    fixed_w: &[f64],
    moving: &[P3],
    w: &[f64],
    there: &[usize],
    back: &[usize],
) -> f64 {
    let a: f64 = moving.iter().zip(there).zip(w).map(|((x, &j), w)| w * distance(*x, fixed[j])).sum();
    let b: f64 = fixed.iter().zip(back).zip(fixed_w).map(|((y, &i), w)| w * distance(*y, moving[i])).sum();
    0.5 * (a + b)
}

/// How many entries of two match lists differ (all of them when there was no previous list).
pub(crate) fn changed(previous: Option<&[usize]>, now: &[usize]) -> usize {
    match previous {
        Some(p) if p.len() == now.len() => p.iter().zip(now).filter(|(a, b)| a != b).count(),
        _ => now.len(),
    }
}

/// The symmetric nearest-neighbour matching of moving onto fixed points.
pub(crate) struct Matching {
    /// For every moving point, the summed weight of the fixed points matched to it.
    pub(crate) weight: Vec<f64>,
    /// For every moving point, the weighted mean of the fixed points matched to it.
    pub(crate) targets: Vec<P3>,
    /// Both directions' matches, moving → fixed then fixed → moving.
    pub(crate) matches: Vec<usize>,
    /// The mean symmetric distance at this matching.
    pub(crate) residual: f64,
}

/// For every moving point, the weight and the weighted mean of the fixed
/// points matched to it: its own nearest fixed point (its weight), and every
/// fixed point whose nearest moving point it is (their weights) — the
/// symmetric nearest-neighbour matching, which keeps a fit from shrinking the
/// moving shape onto part of the fixed one.
pub(crate) fn symmetric_matching(
    fixed: &[P3],
    fixed_w: &[f64],
    moving: &[P3],
    w: &[f64],
) -> Result<Matching, AlignError> {
    let there = nearest(moving, fixed)?;
    let back = nearest(fixed, moving)?;
    let mut weight: Vec<f64> = w.to_vec();
    let mut sum: Vec<P3> = there.iter().zip(w).map(|(&j, &wi)| fixed[j].map(|c| wi * c)).collect();
    for ((y, &wj), &i) in fixed.iter().zip(fixed_w).zip(&back) {
        weight[i] += wj;
        for k in 0..3 {
            sum[i][k] += wj * y[k];
        }
    }
    let targets = sum.iter().zip(&weight).map(|(s, &wi)| s.map(|c| c / wi)).collect();
    let residual = symmetric_residual(fixed, fixed_w, moving, w, &there, &back);
    let mut matches = there;
    matches.extend(back);
    Ok(Matching { weight, targets, matches, residual })
}
