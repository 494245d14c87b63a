//! Our method (modular latent spaces) as the experiments call it: the
//! façade's checked [`Method`] (one shape module per shape from its training
//! descriptors, any embedding), the latent [`modlat::Transfer`] of test
//! functions scored by [`modlat_eval::transfer_errors`], and SE.

use std::time::Instant;

use anyhow::{Context, Result};
use faer::{Mat, MatRef};
use modlat::{EmbeddingKind, Method, MethodConfig};
use modlat_eval::{Correspondence, column_errors_percent, transfer_errors};
use modlat_latent::{BuildReport, ShapeModule};
use rayon::prelude::*;
use serde::Serialize;

use crate::common::{Shape, columns, mean};

/// Checks a config's method table once.
pub fn check(config: &MethodConfig) -> Result<Method> {
    config.check().context("the method options of the config")
}

/// The same method table with another embedding.
pub fn with_embedding(config: &MethodConfig, kind: EmbeddingKind) -> MethodConfig {
    let mut c = config.clone();
    c.module.embedding = kind;
    c
}

/// Builds the module of one shape from training descriptors (|V| × N).
pub fn build_module(
    method: &Method,
    name: &str,
    spec: &str,
    train: MatRef<'_, f64>,
) -> Result<(ShapeModule, BuildReport)> {
    method
        .module
        .build(name, spec, Vec::new(), train)
        .with_context(|| format!("building the {} module of {name}", method.module.embedding().name()))
}

/// What our method needs from a pair.
pub struct MethodInputs<'a> {
    /// Source shape.
    pub src: &'a Shape,
    /// Target shape.
    pub tgt: &'a Shape,
    /// Normalised source descriptors (|V| × n).
    pub f: MatRef<'a, f64>,
    /// Normalised target descriptors (|Ṽ| × n).
    pub ft: MatRef<'a, f64>,
    /// The ground truth: the vertex pairs CE is evaluated on (all vertices or landmarks).
    pub map: &'a Correspondence,
}

/// Self- and cross-error (in %) of one protocol, with diagnostics.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MethodErrors {
    /// Self-error: `d∘e` on the source, over all source vertices.
    pub se: f64,
    /// Cross-error: source → latent → target, at the evaluation rows.
    pub ce: f64,
    /// Dictionary loss `‖f − U_r U_rᵀ f‖ / ‖f‖` of the test descriptors on the source (%): a floor of SE.
    pub dictionary_loss: f64,
    /// Dictionary rank of the source module.
    pub rank: usize,
    /// cond(E) of the source and target modules.
    pub cond: [f64; 2],
    /// Training descriptors dropped by rank completion.
    pub dropped: usize,
    /// Largest de-embedding residual among the transported functions.
    pub max_residual: f64,
    /// Seconds: module builds, transport.
    pub seconds: [f64; 2],
    /// SE of every test column.
    pub se_columns: Vec<f64>,
    /// CE of every test column.
    pub ce_columns: Vec<f64>,
}

/// Trains on columns `train`, tests on `test`.
pub fn method_errors(
    method: &Method,
    inputs: &MethodInputs<'_>,
    train: &[usize],
    test: &[usize],
) -> Result<MethodErrors> {
    let (test_f, want) = (columns(inputs.f, test), columns(inputs.ft, test));
    method_errors_on(method, inputs, train, test_f.as_ref(), want.as_ref())
}

/// Trains on columns `train`; transports `test_f` (|V| × m) and compares with
/// `want` (|Ṽ| × m) on the pairs of the ground truth.
pub fn method_errors_on(
    method: &Method,
    inputs: &MethodInputs<'_>,
    train: &[usize],
    test_f: MatRef<'_, f64>,
    want: MatRef<'_, f64>,
) -> Result<MethodErrors> {
    let spec = format!("{} train columns", train.len());
    let t0 = Instant::now();
    let (ftrain, fttrain) = (columns(inputs.f, train), columns(inputs.ft, train));
    let (a, b) = rayon::join(
        || build_module(method, inputs.src.name(), &spec, ftrain.as_ref()),
        || build_module(method, inputs.tgt.name(), &spec, fttrain.as_ref()),
    );
    let ((src, src_report), (tgt, tgt_report)) = (a?, b?);
    let t1 = Instant::now();
    let solver = method.solve.solver();
    let test_f = test_f.to_owned();
    // Self-error: d(e(f)) on the source.
    let cols: Vec<Vec<f64>> = (0..test_f.ncols()).map(|j| test_f.col(j).iter().copied().collect()).collect();
    let back: Vec<Vec<f64>> = cols
        .par_iter()
        .map(|f| -> Result<Vec<f64>> {
            let z = src.embed(f)?;
            Ok(src.deembed_decode(&z, solver.as_ref())?.0)
        })
        .collect::<Result<_>>()?;
    let back = Mat::from_fn(test_f.nrows(), test_f.ncols(), |i, j| back[j][i]);
    let se_columns = column_errors_percent(back.as_ref(), test_f.as_ref(), test_f.as_ref())?;
    let se = mean(&se_columns);
    let dict = src.dictionary();
    let projected =
        cols.iter().map(|f| -> Result<Vec<f64>> { Ok(dict.decode(&dict.encode(f)?)?) }).collect::<Result<Vec<_>>>()?;
    let projected = Mat::from_fn(test_f.nrows(), test_f.ncols(), |i, j| projected[j][i]);
    let dictionary_loss = mean(&column_errors_percent(projected.as_ref(), test_f.as_ref(), test_f.as_ref())?);
    // Cross-error through the latent space, behind the transfer seam.
    let latent = modlat::transfer(&src, &tgt, method)?;
    let moved = transfer_errors(&latent, test_f.as_ref(), want, inputs.map)?;
    let ce_columns = moved.errors;
    let ce = mean(&ce_columns);
    Ok(MethodErrors {
        se,
        ce,
        dictionary_loss,
        rank: src_report.rank,
        cond: [src_report.cond, tgt_report.cond],
        dropped: latent.transporter().dropped().len(),
        max_residual: moved.transferred.reports.iter().filter_map(|r| r.residual).fold(0.0, f64::max),
        seconds: [(t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64()],
        se_columns,
        ce_columns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_option_in_a_config_is_an_error_listing_the_choices() {
        let e = toml::from_str::<MethodConfig>("module = { embedding = \"diffusoin\" }").unwrap_err().to_string();
        assert!(["diffusion", "pca", "mds", "lle"].iter().all(|c| e.contains(c)), "{e}");
        let e = toml::from_str::<MethodConfig>("solve = { solver = \"bfgs\" }").unwrap_err().to_string();
        assert!(e.contains("lbfgs") && e.contains("lm"), "{e}");
        // The old flat keys are gone: a config still using them fails.
        assert!(toml::from_str::<MethodConfig>("max_rank = 60").is_err());
    }

    #[test]
    fn with_embedding_changes_only_the_embedding_and_baselines_start_at_an_atom() {
        let base: MethodConfig = toml::from_str("module = { max_rank = 12 }").unwrap();
        let pca = with_embedding(&base, EmbeddingKind::Pca);
        assert_eq!((pca.module.embedding, pca.module.max_rank), (EmbeddingKind::Pca, 12));
        let m = check(&pca).unwrap();
        assert_eq!(m.solve.options().start, modlat_deembed::StartRule::NearestAtom);
        assert_eq!(check(&base).unwrap().solve.options().start, modlat_deembed::SolverOptions::default().start);
    }
}
