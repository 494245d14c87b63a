//! `modlat collection add|list|check|sync|map|transfer`: a directory of shape
//! modules sharing one descriptor spec, kept by `modlat-collection` (the
//! snapshot `collection.json`, the journal `collection.journal`, the lock file
//! `collection.lock`, one `<name>.mlsm` per member) and, beside each module,
//! the member's functional basis (`<name>.shape.mlnb`, `<name>.edges.mlnb`,
//! `<name>.g<G>.basis.mlnb`: docs/method.md §12). `add` computes a new
//! member's pairwise maps to a few members and its basis with the others
//! fixed; `sync` re-solves every basis jointly as the next generation; `map`
//! and `transfer` read two members' bases. Any number of `add`s may run at
//! once, from any number of processes; a killed one leaves a collection that
//! opens, and `check --repair` tidies what it left.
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
        /// Add the modules only: no pairwise maps and no functional basis (what the Python
        /// `Collection.add` and the Dask build write; such members are left out of
        /// `collection map`, `transfer` and `sync`).
        #[arg(long)]
        no_basis: bool,
        /// Neighbours of a new member nearest by shape signature (new collection only).
        #[arg(long, default_value_t = modlat::consistent::NetworkOptions::default().near)]
        near: usize,
        /// Further neighbours spread along the order of addition (new collection only).
        #[arg(long, default_value_t = modlat::consistent::NetworkOptions::default().spread)]
        spread: usize,
        /// First basis size k of the functional bases' upsampling (new collection only).
        #[arg(long, default_value_t = modlat::consistent::NetworkOptions::default().k_start)]
        k_start: usize,
        /// Last basis size K of the functional bases (new collection only).
        #[arg(long, default_value_t = modlat::consistent::NetworkOptions::default().k_end)]
        k_end: usize,
        /// The pairwise point maps of a new member's edges (default: `modlat pointmap`'s).
        #[arg(long, value_enum, default_value_t = modlat::pointmap::PointMapMethod::default())]
        pairwise: modlat::pointmap::PointMapMethod,
        /// Size of the pairwise functional maps (ZoomOut's first k), as `modlat pointmap --k`.
        #[arg(long, default_value_t = modlat::pointmap::PointMapOptions::default().k)]
        pairwise_k: usize,
        /// ZoomOut's last basis size of the pairwise maps, as `modlat pointmap --k-max`.
        #[arg(long, default_value_t = modlat::pointmap::PointMapOptions::default().k_max)]
        pairwise_k_max: usize,
        #[command(flatten)]
        method: Box<ModuleArgs>,
        #[command(flatten)]
        shape: modlat::ShapeConfig,
    },
    /// Re-solve every member's functional basis jointly from the stored
    /// pairwise maps (the next generation).
    Sync {
        /// The collection directory.
        dir: PathBuf,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// The point map SRC → DST through the collection (one 1-based DST vertex per SRC vertex, as `modlat pointmap`).
    Map {
        /// The collection directory.
        dir: PathBuf,
        /// Source member.
        src: String,
        /// Target member.
        dst: String,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
        /// Its cycle consistency and confidence as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Carry functions (the columns of a |V_FROM| x m .npy) from one member to another.
    Transfer {
        /// The collection directory.
        dir: PathBuf,
        /// Source member.
        #[arg(long)]
        from: String,
        /// Target member.
        #[arg(long)]
        to: String,
        /// Functions on the source, |V| rows (a 1-D array is one function).
        #[arg(long)]
        input: PathBuf,
        /// Output .npy, |V_TO| rows.
        #[arg(long)]
        out: PathBuf,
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

/// A batch of adds that brings a collection with fewer members than this to
/// two or more ends with a joint solve.
const CORE: usize = 10;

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
        Action::Add {
            dir,
            meshes,
            spec,
            replace,
            no_basis,
            near,
            spread,
            k_start,
            k_end,
            pairwise,
            pairwise_k,
            pairwise_k_max,
            method,
            shape,
        } => {
            let store = collection_dir(dir.clone())?;
            let network = modlat::consistent::NetworkOptions {
                near,
                spread,
                k_start,
                k_end,
                samples: modlat::consistent::NetworkOptions::default().samples.max(k_end),
                ..modlat::consistent::NetworkOptions::default()
            };
            network.check()?;
            let basis_options = modlat::network::BasisOptions {
                network,
                pairwise: modlat::pointmap::PointMapOptions {
                    method: pairwise,
                    k: pairwise_k,
                    k_max: pairwise_k_max,
                    ..Default::default()
                },
            };
            anyhow::ensure!(
                no_basis || method.eigs >= basis_options.stored_eigenpairs(),
                "--eigs {} is below the {} eigenpairs a member's functional basis needs",
                method.eigs,
                basis_options.stored_eigenpairs()
            );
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
            let members_before = collection.members().len();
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
                if no_basis {
                    let added = store.add(&module, &path.display().to_string(), replace)?;
                    println!(
                        "{} {}: {} vertices, rank {}, cond(E) {:.3e} (module only)",
                        if added.replaced.is_some() { "replaced" } else { "added" },
                        module.name(),
                        report.n_vertices,
                        report.rank,
                        report.cond,
                    );
                    continue;
                }
                let result = modlat::network::add_member(
                    &store,
                    &shape,
                    &module,
                    &path.display().to_string(),
                    replace,
                    &basis_options,
                    &modlat::observe::Silent,
                )?;
                let added = &result.added;
                for w in &added.warnings {
                    eprintln!("modlat: warning: {w}");
                }
                let basis = if result.neighbours.is_empty() {
                    "the first member's basis (no pairwise map)".to_string()
                } else {
                    format!(
                        "basis from {} pairwise maps ({} agreeing: {}; {:.1} s maps, {:.2} s solve)",
                        result.neighbours.len(),
                        result.agreeing,
                        result.neighbours.join(", "),
                        result.seconds.0,
                        result.seconds.1
                    )
                };
                println!(
                    "{} {}: {} vertices, rank {}, cond(E) {:.3e} ({:.3} s build); {basis}",
                    if added.replaced.is_some() { "replaced" } else { "added" },
                    module.name(),
                    report.n_vertices,
                    report.rank,
                    report.cond,
                    report.timings.normalize
                        + report.timings.dictionary
                        + report.timings.embedding
                        + report.timings.factorize,
                );
            }
            // The first members of a collection are solved jointly: a batch
            // that brings a young collection (under CORE members before it) to
            // two or more members ends with a sync.
            // Writers that keep committing meanwhile may overtake it every
            // time: the adds stand, and the warning says how to re-solve.
            if !no_basis && members_before < CORE && members_before + meshes.len() >= 2 {
                match modlat::network::sync_dir(&store) {
                    Ok(s) => {
                        if let Some(w) = &s.warning {
                            eprintln!("modlat: warning: {w}");
                        }
                        println!(
                            "synced {} members jointly (generation {}, {} edges, {} outvoted, {:.2} s)",
                            s.members, s.generation, s.edges, s.outvoted, s.seconds
                        );
                    }
                    Err(modlat::Error::Collection(e @ CollectionError::Stale { .. })) => eprintln!(
                        "modlat: warning: the joint solve after the adds did not commit ({e}); `modlat collection sync {}` re-solves the collection",
                        dir.display()
                    ),
                    Err(e) => return Err(e.into()),
                }
            }
            Ok(())
        }
        Action::Sync { dir, json } => {
            let store = collection_dir(dir)?;
            let s = modlat::network::sync_dir(&store)?;
            if let Some(w) = &s.warning {
                eprintln!("modlat: warning: {w}");
            }
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "generation": s.generation, "members": s.members, "edges": s.edges,
                        "stale_edges": s.stale_edges, "outvoted": s.outvoted, "seconds": s.seconds })
                );
            } else {
                println!(
                    "synced {} members (generation {}): {} edges, {} outvoted, {} left out (their target was replaced), {:.2} s",
                    s.members, s.generation, s.edges, s.outvoted, s.stale_edges, s.seconds
                );
            }
            Ok(())
        }
        Action::Map { dir, src, dst, out, json } => {
            let store = collection_dir(dir)?;
            let t0 = std::time::Instant::now();
            let pair = modlat::network::DirPair::read(&store, &src, &dst)?;
            let m = pair.map()?;
            let mut text = String::with_capacity(m.map.from_vertices() * 6);
            for &image in m.map.images() {
                text.push_str(&(image + 1).to_string());
                text.push('\n');
            }
            modlat_io::write_bytes_atomic(&out, text.as_bytes())?;
            let seconds = t0.elapsed().as_secs_f64();
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "src": src, "dst": dst, "src_vertices": m.map.from_vertices(),
                        "dst_vertices": m.map.to_vertices(), "cycle_error": m.cycle_error,
                        "embedding_gap": m.embedding_gap, "member_residuals": m.member_residuals,
                        "confidence": m.confidence, "seconds": seconds })
                );
            } else {
                eprintln!(
                    "modlat: wrote {} ({} vertices of {src} mapped to {dst}; round trip {:.4}, confidence {:.3}, {:.2} s)",
                    out.display(),
                    m.map.from_vertices(),
                    m.cycle_error,
                    m.confidence,
                    seconds
                );
            }
            Ok(())
        }
        Action::Transfer { dir, from, to, input, out } => {
            use modlat::Transfer;
            let store = collection_dir(dir)?;
            let array = modlat_io::read_npy(&input)?;
            let (rows, cols) = (array.rows(), array.cols());
            let functions = faer::Mat::from_fn(rows, cols, |i, j| array.data[i * cols + j]);
            let pair = modlat::network::DirPair::read(&store, &from, &to)?;
            let moved = pair.transfer()?.transfer(functions.as_ref())?.values;
            let (r, c) = (moved.nrows(), moved.ncols());
            let data: Vec<f64> = (0..r).flat_map(|i| (0..c).map(move |j| (i, j))).map(|(i, j)| moved[(i, j)]).collect();
            let shape = if array.shape.len() == 1 { vec![r] } else { vec![r, c] };
            modlat_io::write_npy(&out, &modlat_io::NpyArray::new(shape, data)?)?;
            eprintln!("modlat: wrote {} ({r} x {c}: {cols} function(s) of {from} carried to {to})", out.display());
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
