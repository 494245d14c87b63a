//! The initial hypotheses of a pair: where the source starts (a rigid motion of its
//! normalised coordinates) and, for the intrinsic ones, which functional map it starts from.
//!
//! * Intrinsic: the functional-map energy of modlat-fmap (unit-norm WKS, descriptor,
//!   resolvent Laplacian mask, descriptor commutativity and the orientation-preserving term
//!   of Ren et al. 2018) solved exactly at a few basis sizes and orientation weights
//!   ([`IntrinsicVariant`]), each map recovered by nearest neighbours without ZoomOut (ZoomOut
//!   locks in the partial flips of a map; the smooth-shells layers refine it instead). The
//!   hypothesis starts from the rotation that best aligns each source vertex with its image
//!   (weighted Kabsch) and keeps the map's `C` on the coarse layers. The WKS and the
//!   orientation operators are computed once for all variants.
//! * Extrinsic: the coordinates as given (the identity) and the principal axes of the source
//!   onto those of the target with every sign pattern that makes a rotation (four).

use faer::Mat;
use modlat_fmap::{FmapEnergy, FunctionalMap, OrientationOperators, orientation_operators, wks_unit};
use modlat_laplace::Spectrum;
use modlat_mesh::TriMesh;

use crate::linalg::{IDENTITY, Rotation, is_proper, kabsch, nearest_orthogonal, principal_axes, rows, tmul};
use crate::shell::Side;
use crate::{MatchError, MatchOptions};

/// One setting of the intrinsic functional-map fit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicVariant {
    /// Basis size of the fit (on both shapes).
    pub k: usize,
    /// Weight of the orientation-preserving term.
    pub orientation: f64,
}

/// Where a hypothesis starts.
#[derive(Debug, Clone)]
pub struct Hypothesis {
    /// `intrinsic k=30 o=0.1`, `identity`, `axes 3`, …
    pub name: String,
    /// The source's coordinates start at `rotation x + shift`.
    pub rotation: Rotation,
    /// See `rotation`.
    pub shift: [f64; 3],
    /// The functional map held on the coarse layers (`Φ_X C ≈ Π Φ_Y`), if any.
    pub c: Option<Mat<f64>>,
}

/// Basis size of a hypothesis's `C` (the coarse layers use up to 20 + 9 eigenfunctions).
const COARSE_BASIS: usize = 29;

/// `C` (kk × kk, orthogonal) of a point map from the source to the target.
fn c_of_map(src: &Side, dst: &Side, images: &[usize], mass: &[f64]) -> Result<Mat<f64>, MatchError> {
    let kk = COARSE_BASIS.min(src.phi.ncols()).min(dst.phi.ncols());
    let b = Mat::from_fn(src.n(), kk, |p, j| mass[p] * dst.phi[(images[p], j)]);
    nearest_orthogonal(&tmul(src.phi.subcols(0, kk), b.as_ref()))
}

/// The intrinsic hypotheses (module docs).
pub(crate) fn intrinsic(
    src: (&TriMesh, &Spectrum),
    dst: (&TriMesh, &Spectrum),
    sides: (&Side, &Side),
    o: &MatchOptions,
) -> Result<Vec<Hypothesis>, MatchError> {
    if o.intrinsic.is_empty() {
        return Ok(Vec::new());
    }
    let k_big = o.intrinsic.iter().map(|v| v.k).max().unwrap_or(1);
    // The WKS bands span the first `wks_eigenpairs` eigenvalues, whatever else the spectra hold,
    // so that the descriptors (and the maps) do not depend on how many eigenpairs were computed.
    let first = |s: &Spectrum| {
        let k = o.wks_eigenpairs.min(s.len());
        Spectrum { evals: s.evals[..k].to_vec(), evecs: s.evecs.as_ref().subcols(0, k).to_owned(), ..s.clone() }
    };
    let (ws, wd) = rayon::join(|| wks_unit(&first(src.1), o.descriptors), || wks_unit(&first(dst.1), o.descriptors));
    let (ws, wd) = (ws?, wd?);
    let every = o.orientation_every.max(1);
    let pick = |d: &Mat<f64>| {
        let cols: Vec<usize> = (0..d.ncols()).step_by(every).collect();
        Mat::from_fn(d.nrows(), cols.len(), |i, j| d[(i, cols[j])])
    };
    let needs_orientation = o.intrinsic.iter().any(|v| v.orientation > 0.0);
    let operators = if needs_orientation {
        let (a, b) = rayon::join(
            || orientation_operators(dst.0, dst.1, k_big, pick(&wd).as_ref()),
            || orientation_operators(src.0, src.1, k_big, pick(&ws).as_ref()),
        );
        // The fit goes target → source: its "source" is the target shape.
        Some(OrientationOperators { source: a?, target: b? })
    } else {
        None
    };
    let (side_s, side_d) = sides;
    use rayon::prelude::*;
    o.intrinsic
        .par_iter()
        .map(|v| -> Result<Hypothesis, MatchError> {
            let energy = FmapEnergy { k_source: v.k, k_target: v.k, orientation: v.orientation, ..Default::default() };
            let ops = if v.orientation > 0.0 { operators.as_ref() } else { None };
            let (c, _) = FunctionalMap::fit_energy(dst.1, src.1, wd.as_ref(), ws.as_ref(), ops, &energy)?;
            let map = c.target_to_source(dst.1, src.1)?;
            let images = map.images();
            let aligned = rows(side_d.x.as_ref(), images);
            let (rotation, shift) = kabsch(side_s.x.as_ref(), aligned.as_ref(), &side_s.weights)?;
            Ok(Hypothesis {
                name: format!("intrinsic k={} o={}", v.k, v.orientation),
                rotation,
                shift,
                c: Some(c_of_map(side_s, side_d, images, &src.1.mass.diagonal)?),
            })
        })
        .collect()
}

/// The extrinsic hypotheses (module docs).
pub(crate) fn extrinsic(src: &Side, dst: &Side) -> Result<Vec<Hypothesis>, MatchError> {
    let mut out = vec![Hypothesis { name: "identity".into(), rotation: IDENTITY, shift: [0.0; 3], c: None }];
    let (ax, ay) = (principal_axes(src.x.as_ref(), &src.weights)?, principal_axes(dst.x.as_ref(), &dst.weights)?);
    for signs in 0..8u32 {
        let s = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
        // x ↦ A_yᵀ diag(s) A_x x: the source's axes onto the target's.
        let r: Rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| ay[k][i] * s[k] * ax[k][j]).sum::<f64>()));
        if is_proper(&r) {
            out.push(Hypothesis { name: format!("axes {signs}"), rotation: r, shift: [0.0; 3], c: None });
        }
    }
    Ok(out)
}
