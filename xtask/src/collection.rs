//! Maps across a collection (modlat-network): the pairwise default, the
//! collection grown one shape at a time, the collection after a joint
//! re-solve, and HG13 (modlat-sync) on the same map graph.
//!
//! Protocol (docs/experiments.md, "Collections"): per collection (FAUST_r,
//! all 100 shapes, one collection; each TOSCA 5k category its own), the
//! shapes in a fixed shuffled order; member t's neighbours are chosen among
//! members `0..t` by signature (`near` nearest, `spread` more along the
//! order), and its pairwise maps to them (`pairwise_method`)
//! are the edges of the map graph. Rows:
//! * pairwise: the configured pairwise point map (`pairwise_method`) of every evaluated pair;
//! * one at a time: the first `core` members solved jointly, then every
//!   other added with the earlier members' bases fixed ([`modlat::consistent::add`]);
//! * after sync: the whole graph solved jointly ([`modlat::consistent::sync`]);
//! * one at a time, re-synced: as one at a time, and the whole collection
//!   so far solved jointly after the add that makes `2^j · core` members
//!   (20, 40, 80 for FAUST_r's core of 10), its seconds counted in that add;
//! * HG13: the graph's maps on sampled points synchronised by
//!   `modlat_sync` (see `hg13.rs`).
//!
//! Errors in fig7's convention: mean over the `.vts` landmarks of the
//! Dijkstra distance on the target between the image and the true
//! landmark, divided by √area of the target. Pairwise maps are computed
//! once and cached under `target/collection-cache/` (keyed by the meshes,
//! the options and the code).

mod cache;
mod data;
mod eval;
mod hg13;
mod report;

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Context, Result};
use faer::Mat;
use modlat::consistent::{AddEdge, Edge, Embedded, Fixed, NetworkOptions};
use modlat::pointmap::PointMapOptions;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::Experiment;
use data::Loaded;
use eval::{Functions, LandmarkDistances};

/// One collection of the experiment.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CollectionConfig {
    /// Row label.
    pub label: String,
    /// Dataset directory under the data root.
    pub dataset: String,
    /// Shape-name prefix selecting the members (a TOSCA category; empty: all `.off`).
    #[serde(default)]
    pub prefix: String,
    /// At most this many members (the first of the sorted names; 0: all).
    #[serde(default)]
    pub limit: usize,
    /// Only the first this many members of the shuffled order (0: all).
    #[serde(default)]
    pub first: usize,
    /// Pair lists evaluated (files of the dataset), only pairs of members.
    pub pairs: Vec<String>,
    /// Every `every`-th line of each pair list (fig7's convention, before
    /// the pairs are restricted to members; 1: all).
    #[serde(default = "one")]
    pub every: usize,
    /// Pair lists (files of the dataset) whose pairs among the evaluated
    /// ones, in either direction, are also reported on their own.
    #[serde(default)]
    pub subsets: Vec<String>,
    /// Members solved jointly before the one-at-a-time adds.
    pub core: usize,
    /// HG13 samples per shape (0: HG13 not run).
    #[serde(default)]
    pub hg13_samples: usize,
}

/// Parameters of the experiment (`xtask/config/collection.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Eigenpairs per shape, at the least (raised to what the pairwise
    /// method wants, as `modlat pointmap` computes).
    pub k_spectrum: usize,
    /// The pairwise method of the graph's edges and of the pairwise row
    /// (a `modlat pointmap --method` name), explicit so that the page does
    /// not change with the façade's default.
    pub pairwise_method: String,
    /// Seed of the order of addition.
    pub seed: u64,
    /// The latent bases and the neighbour choice.
    pub network: NetworkOptions,
    /// The collections.
    pub collections: Vec<CollectionConfig>,
    /// HG13's iteration cap.
    pub hg13_iterations: usize,
    /// Function transfer: landmarks of the bumps and parts.
    pub transfer_landmarks: usize,
    /// Width σ of the bumps, in units of √area.
    pub transfer_sigma: f64,
    /// Score every `eval_every`-th landmark line only (1: all, fig7's convention).
    #[serde(default = "one")]
    pub eval_every: usize,
}

fn one() -> usize {
    1
}

/// One evaluated pair under one row.
#[derive(Debug, Clone, Serialize)]
pub struct PairResult {
    pub source: String,
    pub target: String,
    pub error: f64,
    /// The pairwise default's error on the same pair (the correction shows as the difference).
    pub pairwise_error: f64,
    /// Collection rows: the map's round-trip error and confidence.
    pub cycle_error: Option<f64>,
    pub confidence: Option<f64>,
    /// Seconds of this map (collection: one collection map; pairwise: one pairwise map).
    pub seconds: f64,
    /// fig7's function-transfer errors: bumps, parts, coordinates.
    pub transfer: [f64; 3],
}

/// One row of a collection's table.
#[derive(Debug, Clone, Serialize)]
pub struct RowResult {
    pub name: String,
    pub pairs: Vec<PairResult>,
    /// The page's numbers of the row: mean, median and count above 0.1 of
    /// the errors, mean seconds per map, mean transfer errors, and the same
    /// three error numbers per subset (in `CollectionResult::subsets` order).
    pub summary: serde_json::Value,
    /// Mean cycle error over the evaluated triplets (chordal / √area).
    pub triplet_cycle_error: f64,
    pub triplets: usize,
    /// Seconds per add (one-at-a-time row: each add after the core, pairwise maps included).
    pub add_seconds: Vec<f64>,
    /// Seconds of the solve alone per add.
    pub add_solve_seconds: Vec<f64>,
    /// Seconds of the joint solve (sync row; the core's for the one-at-a-time row).
    pub sync_seconds: f64,
    /// Spearman correlation of the confidence (negated) and of the cycle error with the true error.
    pub spearman_confidence: f64,
    pub spearman_cycle: f64,
}

/// One collection's results.
#[derive(Debug, Clone, Serialize)]
pub struct CollectionResult {
    pub label: String,
    /// Its dataset (collections of one dataset are also reported pooled).
    pub dataset: String,
    pub members: usize,
    pub edges: usize,
    pub core: usize,
    pub rows: Vec<RowResult>,
    /// Mean seconds of one pairwise map (the graph's and the evaluated pairs').
    pub pairwise_seconds: f64,
    /// HG13 on the graph: per pair (HG13, snapped input, collection after sync at the samples).
    pub hg13: Option<Hg13Row>,
    /// Edges of the graph whose pairwise map is above 0.1 (on the landmarks), and how many the vote downweighted.
    pub failed_edges: usize,
    pub failed_edges_downweighted: usize,
    /// The subsets: list file and the indices of its pairs in every row's `pairs`.
    pub subsets: Vec<(String, Vec<usize>)>,
    /// Mean pairwise map seconds over mean collection map seconds (after the sync).
    pub speed_up: f64,
}

/// HG13's row.
#[derive(Debug, Clone, Serialize)]
pub struct Hg13Row {
    pub samples: usize,
    pub size: usize,
    pub iterations: usize,
    pub converged: bool,
    pub seconds: f64,
    pub hg13: Vec<f64>,
    pub input: Vec<f64>,
    pub collection: Vec<f64>,
    /// The page's numbers: means of the three, HG13's median.
    pub summary: serde_json::Value,
}

/// Entry point of `cargo xtask collection`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("collection", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    config.network.check()?;
    let method: modlat::pointmap::PointMapMethod =
        config.pairwise_method.parse().with_context(|| format!("pairwise_method {:?}", config.pairwise_method))?;
    let pairwise = PointMapOptions { method, ..PointMapOptions::default() };
    let spectrum_code = cache::code_hash("spectrum")?;
    let pairwise_code = cache::code_hash("pairwise")?;
    let mut results = Vec::new();
    for c in &config.collections {
        let r = run_collection(&exp, &config, c, &pairwise, spectrum_code, pairwise_code)
            .with_context(|| format!("collection {}", c.label))?;
        results.push(r);
    }
    let markdown = report::markdown(&exp, &config, &pairwise, &results);
    let json = json!({ "experiment": "collection", "quick": exp.quick, "config": config,
        "pairwise": format!("{pairwise:?}"), "threads": rayon::current_num_threads(),
        "collections": results, "pooled": report::pooled(&results), "seconds": exp.elapsed() });
    exp.write(&markdown, &json)
}

/// The member names of a collection, sorted, then in the shuffled order of addition.
fn member_names(exp: &Experiment, c: &CollectionConfig, seed: u64) -> Result<Vec<String>> {
    let dir = exp.data.join(&c.dataset);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "off"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .filter(|n| {
            c.prefix.is_empty()
                || (n.starts_with(&c.prefix) && n[c.prefix.len()..].chars().all(|ch| ch.is_ascii_digit()))
        })
        .collect();
    names.sort();
    if c.limit > 0 {
        names.truncate(c.limit);
    }
    anyhow::ensure!(names.len() >= 3, "{}: {} shapes (need 3)", c.label, names.len());
    let order = data::shuffled(names.len(), seed);
    let mut ordered: Vec<String> = order.iter().map(|&i| names[i].clone()).collect();
    if c.first > 0 {
        ordered.truncate(c.first);
    }
    Ok(ordered)
}

/// Mean, median and count above 0.1 of `errors`.
fn error_summary(errors: &[f64]) -> serde_json::Value {
    json!({ "mean": crate::common::mean(errors), "median": report::median(errors),
        "above_0_1": errors.iter().filter(|&&e| e > 0.1).count(), "pairs": errors.len() })
}

/// [`RowResult::summary`].
fn row_summary(pairs: &[PairResult], subsets: &[(String, Vec<usize>)]) -> serde_json::Value {
    let errors: Vec<f64> = pairs.iter().map(|p| p.error).collect();
    let seconds: Vec<f64> = pairs.iter().map(|p| p.seconds).collect();
    let transfer: Vec<f64> =
        (0..3).map(|k| crate::common::mean(&pairs.iter().map(|p| p.transfer[k]).collect::<Vec<_>>())).collect();
    let subsets: Vec<serde_json::Value> = subsets
        .iter()
        .map(|(_, picked)| error_summary(&picked.iter().map(|&p| errors[p]).collect::<Vec<_>>()))
        .collect();
    json!({ "errors": error_summary(&errors), "seconds_per_map": crate::common::mean(&seconds),
        "transfer": transfer, "subsets": subsets })
}

/// Bases of the one-at-a-time row: the core solved jointly, then each add.
struct Grown {
    bases: Vec<Mat<f64>>,
    residuals: Vec<f64>,
    add_seconds: Vec<f64>,
    add_solve_seconds: Vec<f64>,
    core_seconds: f64,
}

/// A solve's balance for the progress lines: its least and median member.
fn balance(synced: &modlat::consistent::Synced) -> String {
    let least = synced.balance.iter().copied().fold(f64::INFINITY, f64::min);
    format!("balance min {least:.3} median {:.3}", report::median(&synced.balance))
}

/// The joint solve of members `0..t` on the edges among them: bases and residuals.
fn sync_first(
    shapes: &[Loaded],
    graph: &[(usize, usize)],
    maps: &data::Maps,
    t: usize,
    options: &NetworkOptions,
) -> Result<(Vec<Mat<f64>>, Vec<f64>)> {
    let edges: Vec<Edge> = graph
        .iter()
        .filter(|&&(a, b)| a < t && b < t)
        .map(|&(a, b)| Edge { from: a, to: b, map: maps[&(a, b)].0.clone() })
        .collect();
    let members: Vec<&modlat::consistent::MemberShape> = shapes[..t].iter().map(|s| &s.member).collect();
    let synced = modlat::consistent::sync(&members, &edges, options)?;
    eprintln!("re-sync of {t} members: {}", balance(&synced));
    let residuals = modlat::network::member_residuals(t, &edges, &synced.residuals, &synced.weights);
    Ok((synced.bases, residuals))
}

/// `grow`, and with `resync` the whole collection re-solved jointly after
/// the add that makes `2^j · core` members (its seconds counted in that add).
fn grow(
    shapes: &[Loaded],
    graph: &[(usize, usize)],
    maps: &data::Maps,
    core: usize,
    options: &NetworkOptions,
    resync: bool,
) -> Result<Grown> {
    let n = shapes.len();
    let core = core.clamp(1, n);
    let core_edges: Vec<Edge> = graph
        .iter()
        .filter(|&&(a, b)| a < core && b < core)
        .map(|&(a, b)| Edge { from: a, to: b, map: maps[&(a, b)].0.clone() })
        .collect();
    let members: Vec<&modlat::consistent::MemberShape> = shapes.iter().map(|s| &s.member).collect();
    let t0 = Instant::now();
    let synced = modlat::consistent::sync(&members[..core], &core_edges, options)?;
    let core_seconds = t0.elapsed().as_secs_f64();
    let mut residuals = modlat::network::member_residuals(core, &core_edges, &synced.residuals, &synced.weights);
    let mut bases = synced.bases;
    let (mut add_seconds, mut add_solve_seconds) = (Vec::new(), Vec::new());
    for t in core..n {
        let mine: Vec<(usize, usize)> = graph.iter().copied().filter(|&(a, _)| a == t).collect();
        let fixed: Vec<Fixed<'_>> =
            (0..t).map(|j| Fixed { shape: &shapes[j].member, basis: bases[j].as_ref() }).collect();
        let edges: Vec<AddEdge> = mine.iter().map(|&(_, b)| AddEdge { to: b, map: maps[&(t, b)].0.clone() }).collect();
        let added = modlat::consistent::add(&shapes[t].member, &fixed, &edges, options)?;
        let pairwise: f64 = mine.iter().map(|p| maps[p].1).sum();
        let total_w: f64 = added.weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        residuals.push(added.weights.iter().zip(&added.residuals).map(|(w, r)| w * r).sum::<f64>() / total_w);
        bases.push(added.basis);
        let mut solve = added.seconds;
        let members = t + 1;
        if resync && members < n && members % core == 0 && (members / core).is_power_of_two() {
            let t1 = Instant::now();
            (bases, residuals) = sync_first(shapes, graph, maps, members, options)?;
            solve += t1.elapsed().as_secs_f64();
        }
        add_seconds.push(pairwise + solve);
        add_solve_seconds.push(solve);
    }
    Ok(Grown { bases, residuals, add_seconds, add_solve_seconds, core_seconds })
}

/// A collection map of an evaluated pair: images, round trip, confidence, seconds.
type Mapped = (Vec<usize>, f64, f64, f64);

/// Collection maps of the evaluated pairs for one set of bases.
fn collection_maps(
    shapes: &[Loaded],
    bases: &[Mat<f64>],
    residuals: &[f64],
    tests: &[(usize, usize)],
) -> Result<Vec<Mapped>> {
    tests
        .par_iter()
        .map(|&(a, b)| {
            let t0 = Instant::now();
            let ea = Embedded::new(&shapes[a].member, bases[a].as_ref(), residuals[a])?;
            let eb = Embedded::new(&shapes[b].member, bases[b].as_ref(), residuals[b])?;
            let (m, _) = modlat::consistent::collection_map(&ea, &eb)?;
            let seconds = t0.elapsed().as_secs_f64();
            Ok((m.map.images().to_vec(), m.cycle_error, m.confidence, seconds))
        })
        .collect()
}

fn run_collection(
    exp: &Experiment,
    config: &Config,
    c: &CollectionConfig,
    pairwise: &PointMapOptions,
    spectrum_code: u64,
    pairwise_code: u64,
) -> Result<CollectionResult> {
    let dir = exp.data.join(&c.dataset);
    let names = member_names(exp, c, config.seed)?;
    exp.progress(&format!("{}: {} shapes", c.label, names.len()));
    // What `modlat collection add` stores for a member (at least the config's count).
    let stored = modlat::network::BasisOptions { network: config.network, pairwise: pairwise.clone() };
    let k_spectrum = config.k_spectrum.max(stored.stored_eigenpairs());
    let shapes = data::load(exp, &dir, &names, k_spectrum, spectrum_code)?;
    let signatures: Vec<Vec<f64>> = shapes.iter().map(|s| s.member.signature()).collect();
    let net = &config.network;
    let graph = modlat::consistent::map_graph(&signatures, net.near, net.spread);
    let mut tests = Vec::new();
    for list in &c.pairs {
        for (a, b) in data::read_pairs(&dir.join(list), &names, c.every)? {
            let ia = names.iter().position(|n| *n == a).unwrap_or(0);
            let ib = names.iter().position(|n| *n == b).unwrap_or(0);
            tests.push((ia, ib));
        }
    }
    let mut subsets = Vec::new();
    for list in &c.subsets {
        let wanted = data::read_pairs(&dir.join(list), &names, 1)?;
        let picked: Vec<usize> = (0..tests.len())
            .filter(|&p| {
                let (a, b) = (&names[tests[p].0], &names[tests[p].1]);
                wanted.iter().any(|(x, y)| (x == a && y == b) || (x == b && y == a))
            })
            .collect();
        anyhow::ensure!(!picked.is_empty(), "{}: no pair of {list} is evaluated", c.label);
        subsets.push((list.clone(), picked));
    }
    let mut all = graph.clone();
    all.extend(tests.iter().copied());
    exp.progress(&format!("{}: {} edges, {} evaluated pairs", c.label, graph.len(), tests.len()));
    let maps = data::pairwise_maps(exp, &shapes, &all, pairwise, pairwise_code)?;
    let pairwise_seconds = maps.values().map(|m| m.1).sum::<f64>() / maps.len().max(1) as f64;
    // One at a time.
    let grown = grow(&shapes, &graph, &maps, c.core, net, false)?;
    let resynced = grow(&shapes, &graph, &maps, c.core, net, true)?;
    exp.progress(&format!(
        "{}: grown one at a time (core {:.1} s, mean add {:.2} s of which solve {:.2} s)",
        c.label,
        grown.core_seconds,
        crate::common::mean(&grown.add_seconds),
        crate::common::mean(&grown.add_solve_seconds)
    ));
    // Jointly.
    let edges: Vec<Edge> = graph.iter().map(|&(a, b)| Edge { from: a, to: b, map: maps[&(a, b)].0.clone() }).collect();
    let members: Vec<&modlat::consistent::MemberShape> = shapes.iter().map(|s| &s.member).collect();
    let synced = modlat::consistent::sync(&members, &edges, net)?;
    let sync_residuals = modlat::network::member_residuals(shapes.len(), &edges, &synced.residuals, &synced.weights);
    exp.progress(&format!("{}: sync {:.1} s, {}", c.label, synced.seconds, balance(&synced)));
    let grown_maps = collection_maps(&shapes, &grown.bases, &grown.residuals, &tests)?;
    let resync_maps = collection_maps(&shapes, &resynced.bases, &resynced.residuals, &tests)?;
    let sync_maps = collection_maps(&shapes, &synced.bases, &sync_residuals, &tests)?;
    // Score everything, grouped by target.
    let functions: Vec<Functions> = shapes
        .par_iter()
        .map(|s| Functions::new(s, config.transfer_landmarks, config.transfer_sigma))
        .collect::<Result<_>>()?;
    // Score every map, one set of landmark distances per target: the
    // evaluated pairs (pairwise, one at a time, after sync) and the graph's edges.
    let mut by_target: BTreeMap<usize, (Vec<usize>, Vec<usize>)> = BTreeMap::new();
    for (p, &(_, b)) in tests.iter().enumerate() {
        by_target.entry(b).or_default().0.push(p);
    }
    for (e, &(_, b)) in graph.iter().enumerate() {
        by_target.entry(b).or_default().1.push(e);
    }
    type Scores = (Vec<(usize, [f64; 4])>, Vec<(usize, f64)>);
    let scored: Vec<Scores> = by_target
        .par_iter()
        .map(|(&b, (ps, es))| -> Result<Scores> {
            let d = LandmarkDistances::new(&shapes[b], config.eval_every)?;
            let tests_here = ps
                .iter()
                .map(|&p| {
                    let a = tests[p].0;
                    let e = |m: &[usize]| eval::map_error(&shapes[a], &shapes[b], &d, m);
                    (p, [e(&maps[&tests[p]].0), e(&grown_maps[p].0), e(&sync_maps[p].0), e(&resync_maps[p].0)])
                })
                .collect();
            let edges_here = es
                .iter()
                .map(|&e| (e, eval::map_error(&shapes[graph[e].0], &shapes[b], &d, &maps[&graph[e]].0)))
                .collect();
            Ok((tests_here, edges_here))
        })
        .collect::<Result<_>>()?;
    let mut errors = vec![[0.0; 4]; tests.len()];
    let mut edge_errors = vec![0.0; graph.len()];
    for (t, e) in scored {
        for (p, v) in t {
            errors[p] = v;
        }
        for (i, v) in e {
            edge_errors[i] = v;
        }
    }
    let failed: Vec<usize> = (0..graph.len()).filter(|&e| edge_errors[e] > 0.1).collect();
    let downweighted = failed.iter().filter(|&&e| synced.input_weights[e] < 0.5 || synced.weights[e] < 0.5).count();
    // Triplets among the evaluated pairs.
    let index: BTreeMap<(usize, usize), usize> = tests.iter().enumerate().map(|(p, &q)| (q, p)).collect();
    let mut triplets = Vec::new();
    for (p, &(a, b)) in tests.iter().enumerate() {
        for (q, &(b2, c2)) in tests.iter().enumerate() {
            if let Some(&r) = index.get(&(a, c2)).filter(|_| b2 == b) {
                triplets.push((p, q, r));
            }
        }
    }
    let cyc = |get: &dyn Fn(usize) -> Vec<usize>| -> f64 {
        let v: Vec<f64> = triplets
            .iter()
            .map(|&(p, q, r)| {
                let (a, c) = (tests[p].0, tests[r].1);
                eval::cycle_error(&shapes[a], &shapes[c], &get(p), &get(q), &get(r))
            })
            .collect();
        crate::common::mean(&v)
    };
    let rows_maps: [&dyn Fn(usize) -> Vec<usize>; 4] =
        [&|p| maps[&tests[p]].0.clone(), &|p| grown_maps[p].0.clone(), &|p| sync_maps[p].0.clone(), &|p| {
            resync_maps[p].0.clone()
        }];
    let pairwise_row = format!("pairwise ({})", config.pairwise_method);
    let names_rows = [
        pairwise_row.as_str(),
        "collection, one at a time",
        "collection after sync",
        "collection, one at a time, re-synced at 2^j·core members",
    ];
    let mut rows = Vec::new();
    for (r, name) in names_rows.iter().enumerate() {
        let images = |p: usize| rows_maps[r](p);
        let pairs: Vec<PairResult> = tests
            .iter()
            .enumerate()
            .map(|(p, &(a, b))| {
                let m = images(p);
                let (cycle_error, confidence, seconds) = match r {
                    0 => (None, None, maps[&tests[p]].1),
                    1 => (Some(grown_maps[p].1), Some(grown_maps[p].2), grown_maps[p].3),
                    2 => (Some(sync_maps[p].1), Some(sync_maps[p].2), sync_maps[p].3),
                    _ => (Some(resync_maps[p].1), Some(resync_maps[p].2), resync_maps[p].3),
                };
                PairResult {
                    source: names[a].clone(),
                    target: names[b].clone(),
                    error: errors[p][r],
                    pairwise_error: errors[p][0],
                    cycle_error,
                    confidence,
                    seconds,
                    transfer: eval::transfer_errors(&shapes[a], &shapes[b], &functions[a], &functions[b], &m),
                }
            })
            .collect();
        let err: Vec<f64> = pairs.iter().map(|p| p.error).collect();
        let (sc, sy) = if r == 0 {
            (f64::NAN, f64::NAN)
        } else {
            let conf: Vec<f64> = pairs.iter().map(|p| -p.confidence.unwrap_or(0.0)).collect();
            let cy: Vec<f64> = pairs.iter().map(|p| p.cycle_error.unwrap_or(0.0)).collect();
            (eval::spearman(&conf, &err), eval::spearman(&cy, &err))
        };
        let summary = row_summary(&pairs, &subsets);
        rows.push(RowResult {
            name: name.to_string(),
            summary,
            pairs,
            triplet_cycle_error: cyc(&images),
            triplets: triplets.len(),
            add_seconds: match r {
                1 => grown.add_seconds.clone(),
                3 => resynced.add_seconds.clone(),
                _ => Vec::new(),
            },
            add_solve_seconds: match r {
                1 => grown.add_solve_seconds.clone(),
                3 => resynced.add_solve_seconds.clone(),
                _ => Vec::new(),
            },
            sync_seconds: match r {
                1 => grown.core_seconds,
                2 => synced.seconds,
                3 => resynced.core_seconds,
                _ => 0.0,
            },
            spearman_confidence: sc,
            spearman_cycle: sy,
        });
        if let Some(row) = rows.last_mut() {
            let core = c.core.min(shapes.len());
            let at = |n: usize| n.saturating_sub(core).max(1);
            let last = shapes.len().min(100);
            let w = |v: &[f64], n: usize| report::window(v, at(n), 2);
            let (a10, alast) = (w(&row.add_seconds, 10), w(&row.add_seconds, last));
            let ratio = match (a10, alast) {
                (Some(x), Some(y)) if x > 0.0 => Some(y / x),
                _ => None,
            };
            row.summary["add"] = json!({
                "mean_seconds": crate::common::mean(&row.add_seconds), "ratio": ratio,
                "add_10": a10, "add_last": alast,
                "solve_10": w(&row.add_solve_seconds, 10), "solve_last": w(&row.add_solve_seconds, last),
            });
        }
        exp.progress(&format!(
            "{} {name}: mean {:.4}, median {:.4}, above 0.1: {}",
            c.label,
            crate::common::mean(&err),
            report::median(&err),
            err.iter().filter(|&&e| e > 0.1).count()
        ));
    }
    let hg13 = if c.hg13_samples > 0 {
        let samples = hg13::Samples::new(&shapes, c.hg13_samples)?;
        let h = hg13::run(&shapes, &samples, &graph, &maps, &tests, config.hg13_iterations)?;
        let collection: Vec<f64> = tests
            .iter()
            .enumerate()
            .map(|(p, &(a, b))| {
                let images: Vec<usize> = samples.vertices[a].iter().map(|&v| sync_maps[p].0[v]).collect();
                samples.error(&shapes, b, &images)
            })
            .collect();
        exp.progress(&format!(
            "{} HG13 ({} samples, M = {}): {:.1} s, mean {:.4} (input {:.4}, collection {:.4})",
            c.label,
            c.hg13_samples,
            h.size,
            h.seconds,
            crate::common::mean(&h.errors.iter().map(|e| e.0).collect::<Vec<_>>()),
            crate::common::mean(&h.errors.iter().map(|e| e.1).collect::<Vec<_>>()),
            crate::common::mean(&collection)
        ));
        let hg13: Vec<f64> = h.errors.iter().map(|e| e.0).collect();
        let input: Vec<f64> = h.errors.iter().map(|e| e.1).collect();
        let summary = json!({ "hg13": error_summary(&hg13), "input_mean": crate::common::mean(&input),
            "collection_mean": crate::common::mean(&collection) });
        Some(Hg13Row {
            samples: c.hg13_samples,
            size: h.size,
            iterations: h.iterations,
            converged: h.converged,
            seconds: h.seconds,
            hg13,
            input,
            collection,
            summary,
        })
    } else {
        None
    };
    Ok(CollectionResult {
        label: c.label.clone(),
        dataset: c.dataset.clone(),
        members: shapes.len(),
        edges: graph.len(),
        core: c.core.min(shapes.len()),
        pairwise_seconds,
        hg13,
        failed_edges: failed.len(),
        failed_edges_downweighted: downweighted,
        speed_up: pairwise_seconds
            / crate::common::mean(&rows[2].pairs.iter().map(|p| p.seconds).collect::<Vec<_>>()).max(1e-9),
        rows,
        subsets,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("collection");
    }
}
