//! Plumbing shared by the experiments: locating data (through
//! [`modlat_io::require_shared_data`]) and config, progress on stderr,
//! loading shapes (the façade's [`Shape`]) with their spectra, and writing
//! the outputs. Errors in the paper's sense come from `modlat-eval`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::{Mat, MatRef};
use modlat_laplace::SpectrumTimings;
use serde::de::DeserializeOwned;

use crate::ExperimentArgs;

/// The workspace root (the parent of `xtask/`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))
}

/// A running experiment: where its data, config and outputs are.
pub struct Experiment {
    /// Experiment name (`table1`, …), the stem of its outputs.
    pub name: &'static str,
    /// Data directory.
    pub data: PathBuf,
    /// Output directory.
    pub out: PathBuf,
    /// Whether the quick subset runs.
    pub quick: bool,
    start: Instant,
}

impl Experiment {
    /// Locates the data (`--data`, else [`modlat_io::require_shared_data`]).
    /// `None` (after printing why) when the default directory is absent, so
    /// callers skip cleanly; an error when `--data` names a missing directory
    /// or `MODLAT_REQUIRE_DATA` is set.
    pub fn start(name: &'static str, args: &ExperimentArgs) -> Result<Option<Self>> {
        let data = match &args.data {
            Some(d) if d.is_dir() => d.clone(),
            Some(d) => bail!("data directory {} (--data) not found", d.display()),
            None => match modlat_io::require_shared_data()? {
                Some(d) => d,
                None => {
                    eprintln!(
                        "xtask {name}: data directory {} not found: skipping (pass --data DIR or set MODLAT_DATA; \
                         MODLAT_REQUIRE_DATA=1 makes this an error)",
                        modlat_io::shared_data_dir().display()
                    );
                    return Ok(None);
                }
            },
        };
        Self::generated_with(name, args, data).map(Some)
    }

    /// An experiment on data it generates itself: no data directory needed.
    pub fn generated(name: &'static str, args: &ExperimentArgs) -> Result<Self> {
        Self::generated_with(name, args, PathBuf::new())
    }

    fn generated_with(name: &'static str, args: &ExperimentArgs, data: PathBuf) -> Result<Self> {
        // A quick run must not overwrite the committed full outputs.
        let default_out = if args.quick {
            workspace_root().join("target").join("experiments-quick")
        } else {
            workspace_root().join("docs").join("experiments")
        };
        let out = args.out.clone().unwrap_or(default_out);
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let exp = Self { name, data, out, quick: args.quick, start: Instant::now() };
        let source = if exp.data.as_os_str().is_empty() {
            "generated data".to_string()
        } else {
            format!("data {}", exp.data.display())
        };
        exp.progress(&format!("{source}, {} run", if exp.quick { "quick" } else { "full" }));
        Ok(exp)
    }

    /// Reads the `[full]` or (with `--quick`) `[quick]` table of the config file.
    pub fn config<T: DeserializeOwned>(&self, args: &ExperimentArgs) -> Result<T> {
        let path = args
            .config
            .clone()
            .unwrap_or_else(|| workspace_root().join("xtask").join("config").join(format!("{}.toml", self.name)));
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading config {}", path.display()))?;
        let mut table: toml::Table = toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let key = if self.quick { "quick" } else { "full" };
        let Some(section) = table.remove(key) else {
            bail!("config {} has no [{key}] table", path.display());
        };
        section.try_into().with_context(|| format!("config {} [{key}]", path.display()))
    }

    /// A progress line on stderr with the elapsed time.
    pub fn progress(&self, message: &str) {
        eprintln!("[{} {:7.1}s] {message}", self.name, self.start.elapsed().as_secs_f64());
    }

    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Writes `<name>.md` and `<name>.json` and prints where.
    pub fn write(&self, markdown: &str, json: &serde_json::Value) -> Result<()> {
        self.write_as(self.name, markdown, json)
    }

    /// Writes `<stem>.md` and `<stem>.json` (a second page of one experiment) and prints where.
    pub fn write_as(&self, stem: &str, markdown: &str, json: &serde_json::Value) -> Result<()> {
        let md = self.out.join(format!("{stem}.md"));
        let js = self.out.join(format!("{stem}.json"));
        std::fs::write(&md, markdown).with_context(|| format!("writing {}", md.display()))?;
        let text = serde_json::to_string_pretty(json)?;
        std::fs::write(&js, text + "\n").with_context(|| format!("writing {}", js.display()))?;
        println!("wrote {}", md.display());
        println!("wrote {}", js.display());
        Ok(())
    }
}

pub use modlat::Shape;

/// Reads `path` and computes `k` eigenpairs (barycentric mass): the façade's
/// [`Shape`] (whose `descriptors` are raw values; callers that want them
/// min-max normalised say so), with the seconds of its phases.
pub fn load_shape(path: &Path, k: usize) -> Result<(Shape, SpectrumTimings)> {
    let name = modlat::shape_name(path);
    let mesh = modlat_io::read_mesh(path).with_context(|| format!("reading {}", path.display()))?;
    modlat::Shape::from_mesh_observed(&name, mesh, k, &modlat::observe::Silent)
        .with_context(|| format!("spectrum of {name}"))
}

/// Loads several shapes in parallel (rayon), in order.
pub fn load_shapes(exp: &Experiment, paths: &[PathBuf], k: usize) -> Result<Vec<Shape>> {
    use rayon::prelude::*;
    let shapes: Vec<Shape> = paths
        .par_iter()
        .map(|p| {
            let t = Instant::now();
            let (s, timings) = load_shape(p, k)?;
            exp.progress(&format!(
                "loaded {} ({} vertices, eigensolve {:.1} s, total {:.1} s)",
                s.name(),
                s.n_vertices(),
                timings.eigensolve,
                t.elapsed().as_secs_f64()
            ));
            Ok(s)
        })
        .collect::<Result<_>>()?;
    Ok(shapes)
}

/// The files whose contents decide what the experiments compute, within
/// `scope` (crate directories such as `crates/descriptors`, `crates` for every
/// crate, or xtask files such as `xtask/src/table2.rs`; empty: every crate and
/// all of xtask): each crate's manifest and sources, the workspace manifest
/// and the lock file (relative paths, sorted).
fn code_files(scope: &[&str]) -> Result<Vec<PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
            let path = entry?.path();
            if path.is_dir() {
                walk(&path, out)?;
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
        Ok(())
    }
    let root = workspace_root();
    let crates = || -> Result<Vec<PathBuf>> {
        Ok(std::fs::read_dir(root.join("crates"))
            .context("listing crates/")?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect())
    };
    let mut units: Vec<PathBuf> = Vec::new();
    if scope.is_empty() {
        units.extend(crates()?);
        units.push(root.join("xtask"));
    }
    for s in scope {
        if *s == "crates" {
            units.extend(crates()?);
        } else {
            units.push(root.join(s));
        }
    }
    units.sort();
    let mut files = vec![root.join("Cargo.toml"), root.join("Cargo.lock")];
    for unit in units {
        if unit.is_file() {
            files.push(unit);
        } else {
            files.push(unit.join("Cargo.toml"));
            walk(&unit.join("src"), &mut files)?;
        }
    }
    let mut files: Vec<PathBuf> =
        files.into_iter().map(|f| f.strip_prefix(&root).map(Path::to_path_buf).unwrap_or(f)).collect();
    files.sort();
    files.dedup();
    Ok(files)
}

/// A hash (FNV-1a 64, hex) of the code that computes an experiment's
/// results: the relative path and the bytes of every file of [`code_files`]
/// in `scope`. A cache keyed by it and by the inputs can only hold results of
/// the code being run.
pub fn code_fingerprint(scope: &[&str]) -> Result<String> {
    let root = workspace_root();
    let mut parts: Vec<Vec<u8>> = Vec::new();
    for f in code_files(scope)? {
        let bytes = std::fs::read(root.join(&f)).with_context(|| format!("reading {}", f.display()))?;
        parts.push(f.to_string_lossy().into_owned().into_bytes());
        parts.push((bytes.len() as u64).to_le_bytes().to_vec());
        parts.push(bytes);
    }
    let refs: Vec<&[u8]> = parts.iter().map(Vec::as_slice).collect();
    Ok(format!("{:016x}", modlat_latent::fnv1a(&refs)))
}

/// A cache directory of `experiment` under `target/`, named by the hash of
/// the code in `scope` ([`code_fingerprint`]) and of `inputs` (the config, as
/// JSON): results of another code version or another config never share it.
pub fn cache_dir(experiment: &str, scope: &[&str], inputs: &serde_json::Value) -> Result<PathBuf> {
    let key = format!("{}\n{}", code_fingerprint(scope)?, serde_json::to_string(inputs)?);
    let dir = workspace_root()
        .join("target")
        .join(format!("{experiment}-cache"))
        .join(format!("{:016x}", modlat_latent::fnv1a(&[key.as_bytes()])));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Columns `indices` of `m` as a new matrix.
pub fn columns(m: MatRef<'_, f64>, indices: &[usize]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), indices.len(), |i, j| m[(i, indices[j])])
}

/// Arithmetic mean (0 for an empty slice).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 }
}

/// Formats an error in % for a table cell (`–` when absent).
pub fn cell(v: Option<f64>) -> String {
    match v {
        None => "–".to_string(),
        Some(v) if v >= 100.0 => format!("{v:.0}"),
        Some(v) if v >= 10.0 => format!("{v:.1}"),
        Some(v) if v >= 0.01 => format!("{v:.2}"),
        Some(v) => format!("{v:.3}"),
    }
}

/// Test helper: both tables (`[full]`, `[quick]`) of `xtask/config/<name>.toml` parse as `C`.
#[cfg(test)]
pub fn assert_config_tables_parse<C: serde::de::DeserializeOwned>(name: &str) {
    let path = workspace_root().join(format!("xtask/config/{name}.toml"));
    let text = std::fs::read_to_string(&path).expect("config file");
    let mut table: toml::Table = toml::from_str(&text).expect("valid TOML");
    for key in ["full", "quick"] {
        let section = table.remove(key).expect("section present");
        let parsed: Result<C, _> = section.try_into();
        assert!(parsed.is_ok(), "[{key}] of {name}.toml: {:?}", parsed.err());
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_code_fingerprint_covers_the_sources_and_the_lock_file() {
        let all = super::code_files(&[]).expect("the workspace is readable");
        for f in ["Cargo.lock", "crates/align/src/rigid.rs", "crates/modlat/src/segmentation.rs", "xtask/src/fig8.rs"] {
            assert!(all.iter().any(|p| p.to_str() == Some(f)), "{f} is not in the fingerprint");
        }
        let crates = super::code_files(&["crates", "xtask/src/fig8.rs"]).expect("readable");
        assert!(crates.iter().any(|p| p.to_str() == Some("crates/align/src/lib.rs")));
        assert!(crates.iter().all(|p| p.to_str() != Some("xtask/src/fig8/page.rs")));
        let some = super::code_files(&["crates/descriptors", "xtask/src/table2.rs"]).expect("readable");
        assert!(some.iter().any(|p| p.to_str() == Some("crates/descriptors/src/lib.rs")));
        assert!(some.iter().all(|p| !p.starts_with("crates/align")));
        let a = super::code_fingerprint(&["crates/mesh"]).expect("readable");
        let b = super::code_fingerprint(&["crates/io"]).expect("readable");
        assert_ne!(a, b);
        assert_eq!(a, super::code_fingerprint(&["crates/mesh"]).expect("readable"));
    }
}
