//! `modlat collection add|list|check`: a directory of shape modules sharing
//! one descriptor spec, kept by `modlat-collection` (the snapshot
//! `collection.json`, the journal `collection.journal`, the lock file
//! `collection.lock`, one `<name>.mlsm` per member). Any number of `add`s may
//! run at once, from any number of processes; a killed one leaves a
//! collection that opens, and `check --repair` tidies what it left.
//!
//! Two environment variables exist for the crash tests (docs/hardening.md):
//! `MODLAT_COLLECTION_FAULT=STEP[@N][:pause|:error]` stops the N-th pass
//! (default the first) through a write step — `pause` prints a line on
//! stderr and waits to be killed, `error` fails there as the operating system
//! would — and `MODLAT_COLLECTION_COMPACT_AFTER=N` compacts the journal after
//! N records at the least.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use modlat_collection::{CollectionDir, CollectionError, FaultHook, Report, Step};
use modlat_latent::Collection;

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
        /// Replace a member of the same name instead of refusing the name.
        #[arg(long)]
        replace: bool,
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
    /// Check every member's module file (exists, recorded size and checksum,
    /// shape and spec) and list files no record lists; exit status 1 on a problem.
    Check {
        /// The collection directory.
        dir: PathBuf,
        /// Repair what is found: adopt unrecorded modules of the collection's
        /// spec, drop entries whose module is gone, record changed files,
        /// remove what killed writers left.
        #[arg(long)]
        repair: bool,
        /// The report as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// The fault hook of `MODLAT_COLLECTION_FAULT`, if set.
fn fault_hook() -> anyhow::Result<Option<FaultHook>> {
    let Ok(value) = std::env::var("MODLAT_COLLECTION_FAULT") else { return Ok(None) };
    let (point, action) = value.split_once(':').unwrap_or((value.as_str(), "pause"));
    let (step, nth) = match point.split_once('@') {
        Some((s, n)) => (s, n.parse::<usize>().context("MODLAT_COLLECTION_FAULT: the count after @")?),
        None => (point, 1),
    };
    let Some(step) = Step::from_name(step) else {
        let names: Vec<&str> = Step::ALL.iter().map(|s| s.name()).collect();
        anyhow::bail!("MODLAT_COLLECTION_FAULT: unknown step '{step}' (one of {})", names.join(", "));
    };
    let pause = match action {
        "pause" => true,
        "error" => false,
        other => anyhow::bail!("MODLAT_COLLECTION_FAULT: unknown action '{other}' (pause or error)"),
    };
    let seen = AtomicUsize::new(0);
    Ok(Some(Arc::new(move |s| {
        if s != step || seen.fetch_add(1, Ordering::SeqCst) + 1 != nth {
            return Ok(());
        }
        if !pause {
            return Err(std::io::Error::other("injected fault"));
        }
        eprintln!("modlat: paused at fault point {s}");
        loop {
            std::thread::sleep(std::time::Duration::from_secs(1));
        }
    })))
}

/// The collection directory, with the test knobs of the environment.
fn collection_dir(dir: PathBuf) -> anyhow::Result<CollectionDir> {
    let mut store = CollectionDir::new(dir);
    if let Some(hook) = fault_hook()? {
        store = store.with_fault_hook(hook);
    }
    if let Ok(n) = std::env::var("MODLAT_COLLECTION_COMPACT_AFTER") {
        store = store.with_compact_after(n.parse().context("MODLAT_COLLECTION_COMPACT_AFTER")?);
    }
    Ok(store)
}

fn print_report(report: &Report, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
        return Ok(());
    }
    for action in &report.repaired {
        println!("repaired: {action}");
    }
    println!(
        "{}: {} members, {} verified (change {}, generation {})",
        report.dir, report.members, report.verified, report.seq, report.generation
    );
    for (what, findings) in [("problem", &report.problems), ("note", &report.notes)] {
        for f in findings {
            let kind = serde_json::to_value(f.kind)?.as_str().unwrap_or_default().to_string();
            println!("  {what:<7} {kind:<12} {}: {}", f.file, f.detail);
        }
    }
    Ok(())
}

/// Runs `modlat collection`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Add { dir, meshes, spec, replace, method, shape } => {
            let store = collection_dir(dir.clone())?;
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
                Collection::check_name(name)?;
                anyhow::ensure!(
                    !names[..i].contains(name),
                    "two meshes given are both named '{name}' (file stem): rename one"
                );
            }
            let collection = if store.exists() {
                anyhow::ensure!(
                    spec.is_none(),
                    "{} exists; its spec is fixed, drop --spec",
                    dir.join(modlat_latent::MANIFEST).display()
                );
                let collection = store.read()?;
                if !replace {
                    for name in &names {
                        collection.check_new_name(name)?;
                    }
                }
                collection
            } else {
                let Some(spec) = spec else {
                    anyhow::bail!("{} has no collection yet: give --spec to create one", dir.display());
                };
                let shape = load_shape(&meshes[0], method.eigs, &shape, false)?;
                let resolved = parse_spec(&spec)?.resolve(&shape.input())?;
                first = Some(shape);
                match store.create(&modlat::spec_key(&resolved), checked.options()) {
                    Ok(c) => c,
                    Err(CollectionError::Exists { .. }) => anyhow::bail!(
                        "{} was created by another writer meanwhile: add to it without --spec",
                        dir.display()
                    ),
                    Err(e) => return Err(e.into()),
                }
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
                // The module file first, then its record in the journal,
                // under the directory lock: an interrupted add leaves at
                // most an unrecorded, complete module file.
                let added = store.add(&module, &path.display().to_string(), replace)?;
                for w in &added.warnings {
                    eprintln!("modlat: warning: {w}");
                }
                println!(
                    "{} {}: {} vertices, rank {}, cond(E) {:.3e} ({:.3} s build)",
                    if added.replaced.is_some() { "replaced" } else { "added" },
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
            let collection = collection_dir(dir.clone())?.read()?;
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
        Action::Check { dir, repair, json } => {
            let store = collection_dir(dir.clone())?;
            let report = if repair { store.repair()? } else { store.check()? };
            print_report(&report, json)?;
            anyhow::ensure!(
                report.passed(),
                "{} problem(s) in {}{}",
                report.problems.len(),
                dir.display(),
                if repair {
                    " that repair cannot fix".to_string()
                } else {
                    format!(": `modlat collection check {} --repair` fixes them", dir.display())
                }
            );
            Ok(())
        }
    }
}
