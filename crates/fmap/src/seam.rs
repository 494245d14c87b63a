//! [`FmapTransfer`]: a functional map behind the [`modlat_transfer::Transfer`] seam.

use faer::MatRef;
use modlat_laplace::Spectrum;
use modlat_transfer::{FunctionReport, Transfer, TransferError, Transferred, ValueRange, check_functions};

use crate::FunctionalMap;

/// Transport of functions by a functional map, `f ↦ Φ̃ C Φᵀ M f`
/// ([`FunctionalMap::transport`]), as a [`Transfer`]. Linear: the values stay
/// in the input's units ([`ValueRange::AsInput`]).
#[derive(Debug, Clone, Copy)]
pub struct FmapTransfer<'a> {
    fmap: &'a FunctionalMap,
    source: &'a Spectrum,
    target: &'a Spectrum,
}

impl<'a> FmapTransfer<'a> {
    /// The transfer of `fmap`, fitted from `source` to `target`.
    pub fn new(fmap: &'a FunctionalMap, source: &'a Spectrum, target: &'a Spectrum) -> Self {
        Self { fmap, source, target }
    }
}

impl Transfer for FmapTransfer<'_> {
    fn method(&self) -> &str {
        "fmap"
    }

    fn source_vertices(&self) -> usize {
        self.source.n_vertices()
    }

    fn target_vertices(&self) -> usize {
        self.target.n_vertices()
    }

    fn transfer(&self, functions: MatRef<'_, f64>) -> Result<Transferred, TransferError> {
        check_functions(functions, self.source_vertices(), "functions to transfer")?;
        let values =
            self.fmap.transport(self.source, self.target, functions).map_err(|e| TransferError::method("fmap", e))?;
        Ok(Transferred {
            values,
            reports: vec![FunctionReport::direct(); functions.ncols()],
            range: ValueRange::AsInput,
        })
    }
}
