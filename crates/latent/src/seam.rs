//! [`LatentTransfer`]: latent transport behind the [`modlat_transfer::Transfer`]
//! seam, with the module's normalisation convention applied to its input.

use faer::{Mat, MatRef};
use modlat_deembed::Deembedder;
use modlat_observe::{Observer, Silent};
use modlat_transfer::{FunctionReport, Transfer, TransferError, Transferred, ValueRange, check_functions};

use crate::{LatentError, ShapeModule, TransportMode, TransportOptions, Transporter};

/// Latent transport from one module's shape to another's as a [`Transfer`].
///
/// The module records whether its training descriptors were min-max
/// normalised ([`crate::ModuleOptions::normalize`], paper §4). If they were,
/// every input function is normalised the same way before transport — its
/// own minimum to 0, maximum to 1 — and the result is mapped back affinely to
/// the input's `[min, max]` ([`ValueRange::MappedBackToInput`]), so raw and
/// normalised inputs give the same functions up to that stated affine map.
/// A constant function is carried as the same constant (exact under any
/// correspondence; it has no normalised form). Modules built without
/// normalisation transport the values as given ([`ValueRange::AsInput`]).
#[derive(Debug)]
pub struct LatentTransfer<'a> {
    transporter: Transporter<'a>,
    solver: Box<dyn Deembedder>,
    method: &'static str,
}

impl<'a> LatentTransfer<'a> {
    /// Prepares transport `src → dst` (rank completion, the pair map) with `solver` for the de-embedding.
    pub fn new(
        src: &'a ShapeModule,
        dst: &'a ShapeModule,
        options: &TransportOptions,
        solver: Box<dyn Deembedder>,
    ) -> Result<Self, LatentError> {
        let method = match options.mode {
            TransportMode::Plain => "latent",
            TransportMode::Efficient => "latent-efficient",
        };
        Ok(Self { transporter: Transporter::new(src, dst, options)?, solver, method })
    }

    /// The underlying transporter (rank completion diagnostics).
    pub fn transporter(&self) -> &Transporter<'a> {
        &self.transporter
    }

    /// [`Transfer::transfer`], reporting each carried function to `observer`.
    pub fn transfer_observed(
        &self,
        functions: MatRef<'_, f64>,
        observer: &dyn Observer,
    ) -> Result<Transferred, TransferError> {
        check_functions(functions, self.source_vertices(), "functions to transfer")?;
        self.run(functions, observer).map_err(|e| TransferError::method(self.method, e))
    }

    fn run(&self, functions: MatRef<'_, f64>, observer: &dyn Observer) -> Result<Transferred, LatentError> {
        let src = self.transporter.source();
        let (n, m) = (functions.nrows(), functions.ncols());
        let normalize = src.options().normalize;
        // Per column (min, span); a constant column is carried as itself.
        let ranges: Vec<(f64, f64)> = (0..m)
            .map(|j| {
                let col = functions.col(j);
                let lo = col.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (lo, hi - lo)
            })
            .collect();
        let constant = |(lo, span): (f64, f64)| {
            span <= modlat_dictionary::CONSTANT_TOLERANCE * lo.abs().max((lo + span).abs()) || span == 0.0
        };
        let moving: Vec<usize> = (0..m).filter(|&j| !(normalize && constant(ranges[j]))).collect();
        let input = Mat::from_fn(n, moving.len(), |i, k| {
            let j = moving[k];
            let v = functions[(i, j)];
            if normalize { (v - ranges[j].0) / ranges[j].1 } else { v }
        });
        let n_target = self.transporter.target().n_vertices();
        let mut values = Mat::<f64>::zeros(n_target, m);
        let mut reports =
            vec![FunctionReport { converged: true, termination: "constant".into(), ..FunctionReport::default() }; m];
        if !moving.is_empty() {
            let (moved, deembed) =
                self.transporter.transport_batch_observed(input.as_ref(), self.solver.as_ref(), observer)?;
            for (k, &j) in moving.iter().enumerate() {
                let (lo, span) = if normalize { ranges[j] } else { (0.0, 1.0) };
                for i in 0..n_target {
                    values[(i, j)] = lo + span * moved[(i, k)];
                }
                let r = &deembed[k];
                reports[j] = FunctionReport {
                    residual: Some(r.residual),
                    iterations: Some(r.iterations),
                    converged: r.termination.converged(),
                    termination: format!("{:?}", r.termination),
                };
            }
        }
        for j in (0..m).filter(|j| !moving.contains(j)) {
            let c = ranges[j].0;
            for i in 0..n_target {
                values[(i, j)] = c;
            }
        }
        if let Some((i, j)) =
            (0..m).flat_map(|j| (0..n_target).map(move |i| (i, j))).find(|&(i, j)| !values[(i, j)].is_finite())
        {
            return Err(LatentError::NonFiniteResult { function: j, vertex: i });
        }
        let range = if normalize { ValueRange::MappedBackToInput } else { ValueRange::AsInput };
        Ok(Transferred { values, reports, range })
    }
}

impl Transfer for LatentTransfer<'_> {
    fn method(&self) -> &str {
        self.method
    }

    fn source_vertices(&self) -> usize {
        self.transporter.source().n_vertices()
    }

    fn target_vertices(&self) -> usize {
        self.transporter.target().n_vertices()
    }

    fn transfer(&self, functions: MatRef<'_, f64>) -> Result<Transferred, TransferError> {
        self.transfer_observed(functions, &Silent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ModuleOptions;
    use modlat_deembed::LevenbergMarquardt;
    use modlat_embedding::DiffusionOptions;

    fn modules(normalize: bool) -> (ShapeModule, ShapeModule) {
        let f = |phase: f64| {
            Mat::from_fn(80, 12, move |i, j| {
                ((i as f64) * 0.05 * (1.0 + j as f64 * 0.2) + phase).sin() * (1.0 + j as f64)
            })
        };
        let opts = ModuleOptions {
            normalize,
            embedding: DiffusionOptions { k: 4, ..Default::default() },
            ..Default::default()
        };
        let (a, _) = ShapeModule::build("a", "s", vec![], f(0.0).as_ref(), &opts).unwrap();
        let (b, _) = ShapeModule::build("b", "s", vec![], f(0.1).as_ref(), &opts).unwrap();
        (a, b)
    }

    #[test]
    fn raw_and_normalised_inputs_give_the_same_functions_up_to_the_stated_affine_map() {
        let (a, b) = modules(true);
        let t =
            LatentTransfer::new(&a, &b, &TransportOptions::default(), Box::new(LevenbergMarquardt::default())).unwrap();
        // g spans exactly [0, 1]; raw = 3 + 5 g.
        let g = Mat::from_fn(80, 2, |i, j| {
            let x = ((i as f64) * 0.05 * (1.1 + 0.3 * j as f64)).sin();
            (x + 1.0) / 2.0
        });
        let lo: Vec<f64> = (0..2).map(|j| g.col(j).iter().copied().fold(f64::INFINITY, f64::min)).collect();
        let hi: Vec<f64> = (0..2).map(|j| g.col(j).iter().copied().fold(f64::NEG_INFINITY, f64::max)).collect();
        let g = Mat::from_fn(80, 2, |i, j| (g[(i, j)] - lo[j]) / (hi[j] - lo[j]));
        let raw = Mat::from_fn(80, 2, |i, j| 3.0 + 5.0 * g[(i, j)]);
        let (on_g, on_raw) = (t.transfer(g.as_ref()).unwrap(), t.transfer(raw.as_ref()).unwrap());
        assert_eq!(on_raw.range, ValueRange::MappedBackToInput);
        for j in 0..2 {
            for i in 0..80 {
                let want = 3.0 + 5.0 * on_g.values[(i, j)];
                assert!((on_raw.values[(i, j)] - want).abs() < 1e-9, "({i}, {j}): {} vs {want}", on_raw.values[(i, j)]);
            }
        }
        // The transported values are not the input's values copied over: the
        // target differs from the source, so the functions must differ too.
        assert!((0..80).any(|i| (on_g.values[(i, 0)] - g[(i, 0)]).abs() > 1e-3));
    }

    #[test]
    fn a_constant_function_is_carried_as_the_same_constant() {
        let (a, b) = modules(true);
        let t =
            LatentTransfer::new(&a, &b, &TransportOptions::default(), Box::new(LevenbergMarquardt::default())).unwrap();
        let c = Mat::from_fn(80, 1, |_, _| 2.5);
        let out = t.transfer(c.as_ref()).unwrap();
        assert!(out.values.col(0).iter().all(|&v| v == 2.5));
        assert_eq!(out.reports[0].termination, "constant");
    }

    #[test]
    fn without_normalisation_the_values_are_transported_as_given() {
        let (a, b) = modules(false);
        let t =
            LatentTransfer::new(&a, &b, &TransportOptions::default(), Box::new(LevenbergMarquardt::default())).unwrap();
        let f = Mat::from_fn(80, 1, |i, _| ((i as f64) * 0.05 * 1.3).sin() * 1.5);
        let out = t.transfer(f.as_ref()).unwrap();
        assert_eq!(out.range, ValueRange::AsInput);
        let direct = t.transporter().transport_batch(f.as_ref(), &LevenbergMarquardt::default()).unwrap().0;
        assert!((0..80).all(|i| (out.values[(i, 0)] - direct[(i, 0)]).abs() < 1e-12));
    }

    #[test]
    fn wrong_rows_and_nan_are_refused_by_the_seam() {
        let (a, b) = modules(true);
        let t =
            LatentTransfer::new(&a, &b, &TransportOptions::default(), Box::new(LevenbergMarquardt::default())).unwrap();
        assert!(matches!(t.transfer(Mat::<f64>::zeros(79, 1).as_ref()), Err(TransferError::ShapeMismatch { .. })));
        let nan = Mat::from_fn(80, 1, |i, _| if i == 7 { f64::NAN } else { i as f64 });
        assert!(matches!(t.transfer(nan.as_ref()), Err(TransferError::NonFinite { row: 7, column: 0 })));
    }
}
