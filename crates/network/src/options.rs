//! [`NetworkOptions`]: the schedule of the latent bases and how a new member
//! chooses its neighbours (docs/method.md §12).

use crate::NetworkError;

/// Options of the joint solve ([`crate::sync`]), of an add ([`crate::add`])
/// and of the neighbour choice ([`crate::choose_neighbours`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkOptions {
    /// First basis size k of the spectral upsampling.
    pub k_start: usize,
    /// Last basis size K (every member needs K eigenpairs).
    pub k_end: usize,
    /// Growth of k per level.
    pub step: usize,
    /// Latent columns per eigenfunction: `m = ⌊alpha · k⌋` at size k
    /// (Consistent ZoomOut's 0.9: the top of a truncated basis is not consistent).
    pub alpha: f64,
    /// Farthest-point samples per member on which the maps of the upsampling
    /// levels are fitted.
    pub samples: usize,
    /// Reweighting rounds (residual weights, then a new solve) per level.
    pub reweight: usize,
    /// Neighbours of a new member nearest by signature.
    pub near: usize,
    /// Further neighbours spread along the order of addition.
    pub spread: usize,
}

impl Default for NetworkOptions {
    fn default() -> Self {
        Self { k_start: 20, k_end: 80, step: 5, alpha: 0.9, samples: 1000, reweight: 2, near: 4, spread: 2 }
    }
}

impl NetworkOptions {
    /// Checks the ranges.
    pub fn check(&self) -> Result<(), NetworkError> {
        let bad = |name, value: String, why| Err(NetworkError::BadOption { name, value, why });
        if self.k_start < 2 || self.k_start > self.k_end {
            return bad("k_start", format!("{} (k_end {})", self.k_start, self.k_end), "2 ≤ k_start ≤ k_end");
        }
        if self.step == 0 {
            return bad("step", "0".into(), "≥ 1");
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return bad("alpha", self.alpha.to_string(), "0 < alpha ≤ 1");
        }
        if self.samples < self.k_end {
            return bad("samples", self.samples.to_string(), "at least k_end");
        }
        if self.near + self.spread == 0 {
            return bad("near + spread", "0".into(), "a new member needs at least one neighbour");
        }
        Ok(())
    }

    /// The basis sizes of the upsampling: `k_start, k_start + step, …, k_end`.
    pub fn levels(&self) -> Vec<usize> {
        let mut v: Vec<usize> = (self.k_start..self.k_end).step_by(self.step.max(1)).collect();
        v.push(self.k_end);
        v
    }

    /// Latent columns at basis size k: `max(1, ⌊alpha · k⌋)`.
    pub fn latent_size(&self, k: usize) -> usize {
        ((self.alpha * k as f64).floor() as usize).clamp(1, k)
    }

    /// Latent columns of a finished basis (at `k_end`).
    pub fn latent_columns(&self) -> usize {
        self.latent_size(self.k_end)
    }
}
