//! The typed method configuration: plain option groups (serde for TOML/JSON
//! configs, clap for the command line) checked once into a [`Method`].
//!
//! Three groups, so that every front end takes only what it uses:
//! [`ModuleConfig`] (what a module build needs), [`SolveConfig`] (the
//! de-embedding solver of a transport) and [`TransportConfig`] (plain or
//! efficient formula). [`MethodConfig`] holds all three. Enumerated options
//! are enums: a misspelt value is an error listing the choices.

use std::fmt;
use std::str::FromStr;

use faer::MatRef;
use modlat_deembed::{Deembedder, Lbfgs, LevenbergMarquardt, SolverOptions, StartRule};
use modlat_dictionary::{DictionaryOptions, SvdMethod};
use modlat_embedding::{
    Bandwidth, DiffusionEmbedding, DiffusionOptions, Embedding, LleEmbedding, LleOptions, MdsEmbedding, MdsOptions,
    PcaEmbedding, PcaOptions,
};
use modlat_latent::{BuildReport, LatentError, ModuleOptions, ShapeModule, TransportMode, TransportOptions};
use serde::{Deserialize, Serialize};

use crate::Error;

/// Which embedding of descriptor space a module uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum EmbeddingKind {
    /// The paper's diffusion embedding (§3.2).
    #[default]
    Diffusion,
    /// PCA baseline (Fig 2).
    Pca,
    /// Classical MDS baseline (Fig 2).
    Mds,
    /// LLE baseline (Fig 2).
    Lle,
}

impl EmbeddingKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Diffusion => "diffusion",
            Self::Pca => "pca",
            Self::Mds => "mds",
            Self::Lle => "lle",
        }
    }
}

/// The diffusion kernel's bandwidth rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum BandwidthKind {
    /// Local scaling, as the authors' code (the default).
    #[default]
    Local,
    /// One global ε, as the paper's text (§3.2).
    Global,
}

/// How the dictionary SVD is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SvdKind {
    /// Through the N × N Gram matrix (fast; cut-off ≥ 1e-7).
    #[default]
    Gram,
    /// Thin SVD of the |V| × N matrix itself.
    Direct,
}

/// The de-embedding solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// argmin's L-BFGS on the fused residual gradient (the analogue of the
    /// paper's `fminunc`; the default).
    #[default]
    Lbfgs,
    /// Levenberg–Marquardt with the analytic Jacobian.
    Lm,
}

/// Where a de-embedding starts: `atom`, `atom+bary` (the default) or `multi:N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum StartKind {
    /// The atom whose embedding column is nearest to z.
    Atom,
    /// The nearest atom, then the z-weighted barycentre; the better solution wins.
    #[default]
    AtomBary,
    /// The N nearest atoms and the barycentre.
    Multi(usize),
}

impl fmt::Display for StartKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Atom => f.write_str("atom"),
            Self::AtomBary => f.write_str("atom+bary"),
            Self::Multi(n) => write!(f, "multi:{n}"),
        }
    }
}

impl FromStr for StartKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "atom" => Ok(Self::Atom),
            "atom+bary" => Ok(Self::AtomBary),
            multi if multi.starts_with("multi:") => match multi[6..].parse::<usize>() {
                Ok(n) if n >= 1 => Ok(Self::Multi(n)),
                _ => Err(format!("'{s}': multi:N needs a whole number N ≥ 1")),
            },
            other => Err(format!("unknown start '{other}' (choices: atom, atom+bary, multi:N)")),
        }
    }
}

impl TryFrom<String> for StartKind {
    type Error = String;

    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<StartKind> for String {
    fn from(s: StartKind) -> Self {
        s.to_string()
    }
}

/// How a shape's operators are built: which Laplacian its spectrum (and so every spectral
/// descriptor) is computed on. The robust one (Sharp & Crane 2020) also takes point clouds, given
/// as a mesh file without faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields)]
pub struct ShapeConfig {
    /// Laplacian: `cotan` (the mesh as given) or `robust` (tufted cover, intrinsic Delaunay; for
    /// non-manifold meshes and for point clouds given as a vertex-only OFF/OBJ/PLY).
    #[cfg_attr(feature = "cli", arg(long, default_value = "cotan"))]
    pub laplacian: modlat_laplace::LaplacianKind,
}

/// What a module build needs: embedding, bandwidth, dictionary rank and cut-off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields)]
pub struct ModuleConfig {
    /// Embedding of descriptor space.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = EmbeddingKind::Diffusion))]
    pub embedding: EmbeddingKind,
    /// Neighbour count k of the bandwidth rule (the paper gives none).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = modlat_embedding::DEFAULT_K))]
    pub neighbors: usize,
    /// Bandwidth rule of the diffusion kernel.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = BandwidthKind::Local))]
    pub bandwidth: BandwidthKind,
    /// Upper bound on the dictionary rank r (paper: 60).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 60))]
    pub max_rank: usize,
    /// Relative singular-value cut-off of the dictionary.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1e-6))]
    pub rel_cutoff: f64,
    /// How the dictionary SVD is computed.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = SvdKind::Gram))]
    pub svd: SvdKind,
    /// Min-max normalise every training descriptor first (paper §4; the
    /// default). Off for domains where a constant column is meaningful, such
    /// as blank video frames (configs only).
    #[cfg_attr(feature = "cli", arg(skip = true))]
    pub normalize: bool,
    /// Clip every training descriptor to its [q, 1 − q] quantiles before the
    /// normalisation (Table 2 uses 0.01); 0 = off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub clip_quantile: f64,
    /// PCA baseline options (configs only).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub pca: PcaOptions,
    /// MDS baseline options (configs only).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub mds: MdsOptions,
    /// LLE baseline options (configs only).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub lle: LleOptions,
}

impl Default for ModuleConfig {
    fn default() -> Self {
        Self {
            embedding: EmbeddingKind::Diffusion,
            neighbors: modlat_embedding::DEFAULT_K,
            bandwidth: BandwidthKind::Local,
            max_rank: 60,
            rel_cutoff: 1e-6,
            svd: SvdKind::Gram,
            normalize: true,
            clip_quantile: 0.0,
            pca: PcaOptions::default(),
            mds: MdsOptions::default(),
            lle: LleOptions::default(),
        }
    }
}

/// The de-embedding solver of a transport and its stopping rules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields)]
pub struct SolveConfig {
    /// De-embedding solver.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = SolverKind::Lbfgs))]
    pub solver: SolverKind,
    /// Where a de-embedding starts: atom, atom+bary or multi:N.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = StartKind::AtomBary))]
    pub start: StartKind,
    /// Proximal weight of the de-embedding (docs/method.md §9); 0 = off.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = modlat_deembed::DEFAULT_PROXIMAL))]
    pub proximal: f64,
    /// Relative step tolerance.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SolverOptions::default().xtol))]
    pub xtol: f64,
    /// Relative cost-decrease tolerance.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SolverOptions::default().ftol))]
    pub ftol: f64,
    /// Iteration limit of one solve.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = SolverOptions::default().max_iters))]
    pub max_iters: usize,
    /// How far from the atoms a solution may lie, in widest-bandwidth units
    /// (farther solutions are discarded); 0 = no limit.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = modlat_deembed::DEFAULT_REACH))]
    pub reach: f64,
}

impl Default for SolveConfig {
    fn default() -> Self {
        let s = SolverOptions::default();
        Self {
            solver: SolverKind::Lbfgs,
            start: StartKind::AtomBary,
            proximal: modlat_deembed::DEFAULT_PROXIMAL,
            xtol: s.xtol,
            ftol: s.ftol,
            max_iters: s.max_iters,
            reach: modlat_deembed::DEFAULT_REACH,
        }
    }
}

/// Which transport formula.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields)]
pub struct TransportConfig {
    /// Use the §3.6 efficient (diagonal) transport.
    #[cfg_attr(feature = "cli", arg(long))]
    pub efficient: bool,
}

/// Every option of the method: module build, solver, transport.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MethodConfig {
    /// Module build options.
    pub module: ModuleConfig,
    /// De-embedding solver.
    pub solve: SolveConfig,
    /// Transport formula.
    pub transport: TransportConfig,
}

fn invalid(field: &str, why: impl Into<String>) -> Error {
    Error::Config { field: field.to_string(), why: why.into() }
}

fn positive(field: &str, v: f64) -> Result<(), Error> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(invalid(field, format!("must be a positive number, got {v}"))) }
}

impl ModuleConfig {
    /// Checks every value once.
    pub fn check(&self) -> Result<CheckedModule, Error> {
        if self.neighbors == 0 {
            return Err(invalid("neighbors", "must be at least 1"));
        }
        if self.max_rank == 0 {
            return Err(invalid("max_rank", "must be at least 1"));
        }
        if !(self.rel_cutoff.is_finite() && self.rel_cutoff > 0.0 && self.rel_cutoff < 1.0) {
            return Err(invalid("rel_cutoff", format!("must lie in (0, 1), got {}", self.rel_cutoff)));
        }
        if self.svd == SvdKind::Gram && self.rel_cutoff < modlat_dictionary::MIN_GRAM_CUTOFF {
            return Err(invalid(
                "rel_cutoff",
                format!(
                    "{} is below {:e}, which the gram SVD cannot resolve: use svd = direct",
                    self.rel_cutoff,
                    modlat_dictionary::MIN_GRAM_CUTOFF
                ),
            ));
        }
        if !(0.0..0.5).contains(&self.clip_quantile) {
            return Err(invalid("clip_quantile", format!("must lie in [0, 0.5), got {}", self.clip_quantile)));
        }
        let options = ModuleOptions {
            normalize: self.normalize,
            dictionary: DictionaryOptions {
                max_rank: self.max_rank,
                rel_cutoff: self.rel_cutoff,
                method: match self.svd {
                    SvdKind::Gram => SvdMethod::Gram,
                    SvdKind::Direct => SvdMethod::Direct,
                },
                ..Default::default()
            },
            embedding: DiffusionOptions {
                bandwidth: match self.bandwidth {
                    BandwidthKind::Local => Bandwidth::LocalScaling,
                    BandwidthKind::Global => Bandwidth::Global,
                },
                k: self.neighbors,
                ..Default::default()
            },
            ..Default::default()
        };
        Ok(CheckedModule {
            options,
            embedding: self.embedding,
            clip_quantile: self.clip_quantile,
            pca: self.pca,
            mds: self.mds,
            lle: self.lle,
        })
    }
}

impl SolveConfig {
    /// Checks every value once.
    pub fn check(&self) -> Result<CheckedSolve, Error> {
        positive("xtol", self.xtol)?;
        positive("ftol", self.ftol)?;
        if self.max_iters == 0 {
            return Err(invalid("max_iters", "must be at least 1"));
        }
        if !(self.proximal.is_finite() && self.proximal >= 0.0) {
            return Err(invalid("proximal", format!("must be ≥ 0 (0 = off), got {}", self.proximal)));
        }
        if !(self.reach.is_finite() && self.reach >= 0.0) {
            return Err(invalid("reach", format!("must be ≥ 0 (0 = no limit), got {}", self.reach)));
        }
        let options = SolverOptions {
            max_iters: self.max_iters,
            xtol: self.xtol,
            ftol: self.ftol,
            proximal: (self.proximal != 0.0).then_some(self.proximal),
            start: match self.start {
                StartKind::Atom => StartRule::NearestAtom,
                StartKind::AtomBary => StartRule::NearestAtomOrBarycentre,
                StartKind::Multi(atoms) => StartRule::MultiStart { atoms },
            },
            reach: (self.reach != 0.0).then_some(self.reach),
            ..SolverOptions::default()
        };
        Ok(CheckedSolve { kind: self.solver, options })
    }
}

impl TransportConfig {
    /// The transport options (nothing to check).
    pub fn options(&self) -> TransportOptions {
        TransportOptions {
            mode: if self.efficient { TransportMode::Efficient } else { TransportMode::Plain },
            ..TransportOptions::default()
        }
    }
}

impl MethodConfig {
    /// Checks every value once into a [`Method`].
    pub fn check(&self) -> Result<Method, Error> {
        let module = self.module.check()?;
        let mut solve = self.solve.check()?;
        // The barycentre start weighs atoms by the entries of z, which only
        // means something when D = N (the diffusion embedding).
        if module.embedding != EmbeddingKind::Diffusion && solve.options.start != StartRule::NearestAtom {
            solve.options.start = StartRule::NearestAtom;
        }
        Ok(Method { module, solve, transport: self.transport.options() })
    }
}

/// Checked module-build options.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedModule {
    options: ModuleOptions,
    embedding: EmbeddingKind,
    clip_quantile: f64,
    pca: PcaOptions,
    mds: MdsOptions,
    lle: LleOptions,
}

impl Default for CheckedModule {
    fn default() -> Self {
        // The defaults are valid by construction.
        let c = ModuleConfig::default();
        Self {
            options: ModuleOptions::default(),
            embedding: c.embedding,
            clip_quantile: c.clip_quantile,
            pca: c.pca,
            mds: c.mds,
            lle: c.lle,
        }
    }
}

impl CheckedModule {
    /// The module options (dictionary, diffusion bandwidth).
    pub fn options(&self) -> &ModuleOptions {
        &self.options
    }

    /// The embedding kind.
    pub fn embedding(&self) -> EmbeddingKind {
        self.embedding
    }

    /// The quantile at which training descriptors are clipped (0: not clipped).
    pub fn clip_quantile(&self) -> f64 {
        self.clip_quantile
    }

    /// Builds a module from training descriptors (|V| × N, raw: the module
    /// clips them at the configured quantiles when asked, min-max normalises
    /// them and records that it did). `spec` is the key transport matches
    /// modules by; `columns` names the N descriptors.
    pub fn build(
        &self,
        name: &str,
        spec: &str,
        columns: Vec<String>,
        descriptors: MatRef<'_, f64>,
    ) -> Result<(ShapeModule, BuildReport), Error> {
        let kind = self.embedding;
        let n_atoms = descriptors.ncols();
        let diffusion = DiffusionOptions {
            k: self.options.embedding.k.min(n_atoms.saturating_sub(1)).max(1),
            ..self.options.embedding
        };
        let (pca, mds, lle) = (self.pca, self.mds, self.lle);
        let fit = move |atoms: MatRef<'_, f64>| -> Result<Box<dyn Embedding>, LatentError> {
            Ok(match kind {
                EmbeddingKind::Diffusion => Box::new(DiffusionEmbedding::fit(atoms, &diffusion)?),
                EmbeddingKind::Pca => Box::new(PcaEmbedding::fit(atoms, &pca)?),
                EmbeddingKind::Mds => Box::new(MdsEmbedding::fit(atoms, &mds)?),
                EmbeddingKind::Lle => Box::new(LleEmbedding::fit(atoms, &lle)?),
            })
        };
        let options = ModuleOptions { embedding: diffusion, ..self.options };
        let clipped;
        let descriptors = if self.clip_quantile > 0.0 {
            clipped = modlat_dictionary::clip_quantiles(descriptors, self.clip_quantile)?;
            clipped.as_ref()
        } else {
            descriptors
        };
        ShapeModule::build_with(name, spec, columns, descriptors, &options, &fit)
            .map_err(|source| Error::Module { shape: name.to_string(), source })
    }
}

/// A checked de-embedding solver choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckedSolve {
    kind: SolverKind,
    options: SolverOptions,
}

impl Default for CheckedSolve {
    fn default() -> Self {
        Self { kind: SolverKind::Lbfgs, options: SolverOptions::default() }
    }
}

impl CheckedSolve {
    /// The solver's options.
    pub fn options(&self) -> &SolverOptions {
        &self.options
    }

    /// The solver kind.
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// The solver.
    pub fn solver(&self) -> Box<dyn Deembedder> {
        match self.kind {
            SolverKind::Lbfgs => Box::new(Lbfgs { options: self.options, ..Lbfgs::default() }),
            SolverKind::Lm => Box::new(LevenbergMarquardt { options: self.options }),
        }
    }
}

/// The whole method, checked: build options, solver, transport formula.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Method {
    /// Module build.
    pub module: CheckedModule,
    /// De-embedding solver.
    pub solve: CheckedSolve,
    /// Transport formula.
    pub transport: TransportOptions,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_enum_value_is_an_error_listing_the_choices() {
        let e = toml::from_str::<MethodConfig>("[solve]\nsolver = \"bfgs\"").unwrap_err().to_string();
        assert!(e.contains("lbfgs") && e.contains("lm"), "{e}");
        let e = toml::from_str::<MethodConfig>("[module]\nsvd = \"qr\"").unwrap_err().to_string();
        assert!(e.contains("gram") && e.contains("direct"), "{e}");
        let e = toml::from_str::<MethodConfig>("[solve]\nstart = \"middle\"").unwrap_err().to_string();
        assert!(e.contains("atom+bary"), "{e}");
    }

    #[test]
    fn an_unknown_field_is_an_error() {
        let e = toml::from_str::<MethodConfig>("[module]\nmax_rnak = 3").unwrap_err().to_string();
        assert!(e.contains("max_rnak"), "{e}");
    }

    #[test]
    fn values_are_checked_once_into_the_component_options() {
        let c: MethodConfig = toml::from_str(
            "[module]\nneighbors = 5\nbandwidth = \"global\"\nmax_rank = 12\n[solve]\nsolver = \"lm\"\nstart = \"multi:3\"\nreach = 0\n[transport]\nefficient = true",
        )
        .unwrap();
        let m = c.check().unwrap();
        assert_eq!(m.module.options().embedding.k, 5);
        assert_eq!(m.module.options().embedding.bandwidth, Bandwidth::Global);
        assert_eq!(m.module.options().dictionary.max_rank, 12);
        assert_eq!(m.solve.kind(), SolverKind::Lm);
        assert_eq!(m.solve.options().start, StartRule::MultiStart { atoms: 3 });
        assert_eq!(m.solve.options().reach, None);
        assert_eq!(m.transport.mode, TransportMode::Efficient);
        for bad in [
            "[module]\nneighbors = 0",
            "[module]\nrel_cutoff = 1e-9",
            "[module]\nclip_quantile = 0.5",
            "[solve]\nxtol = -1",
            "[solve]\nreach = -2",
        ] {
            let c: MethodConfig = toml::from_str(bad).unwrap();
            assert!(matches!(c.check(), Err(Error::Config { .. })), "{bad}");
        }
    }

    #[test]
    fn a_clipping_build_equals_a_build_on_clipped_columns() {
        // Smooth columns with one extreme vertex each.
        let d = faer::Mat::from_fn(300, 8, |i, j| {
            (0.03 * (i as f64) * (j as f64 + 1.0)).sin() + if i == 7 * j + 3 { 40.0 } else { 0.0 }
        });
        let clipping: MethodConfig = toml::from_str("[module]\nclip_quantile = 0.02").unwrap();
        let clipping = clipping.check().unwrap();
        let plain = MethodConfig::default().check().unwrap();
        assert_eq!(clipping.module.clip_quantile(), 0.02);
        let (a, _) = clipping.module.build("a", "s", Vec::new(), d.as_ref()).unwrap();
        let pre = modlat_dictionary::clip_quantiles(d.as_ref(), 0.02).unwrap();
        let (b, _) = plain.module.build("a", "s", Vec::new(), pre.as_ref()).unwrap();
        let (c, _) = plain.module.build("a", "s", Vec::new(), d.as_ref()).unwrap();
        let sv = |m: &ShapeModule| m.dictionary().singular_values().to_vec();
        assert_eq!(sv(&a), sv(&b));
        assert_ne!(sv(&a), sv(&c), "the outliers must change the unclipped dictionary");
    }

    #[test]
    fn start_rules_round_trip_through_text() {
        for s in [StartKind::Atom, StartKind::AtomBary, StartKind::Multi(4)] {
            assert_eq!(s.to_string().parse::<StartKind>(), Ok(s));
        }
        assert!("multi:0".parse::<StartKind>().is_err());
    }

    #[test]
    fn the_defaults_are_the_component_defaults() {
        let m = MethodConfig::default().check().unwrap();
        assert_eq!(m.solve.options(), &SolverOptions::default());
        assert_eq!(m.module.options(), &ModuleOptions::default());
    }

    #[test]
    fn baselines_start_from_the_nearest_atom() {
        let c: MethodConfig = toml::from_str("[module]\nembedding = \"pca\"").unwrap();
        assert_eq!(c.check().unwrap().solve.options().start, StartRule::NearestAtom);
    }
}
