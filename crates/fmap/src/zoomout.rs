//! Point maps as [`modlat_transfer::PointMap`]s: recovery from a functional
//! map in both directions, the functional map of a point map, and ZoomOut
//! (Melzi, Ren, Rodolà, Sharma, Wonka & Ovsjanikov 2019).
//!
//! A functional map `C` (k̃ × k) carries source coefficients to target
//! coefficients; for a correspondence it sends the spectral coefficients of a
//! delta at source vertex `i`, `Φ[i, :]ᵀ`, to those of a delta at its image
//! `j`: `C Φ[i, :]ᵀ ≈ Φ̃[j, :]ᵀ`. Both directions of point map come from that
//! one relation, by nearest neighbours between the rows of `Φ Cᵀ` and those of
//! `Φ̃` (in k̃ dimensions):
//!
//! * [`FunctionalMap::target_to_source`]: each target vertex takes the source
//!   vertex whose pushed delta is nearest;
//! * [`FunctionalMap::source_to_target`]: each source vertex takes the target
//!   vertex nearest to its pushed delta.
//!
//! Conversely a point map from `B` to `A` defines the pull-back of functions
//! on `A` to `B`, whose functional map is `C = Φ_B⁺ Π Φ_A = Φ_Bᵀ M_B Π Φ_A`
//! ([`FunctionalMap::from_point_map`], the best map on the truncated bases).
//!
//! ZoomOut alternates the two on growing bases: from a point map `T`
//! (from → to), `C_k = Φ_from,k⁺ Π_T Φ_to,k` (k × k), then `T` from `C_k`
//! by nearest neighbours, for `k = k₀, k₀ + s, …, k_max` (the paper's
//! Algorithm 1; spectral upsampling). It refines any initial map.

use faer::{Mat, MatRef};
use modlat_laplace::Spectrum;
use modlat_transfer::PointMap;

use crate::basis::{a_b, basis};
use crate::{FmapError, FunctionalMap, ground_truth_map, nearest_rows};

pub(crate) fn point_map(images: Vec<usize>, to_vertices: usize) -> Result<PointMap, FmapError> {
    PointMap::new(images, to_vertices).map_err(|e| match e {
        modlat_transfer::TransferError::ImageOutOfRange { image, len, .. } => {
            FmapError::IndexOutOfRange { what: "point map", index: image, len }
        }
        other => FmapError::ShapeMismatch { what: other.to_string() },
    })
}

impl FunctionalMap {
    /// The rows of `Φ Cᵀ` (|V| × k̃): every source vertex's delta, pushed to the target basis.
    fn pushed_deltas(&self, source: &Spectrum) -> Result<Mat<f64>, FmapError> {
        let phi = basis(source, self.k_source(), "source")?;
        Ok(a_b(phi, self.matrix().transpose()))
    }

    /// The point map from the target to the source encoded by this map: target
    /// vertex `j` goes to the source vertex `i` minimising
    /// `‖C Φ[i, :]ᵀ − Φ̃[j, :]ᵀ‖`. The map has |Ṽ| entries, each below |V|.
    pub fn target_to_source(&self, source: &Spectrum, target: &Spectrum) -> Result<PointMap, FmapError> {
        let pushed = self.pushed_deltas(source)?;
        let phi_t = basis(target, self.k_target(), "target")?;
        point_map(nearest_rows(phi_t, pushed.as_ref())?, source.n_vertices())
    }

    /// The point map from the source to the target encoded by this map: source
    /// vertex `i` goes to the target vertex `j` minimising
    /// `‖C Φ[i, :]ᵀ − Φ̃[j, :]ᵀ‖`. The map has |V| entries, each below |Ṽ|.
    pub fn source_to_target(&self, source: &Spectrum, target: &Spectrum) -> Result<PointMap, FmapError> {
        let pushed = self.pushed_deltas(source)?;
        let phi_t = basis(target, self.k_target(), "target")?;
        point_map(nearest_rows(pushed.as_ref(), phi_t)?, target.n_vertices())
    }

    /// The functional map of the pull-back along `target_to_source` (a point
    /// map from the target to the source): `C = Φ̃ᵀ M̃ Π Φ` (k_target × k_source),
    /// carrying source functions to the target. A map of the wrong direction
    /// (vertex counts swapped) is a shape error.
    pub fn from_point_map(
        target_to_source: &PointMap,
        source: &Spectrum,
        target: &Spectrum,
        k_source: usize,
        k_target: usize,
    ) -> Result<Self, FmapError> {
        if target_to_source.from_vertices() != target.n_vertices()
            || target_to_source.to_vertices() != source.n_vertices()
        {
            return Err(FmapError::ShapeMismatch {
                what: format!(
                    "the point map goes from {} to {} vertices; a map from the target ({}) to the source ({}) is needed",
                    target_to_source.from_vertices(),
                    target_to_source.to_vertices(),
                    target.n_vertices(),
                    source.n_vertices()
                ),
            });
        }
        ground_truth_map(source, target, k_source, k_target, target_to_source.images())
    }
}

/// Basis sizes of [`zoomout`]: `k_start, k_start + step, …` up to `k_end`
/// (included, even when the step overshoots it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZoomOutOptions {
    /// k₀, the first basis size.
    pub k_start: usize,
    /// k_max, the last basis size.
    pub k_end: usize,
    /// Growth of k per iteration.
    pub step: usize,
}

impl Default for ZoomOutOptions {
    /// k from 20 to 100 by 5 (as in the ZoomOut paper's experiments on FAUST).
    fn default() -> Self {
        Self { k_start: 20, k_end: 100, step: 5 }
    }
}

impl ZoomOutOptions {
    /// The basis sizes in order.
    pub fn sizes(&self) -> Result<Vec<usize>, FmapError> {
        if self.k_start == 0 || self.k_end == 0 {
            return Err(FmapError::EmptyBasis);
        }
        if self.step == 0 || self.k_end < self.k_start {
            return Err(FmapError::BadParameter {
                name: "zoomout step / k_end below k_start",
                value: self.step as f64,
            });
        }
        let mut sizes: Vec<usize> = (self.k_start..=self.k_end).step_by(self.step).collect();
        if sizes.last() != Some(&self.k_end) {
            sizes.push(self.k_end);
        }
        Ok(sizes)
    }
}

/// What ZoomOut did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ZoomOutReport {
    /// Basis size of every iteration.
    pub sizes: Vec<usize>,
    /// Vertices whose image changed at every iteration.
    pub changed: Vec<usize>,
}

/// The result of [`zoomout`].
#[derive(Debug, Clone)]
pub struct ZoomOut {
    /// The refined point map (same direction as the initial one).
    pub map: PointMap,
    /// The last functional map, `C = Φ_from⁺ Π Φ_to` (k_max × k_max): the
    /// pull-back along `map`, carrying functions on `to` to `from`.
    pub fmap: FunctionalMap,
    /// Iterations.
    pub report: ZoomOutReport,
}

/// ZoomOut: refines `initial` (a point map from the shape of `from` to the
/// shape of `to`) by alternating `C_k = Φ_from,k⁺ Π Φ_to,k` and nearest
/// neighbours on growing bases (module docs). Both spectra need `k_end`
/// eigenpairs.
pub fn zoomout(
    from: &Spectrum,
    to: &Spectrum,
    initial: &PointMap,
    options: &ZoomOutOptions,
) -> Result<ZoomOut, FmapError> {
    let sizes = options.sizes()?;
    // In functional-map terms the source is `to` and the target is `from`.
    let mut map = initial.clone();
    let mut changed = Vec::with_capacity(sizes.len());
    let mut fmap = None;
    for &k in &sizes {
        let c = FunctionalMap::from_point_map(&map, to, from, k, k)?;
        let next = c.target_to_source(to, from)?;
        changed.push(next.images().iter().zip(map.images()).filter(|(a, b)| a != b).count());
        map = next;
        fmap = Some(c);
    }
    let fmap = fmap.ok_or(FmapError::EmptyBasis)?;
    Ok(ZoomOut { map, fmap, report: ZoomOutReport { sizes, changed } })
}

/// The point map from the rows of `from` to the rows of `to` by nearest
/// neighbours in a common feature space (|V_from| × d and |V_to| × d, e.g.
/// corresponding descriptors or embeddings).
pub fn nearest_point_map(from: MatRef<'_, f64>, to: MatRef<'_, f64>) -> Result<PointMap, FmapError> {
    point_map(nearest_rows(from, to)?, to.nrows())
}
