//! Our method (modular latent spaces) as the experiments call it: one shape
//! module per shape from its training descriptors (any embedding), transport
//! of test descriptors through the latent space, SE and CE.

use std::time::Instant;

use anyhow::{Context, Result};
use faer::{Mat, MatRef};
use modlat_deembed::{Deembedder, Lbfgs, LevenbergMarquardt, SolverOptions, StartRule};
use modlat_embedding::{
    Bandwidth, DiffusionEmbedding, DiffusionOptions, Embedding, LleEmbedding, LleOptions, MdsEmbedding, MdsOptions,
    PcaEmbedding, PcaOptions,
};
use modlat_latent::{
    BuildReport, LatentError, ModuleOptions, ShapeModule, TransportMode, TransportOptions, Transporter,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::common::{Shape, columns, mean, mean_relative_error, relative_errors, rows};

/// Which embedding a module uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EmbeddingKind {
    /// The paper's diffusion embedding.
    #[default]
    Diffusion,
    /// PCA baseline.
    Pca,
    /// Classical MDS baseline.
    Mds,
    /// LLE baseline.
    Lle,
}

impl EmbeddingKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            EmbeddingKind::Diffusion => "diffusion",
            EmbeddingKind::Pca => "pca",
            EmbeddingKind::Mds => "mds",
            EmbeddingKind::Lle => "lle",
        }
    }
}

/// Which de-embedding solver the experiments use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// argmin's L-BFGS: the CLI's default (`modlat eval-transfer`).
    #[default]
    Lbfgs,
    /// Levenberg–Marquardt on faer.
    Lm,
}

/// Options of our method in the experiment configs.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct MethodConfig {
    /// Skip our method entirely (functional-map rows only).
    pub skip: bool,
    /// Embedding kind.
    pub embedding: EmbeddingKind,
    /// Dictionary rank cap r (paper: 60).
    pub max_rank: usize,
    /// Diffusion bandwidth neighbours k.
    pub neighbors: usize,
    /// Diffusion bandwidth rule.
    pub bandwidth: Bandwidth,
    /// PCA options.
    pub pca: PcaOptions,
    /// MDS options.
    pub mds: MdsOptions,
    /// LLE options.
    pub lle: LleOptions,
    /// Use the §3.6 efficient transport.
    pub efficient: bool,
    /// De-embedding solver (default L-BFGS, as the CLI).
    pub solver: SolverKind,
    /// Min-max normalise the training descriptors (default; off for pixel frames).
    pub normalize: bool,
}

impl Default for MethodConfig {
    fn default() -> Self {
        Self {
            skip: false,
            embedding: EmbeddingKind::Diffusion,
            max_rank: 60,
            neighbors: modlat_embedding::DEFAULT_K,
            bandwidth: Bandwidth::LocalScaling,
            pca: PcaOptions::default(),
            mds: MdsOptions::default(),
            lle: LleOptions::default(),
            efficient: false,
            solver: SolverKind::Lbfgs,
            normalize: true,
        }
    }
}

impl MethodConfig {
    /// The module options (dictionary rank, diffusion bandwidth).
    pub fn module_options(&self) -> ModuleOptions {
        let mut o = ModuleOptions { normalize: self.normalize, ..ModuleOptions::default() };
        o.dictionary.max_rank = self.max_rank;
        o.embedding = DiffusionOptions { bandwidth: self.bandwidth, k: self.neighbors, ..o.embedding };
        o
    }

    /// The same config with another embedding.
    pub fn with_embedding(&self, kind: EmbeddingKind) -> Self {
        Self { embedding: kind, ..self.clone() }
    }

    /// The de-embedding solver. The barycentre start of `modlat-deembed` weighs atoms by
    /// the entries of `z`, which only makes sense when D = N (diffusion); the
    /// baselines (D ≠ N) start from the nearest atom.
    pub fn solver(&self) -> Box<dyn Deembedder> {
        let start = match self.embedding {
            EmbeddingKind::Diffusion => SolverOptions::default().start,
            _ => StartRule::NearestAtom,
        };
        let options = SolverOptions { start, ..SolverOptions::default() };
        match self.solver {
            SolverKind::Lbfgs => Box::new(Lbfgs { options, ..Lbfgs::default() }),
            SolverKind::Lm => Box::new(LevenbergMarquardt { options }),
        }
    }

    /// Transport options.
    pub fn transport_options(&self) -> TransportOptions {
        TransportOptions {
            mode: if self.efficient { TransportMode::Efficient } else { TransportMode::Plain },
            ..TransportOptions::default()
        }
    }
}

/// Builds the module of one shape from training descriptors (|V| × N).
pub fn build_module(
    config: &MethodConfig,
    name: &str,
    spec: &str,
    train: MatRef<'_, f64>,
) -> Result<(ShapeModule, BuildReport)> {
    let options = config.module_options();
    let kind = config.embedding;
    let (n_atoms, k) = (train.ncols(), config.neighbors);
    let diffusion = DiffusionOptions { k: k.min(n_atoms.saturating_sub(1)).max(1), ..options.embedding };
    let (pca, mds, lle) = (config.pca, config.mds, config.lle);
    let fit = move |atoms: MatRef<'_, f64>| -> Result<Box<dyn Embedding>, LatentError> {
        Ok(match kind {
            EmbeddingKind::Diffusion => Box::new(DiffusionEmbedding::fit(atoms, &diffusion)?),
            EmbeddingKind::Pca => Box::new(PcaEmbedding::fit(atoms, &pca)?),
            EmbeddingKind::Mds => Box::new(MdsEmbedding::fit(atoms, &mds)?),
            EmbeddingKind::Lle => Box::new(LleEmbedding::fit(atoms, &lle)?),
        })
    };
    ShapeModule::build_with(name, spec, Vec::new(), train, &options, &fit)
        .with_context(|| format!("building the {} module of {name}", kind.name()))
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
    /// Evaluation rows on the source (all vertices or landmarks).
    pub src_idx: &'a [usize],
    /// Evaluation rows on the target.
    pub tgt_idx: &'a [usize],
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
    config: &MethodConfig,
    inputs: &MethodInputs<'_>,
    train: &[usize],
    test: &[usize],
) -> Result<MethodErrors> {
    let (test_f, want) = (columns(inputs.f, test), columns(inputs.ft, test));
    method_errors_on(config, inputs, train, test_f.as_ref(), want.as_ref())
}

/// Trains on columns `train`; transports `test_f` (|V| × m) and compares with
/// `want` (|Ṽ| × m) at the evaluation rows.
pub fn method_errors_on(
    config: &MethodConfig,
    inputs: &MethodInputs<'_>,
    train: &[usize],
    test_f: MatRef<'_, f64>,
    want: MatRef<'_, f64>,
) -> Result<MethodErrors> {
    let spec = format!("{} train columns", train.len());
    let t0 = Instant::now();
    let (ftrain, fttrain) = (columns(inputs.f, train), columns(inputs.ft, train));
    let (a, b) = rayon::join(
        || build_module(config, &inputs.src.name, &spec, ftrain.as_ref()),
        || build_module(config, &inputs.tgt.name, &spec, fttrain.as_ref()),
    );
    let ((src, src_report), (tgt, tgt_report)) = (a?, b?);
    let t1 = Instant::now();
    let solver = config.solver();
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
    let se_columns = relative_errors(back.as_ref(), test_f.as_ref(), test_f.as_ref())?;
    let se = mean(&se_columns);
    let dict = src.dictionary();
    let projected =
        cols.iter().map(|f| -> Result<Vec<f64>> { Ok(dict.decode(&dict.encode(f)?)?) }).collect::<Result<Vec<_>>>()?;
    let projected = Mat::from_fn(test_f.nrows(), test_f.ncols(), |i, j| projected[j][i]);
    let dictionary_loss = mean_relative_error(projected.as_ref(), test_f.as_ref(), test_f.as_ref())?;
    // Cross-error through the latent space.
    let transporter = Transporter::new(&src, &tgt, &config.transport_options())?;
    let (moved, reports) = transporter.transport_batch(test_f.as_ref(), solver.as_ref())?;
    let got = rows(moved.as_ref(), inputs.tgt_idx);
    let want = rows(want, inputs.tgt_idx);
    let reference = rows(test_f.as_ref(), inputs.src_idx);
    let ce_columns = relative_errors(got.as_ref(), want.as_ref(), reference.as_ref())?;
    let ce = mean(&ce_columns);
    Ok(MethodErrors {
        se,
        ce,
        dictionary_loss,
        rank: src_report.rank,
        cond: [src_report.cond, tgt_report.cond],
        dropped: transporter.dropped().len(),
        max_residual: reports.iter().map(|r| r.residual).fold(0.0, f64::max),
        seconds: [(t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64()],
        se_columns,
        ce_columns,
    })
}
