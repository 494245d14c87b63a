//! `modlat collection add|list`: a directory of shape modules sharing one
//! descriptor spec: `collection.json` (the [`Collection`] manifest) and one
//! `<name>.mlsm` per member.

use std::path::{Path, PathBuf};

use anyhow::Context;
use modlat_io::write_bytes_atomic;
use modlat_latent::{Collection, MANIFEST};

use super::build::{ModuleArgs, load_shape, parse_spec, resolved_of, shape_name};

/// Arguments of `modlat collection`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(clap::Subcommand)]
enum Action {
    /// Build the modules of new meshes and add them (creates the collection with `--spec`).
    Add {
        /// The collection directory.
        dir: PathBuf,
        /// Meshes to add (the name of each is its file stem).
        #[arg(required = true)]
        meshes: Vec<PathBuf>,
        /// Training spec for a new collection (scales resolved on the first mesh).
        #[arg(long)]
        spec: Option<String>,
        #[command(flatten)]
        method: Box<ModuleArgs>,
        #[command(flatten)]
        shape: modlat::ShapeConfig,
    },
    /// List the members.
    List {
        /// The collection directory.
        dir: PathBuf,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Reads the manifest of the collection in `dir`.
fn open(dir: &Path) -> anyhow::Result<Collection> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Collection::from_json(&text).with_context(|| format!("in {}", path.display()))
}

/// Writes the manifest atomically (a temporary file in the same directory, renamed).
fn write_manifest(dir: &Path, collection: &Collection) -> anyhow::Result<()> {
    Ok(write_bytes_atomic(&dir.join(MANIFEST), collection.to_json().as_bytes())?)
}

/// Runs `modlat collection`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Add { dir, meshes, spec, method, shape } => {
            let manifest = dir.join(MANIFEST);
            let checked = method.module.check()?;
            anyhow::ensure!(
                checked.embedding() == modlat::EmbeddingKind::Diffusion,
                "a collection holds diffusion-embedding modules only (drop --embedding {})",
                checked.embedding().name()
            );
            let mut first: Option<modlat::Shape> = None;
            // Every name is checked before any spectrum is computed: a
            // duplicate (in the collection or in this list) costs nothing.
            let names: Vec<String> = meshes.iter().map(|m| shape_name(m)).collect();
            for (i, name) in names.iter().enumerate() {
                anyhow::ensure!(
                    !names[..i].contains(name),
                    "two meshes given are both named '{name}' (file stem): rename one"
                );
            }
            let mut collection = if manifest.exists() {
                anyhow::ensure!(spec.is_none(), "{} exists; its spec is fixed, drop --spec", manifest.display());
                let collection = open(&dir)?;
                for name in &names {
                    collection.check_new_name(name)?;
                }
                collection
            } else {
                let empty = Collection::new("", checked.options());
                for name in &names {
                    empty.check_new_name(name)?;
                }
                let Some(spec) = spec else {
                    anyhow::bail!("{} has no collection yet: give --spec to create one", dir.display());
                };
                let shape = load_shape(&meshes[0], method.eigs, &shape, false)?;
                let resolved = parse_spec(&spec)?.resolve(&shape.input())?;
                first = Some(shape);
                std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                let collection = Collection::new(&modlat::spec_key(&resolved), checked.options());
                write_manifest(&dir, &collection)?;
                collection
            };
            let resolved = resolved_of(collection.spec())?;
            let options = *collection.options();
            for (i, path) in meshes.iter().enumerate() {
                let shape = match (i, first.take()) {
                    (0, Some(s)) => s,
                    _ => load_shape(path, method.eigs, &shape, false)?,
                };
                let d = shape.descriptors(&resolved)?;
                let names = d.columns.iter().map(|c| c.name.clone()).collect();
                let (module, report) =
                    modlat::ShapeModule::build(shape.name(), collection.spec(), names, d.values.as_ref(), &options)
                        .with_context(|| format!("building the module of {}", shape.name()))?;
                let (member, bytes) = collection.add(&module, &path.display().to_string())?;
                // The module file first, then the manifest that lists it, each
                // atomically: an interrupted add leaves the previous manifest
                // and at most an unlisted, complete module file.
                write_bytes_atomic(&dir.join(&member.file), &bytes)?;
                write_manifest(&dir, &collection)?;
                println!(
                    "added {}: {} vertices, rank {}, cond(E) {:.3e} ({:.3} s build)",
                    module.name(),
                    report.n_vertices,
                    report.rank,
                    report.cond,
                    report.timings.normalize
                        + report.timings.dictionary
                        + report.timings.embedding
                        + report.timings.factorize
                );
            }
            Ok(())
        }
        Action::List { dir, json } => {
            let collection = open(&dir)?;
            if json {
                println!("{}", serde_json::to_string_pretty(collection.members())?);
            } else {
                println!("{}: {} shapes", dir.display(), collection.members().len());
                for m in collection.members() {
                    println!(
                        "  {:<20} {:>7} vertices  rank {:>3}  cond(E) {:.3e}  {}",
                        m.name, m.n_vertices, m.rank, m.cond, m.source
                    );
                }
            }
            Ok(())
        }
    }
}
