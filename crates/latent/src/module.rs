//! [`ShapeModule`]: everything one shape needs for transport, built from that
//! shape's training descriptors alone.

use std::time::Instant;

use faer::MatRef;
use modlat_deembed::{Deembedder, Deembedding, deembed};
use modlat_dictionary::{Dictionary, DictionaryOptions, min_max_normalize};
use modlat_embedding::{DiffusionEmbedding, DiffusionOptions, Embedding};

use crate::LatentError;
use crate::cache::TransportCache;
use crate::operator::{LatentOperator, matvec};

/// A function fitting an embedding on reduced training coordinates (r × N).
pub type EmbeddingFit<'a> = dyn Fn(MatRef<'_, f64>) -> Result<Box<dyn Embedding>, LatentError> + 'a;

/// Options of [`ShapeModule::build`]; stored in the module file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModuleOptions {
    /// Min-max normalise every training descriptor to [0, 1] first (paper §4). Default `true`.
    pub normalize: bool,
    /// Dictionary rank and cut-off.
    pub dictionary: DictionaryOptions,
    /// Diffusion-embedding bandwidth rule and k.
    pub embedding: DiffusionOptions,
    /// Relative cut-off of `E⁺` and `A⁺` (`None`: `max(D, N) · ε`, MATLAB's `pinv` default).
    pub pinv_rel_cutoff: Option<f64>,
}

impl Default for ModuleOptions {
    fn default() -> Self {
        Self {
            normalize: true,
            dictionary: DictionaryOptions::default(),
            embedding: DiffusionOptions::default(),
            pinv_rel_cutoff: None,
        }
    }
}

/// Seconds per phase of a module build.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct BuildTimings {
    /// Min-max normalisation.
    pub normalize: f64,
    /// Dictionary SVD and encoding.
    pub dictionary: f64,
    /// Embedding fit (bandwidths and E).
    pub embedding: f64,
    /// Factorising E (E⁺, A⁺).
    pub factorize: f64,
}

/// What [`ShapeModule::build`] found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BuildReport {
    /// |V|.
    pub n_vertices: usize,
    /// N.
    pub n_descriptors: usize,
    /// Dictionary rank r.
    pub rank: usize,
    /// Numerical rank of the training matrix under the cut-off.
    pub numerical_rank: usize,
    /// Largest relative projection loss of a training descriptor.
    pub max_projection_loss: f64,
    /// Mean relative projection loss.
    pub mean_projection_loss: f64,
    /// cond(E).
    pub cond: f64,
    /// Rank of E under the pseudo-inverse cut-off.
    pub embedding_rank: usize,
    /// Seconds per phase.
    pub timings: BuildTimings,
}

/// One shape's internal components (paper §3.1): dictionary `U_r`, the
/// embedding fitted on its reduced training coordinates, `E` factorised
/// (`E⁺`, cond, the §3.6 form). Depends on no other shape.
#[derive(Debug)]
pub struct ShapeModule {
    pub(crate) name: String,
    pub(crate) spec: String,
    pub(crate) columns: Vec<String>,
    pub(crate) options: ModuleOptions,
    pub(crate) dictionary: Dictionary,
    pub(crate) projection_loss: Vec<f64>,
    pub(crate) embedding: Box<dyn Embedding>,
    pub(crate) operator: LatentOperator,
    /// Factorisations of the efficient transport, once per module (not stored in the file).
    pub(crate) cache: TransportCache,
}

impl ShapeModule {
    /// Builds a module from `descriptors` (|V| × N, rows are vertices, one
    /// column per training descriptor) with the diffusion embedding.
    ///
    /// `spec` names the descriptor set (e.g. a resolved `hks:50,wks:50,curv:50`);
    /// transport only runs between modules of equal spec. `columns` names the
    /// N descriptors (may be empty).
    pub fn build(
        name: &str,
        spec: &str,
        columns: Vec<String>,
        descriptors: MatRef<'_, f64>,
        options: &ModuleOptions,
    ) -> Result<(Self, BuildReport), LatentError> {
        let diffusion = options.embedding;
        Self::build_with(name, spec, columns, descriptors, options, &move |atoms: MatRef<'_, f64>| {
            Ok(Box::new(DiffusionEmbedding::fit(atoms, &diffusion)?) as Box<dyn Embedding>)
        })
    }

    /// [`ShapeModule::build`] with any embedding: `fit` receives the reduced
    /// training coordinates (r × N) and returns the fitted embedding.
    pub fn build_with(
        name: &str,
        spec: &str,
        columns: Vec<String>,
        descriptors: MatRef<'_, f64>,
        options: &ModuleOptions,
        fit: &EmbeddingFit<'_>,
    ) -> Result<(Self, BuildReport), LatentError> {
        if !columns.is_empty() && columns.len() != descriptors.ncols() {
            return Err(LatentError::ShapeMismatch {
                what: "descriptor names".into(),
                expected: descriptors.ncols(),
                found: columns.len(),
            });
        }
        let t0 = Instant::now();
        let normalized;
        let f = if options.normalize {
            normalized = min_max_normalize(descriptors)?;
            normalized.as_ref()
        } else {
            descriptors
        };
        let t1 = Instant::now();
        let (dictionary, coords, dict_report) = Dictionary::fit(f, &options.dictionary)?;
        let t2 = Instant::now();
        let embedding = fit(coords.as_ref())?;
        if embedding.n_atoms() != descriptors.ncols() || embedding.coord_dim() != dictionary.rank() {
            return Err(LatentError::ShapeMismatch {
                what: "fitted embedding atoms x coordinate dimension".into(),
                expected: descriptors.ncols() * dictionary.rank(),
                found: embedding.n_atoms() * embedding.coord_dim(),
            });
        }
        let t3 = Instant::now();
        let operator = LatentOperator::new(embedding.matrix(), options.pinv_rel_cutoff)?;
        let cache = TransportCache::new(&operator, embedding.matrix())?;
        let t4 = Instant::now();
        let n = descriptors.ncols();
        let report = BuildReport {
            n_vertices: descriptors.nrows(),
            n_descriptors: n,
            rank: dictionary.rank(),
            numerical_rank: dict_report.numerical_rank,
            max_projection_loss: dict_report.max_loss(),
            mean_projection_loss: dict_report.projection_loss.iter().sum::<f64>() / n as f64,
            cond: operator.cond(),
            embedding_rank: operator.rank(),
            timings: BuildTimings {
                normalize: (t1 - t0).as_secs_f64(),
                dictionary: (t2 - t1).as_secs_f64(),
                embedding: (t3 - t2).as_secs_f64(),
                factorize: (t4 - t3).as_secs_f64(),
            },
        };
        let module = Self {
            name: name.to_string(),
            spec: spec.to_string(),
            columns,
            options: *options,
            dictionary,
            projection_loss: dict_report.projection_loss,
            embedding,
            operator,
            cache,
        };
        Ok((module, report))
    }

    /// Name of the shape.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The descriptor spec the module was built from.
    pub fn spec(&self) -> &str {
        &self.spec
    }

    /// Names of the N training descriptors (may be empty).
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Build options.
    pub fn options(&self) -> &ModuleOptions {
        &self.options
    }

    /// |V|.
    pub fn n_vertices(&self) -> usize {
        self.dictionary.n_vertices()
    }

    /// N, the number of training descriptors.
    pub fn n_descriptors(&self) -> usize {
        self.embedding.n_atoms()
    }

    /// The dictionary.
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// Relative projection loss of every training descriptor.
    pub fn projection_loss(&self) -> &[f64] {
        &self.projection_loss
    }

    /// The embedding.
    pub fn embedding(&self) -> &dyn Embedding {
        self.embedding.as_ref()
    }

    /// The factorised embedding matrix.
    pub fn operator(&self) -> &LatentOperator {
        &self.operator
    }

    /// The module's own independent training descriptors (rank completion
    /// of `E` alone), ascending: what the efficient transport keeps of it.
    pub fn independent_descriptors(&self) -> &[usize] {
        &self.cache.independent
    }

    /// `e(U_rᵀ f)` for a function `f` (length |V|), length D.
    pub fn embed(&self, f: &[f64]) -> Result<Vec<f64>, LatentError> {
        let c = self.dictionary.encode(f)?;
        Ok(self.embedding.embed(&c)?)
    }

    /// `L(f) = E⁺ e(f)` (length N): the latent coordinates (paper eq. 6).
    pub fn latent(&self, f: &[f64]) -> Result<Vec<f64>, LatentError> {
        Ok(matvec(self.operator.pinv(), &self.embed(f)?))
    }

    /// The §3.6 look-up embedding `A⁺ e(f)` (length N).
    pub fn lookup(&self, f: &[f64]) -> Result<Vec<f64>, LatentError> {
        Ok(matvec(self.operator.a_pinv(), &self.embed(f)?))
    }

    /// `d(z)` then decode: the function whose embedding is nearest `z`.
    pub fn deembed_decode(&self, z: &[f64], solver: &dyn Deembedder) -> Result<(Vec<f64>, Deembedding), LatentError> {
        let d = deembed(self.embedding.as_ref(), solver, z)?;
        Ok((self.dictionary.decode(&d.coords)?, d))
    }
}
