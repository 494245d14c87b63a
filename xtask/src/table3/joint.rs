//! Table 3, joint maps: HG13 (`modlat-sync`) against the latent method on
//! the same shapes and the same sampled points.
//!
//! Protocol: the first n shapes of one dataset whose `corres/<name>.vts`
//! lines correspond across all shapes (FAUST 5k). `samples` landmark lines
//! are chosen by farthest-point sampling (Dijkstra on the edge graph of the
//! first shape), so sample a of every shape is the same body point and the
//! true map between samples is the identity. Distances between samples
//! (Dijkstra, divided by √area) score every map: the error of a map is the
//! mean over samples of the distance from the image to the true sample.
//! * Initial maps (HG13's input), every ordered pair: nearest neighbour in
//!   descriptor space among the samples of the target (the descriptor pool,
//!   scales resolved on the first shape).
//! * HG13: the initial maps of all n(n−1) ordered pairs synchronised
//!   ([`modlat_sync::SyncProblem`], ADMM on the `n·m × n·m` block matrix),
//!   rounded per row.
//! * Ours: one module per shape on the same pool, efficient transport of `m`
//!   probe functions for every ordered pair — the negated geodesic distance
//!   to sample a (`probe = "distance"`) or a bump `exp(−(d(x, s_a)/w)²)`,
//!   `w = width · √area` (`"bump"`); the image of sample a is the target
//!   sample b whose own probe is nearest the transported probe of a
//!   (squared differences at the target's samples).
//!
//! * Collection (with `network` set): the same shapes as one collection of
//!   modlat-network (docs/method.md §12) — the map graph of their
//!   signatures, the façade's default pairwise point map on every edge, the
//!   joint solve ([`modlat::consistent::sync`]); the image of sample a is the
//!   nearest vertex of the target in the latent embedding, snapped to the
//!   target's nearest sample (geodesically) for the score HG13 gets, and
//!   scored unsnapped beside it.
//!
//! Times: HG13 = initial maps + solve; ours = modules + pair set-ups (the
//! paper's Table 3 quantity) and, beside it, + the transports of the bumps;
//! collection = the pairwise maps of the graph on the first n shapes (wall
//! time as a collection grows: the edges new at n are computed at n, in
//! parallel, and added to the time of the previous size) + the joint solve
//! + the maps of every ordered pair at the samples.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use modlat::consistent::{Edge, MemberShape, NetworkOptions};
use modlat::pointmap::PointMapOptions;
use modlat::{MethodConfig, Transfer};
use modlat_descriptors::DescriptorSpec;
use modlat_geodesic::EdgeGraph;
use modlat_latent::{ShapeModule, TransportMode, Transporter};
use modlat_sync::{SyncOptions, SyncProblem};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::common::{Experiment, Shape, load_shapes};
use crate::method::{build_module, check};

/// Parameters of the joint-map comparison (`[full.joint]` of `xtask/config/table3.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Dataset directory (every `.vts` line corresponds across shapes).
    pub dataset: String,
    /// Collection sizes n.
    pub sizes: Vec<usize>,
    /// Sampled points per shape (m).
    pub samples: usize,
    /// Eigenpairs per shape.
    pub k_spectrum: usize,
    /// Descriptor pool: the initial maps' descriptors and our training descriptors.
    pub descriptors: String,
    /// Functions transported to locate a sample: `"distance"` (the negated
    /// geodesic distance to the sample / √area) or `"bump"` (`exp(−(d/w)²)`,
    /// `w = width · √area`).
    pub probe: String,
    /// Bump width as a fraction of √area (probe `"bump"`).
    pub width: f64,
    /// HG13's λ, iteration cap and tolerance.
    pub lambda: f64,
    /// ADMM iteration cap.
    pub max_iterations: usize,
    /// ADMM relative tolerance.
    pub tolerance: f64,
    /// Threads of HG13's eigendecomposition (1: sequential).
    pub threads: usize,
    /// Method options of our side.
    #[serde(default)]
    pub method: MethodConfig,
    /// The collection's latent bases (absent: the collection is not run).
    #[serde(default)]
    pub network: Option<NetworkOptions>,
}

/// The collection's numbers at one size.
#[derive(Debug, Clone, Serialize)]
pub struct CollectionCell {
    /// Edges of the map graph on the first n shapes.
    pub edges: usize,
    /// Wall seconds of their pairwise maps (cumulative over the sizes).
    pub maps_seconds: f64,
    pub sync_seconds: f64,
    /// Maps of every ordered pair at the samples.
    pub pairs_seconds: f64,
    pub total: f64,
    /// Error with images snapped to the target's samples (HG13's convention).
    pub error: f64,
    /// Error of the unsnapped vertex images.
    pub error_vertex: f64,
    /// Error of the graph's pairwise maps themselves (at the samples, snapped), over the edges.
    pub error_edges: f64,
    /// `hg13_total / total`.
    pub hg13_over_collection: f64,
}

/// One collection size.
#[derive(Debug, Clone, Serialize)]
pub struct JointRow {
    pub n: usize,
    pub pairs: usize,
    /// `M = n · m`.
    pub block_size: usize,
    pub initial_seconds: f64,
    pub hg13_solve_seconds: f64,
    pub hg13_total: f64,
    pub hg13_iterations: usize,
    pub hg13_converged: bool,
    pub ours_modules_seconds: f64,
    pub ours_setup_seconds: f64,
    pub ours_transport_seconds: f64,
    /// Modules + pair set-ups.
    pub ours_total: f64,
    /// Modules + set-ups + transports of the bumps.
    pub ours_with_maps: f64,
    pub error_initial: f64,
    pub error_hg13: f64,
    pub error_ours: f64,
    /// Rows HG13 left unmatched (scored with the initial map's image).
    pub hg13_unmatched: usize,
    /// `hg13_total / ours_total`.
    pub hg13_over_ours: f64,
    /// The collection (when configured).
    pub collection: Option<CollectionCell>,
}

struct Sampled {
    /// Sample vertices.
    vertices: Vec<usize>,
    /// Distances between samples / √area (row: true sample, column: image).
    between: Mat<f64>,
    /// The bumps, |V| × m.
    bumps: Mat<f64>,
    /// Descriptor rows at the samples, m × N.
    rows: Mat<f64>,
    /// The pool on all vertices (training descriptors of the module).
    pool: Mat<f64>,
    /// Distances from every vertex to every sample / √area, |V| × m.
    to_samples: Mat<f64>,
}

/// Runs every size; returns the rows.
pub fn run(exp: &Experiment, config: &JointConfig) -> Result<Vec<JointRow>> {
    let n_max = config.sizes.iter().copied().max().unwrap_or(0);
    let dir = exp.data.join(&config.dataset);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "off"))
        .collect();
    paths.sort();
    paths.truncate(n_max);
    if paths.len() < n_max || n_max < 2 {
        bail!("{}: {} shapes for n = {n_max}", config.dataset, paths.len());
    }
    let shapes = load_shapes(exp, &paths, config.k_spectrum)?;
    let landmarks: Vec<Vec<usize>> = shapes
        .iter()
        .map(|s| {
            let v = modlat_io::read_index_map(&dir.join("corres").join(format!("{}.vts", s.name())))?;
            if let Some(bad) = v.iter().find(|&&x| x >= s.mesh().n_vertices()) {
                bail!("{}: landmark {bad} beyond {} vertices", s.name(), s.mesh().n_vertices());
            }
            Ok(v)
        })
        .collect::<Result<_>>()?;
    let lines = farthest_lines(&shapes[0], &landmarks[0], config.samples)?;
    let spec: DescriptorSpec = config.descriptors.parse().with_context(|| format!("spec {:?}", config.descriptors))?;
    let resolved = spec.resolve(&shapes[0].input())?;
    let sampled: Vec<Sampled> = shapes
        .par_iter()
        .zip(&landmarks)
        .map(|(s, lm)| sample(s, lm, &lines, &resolved, config))
        .collect::<Result<_>>()?;
    exp.progress(&format!("joint: {} shapes, {} samples each", shapes.len(), lines.len()));
    let mut method = check(&config.method)?;
    method.transport.mode = TransportMode::Efficient;
    let m = lines.len();
    let mut net = match &config.network {
        Some(options) => Some(Grown::new(exp, &paths[..n_max], options)?),
        None => None,
    };
    let mut rows = Vec::new();
    for &n in &config.sizes {
        let pairs: Vec<(usize, usize)> =
            (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect();
        // Initial maps: nearest descriptor row among the target's samples.
        let t0 = Instant::now();
        let initial: Vec<Vec<usize>> =
            pairs.par_iter().map(|&(i, j)| nearest_rows(&sampled[i].rows, &sampled[j].rows)).collect();
        let initial_seconds = t0.elapsed().as_secs_f64();
        // HG13.
        let t0 = Instant::now();
        let mut problem = SyncProblem::new(vec![m; n])?;
        for (&(i, j), map) in pairs.iter().zip(&initial) {
            problem.add_map(i, j, &map.iter().map(|&b| Some(b)).collect::<Vec<_>>())?;
        }
        let options = SyncOptions {
            lambda: config.lambda,
            max_iterations: config.max_iterations,
            tolerance: config.tolerance,
            threads: config.threads,
            ..Default::default()
        };
        let solved = problem.solve(&options)?;
        let hg13_solve_seconds = t0.elapsed().as_secs_f64();
        let mut unmatched = 0;
        let hg13: Vec<Vec<usize>> = pairs
            .iter()
            .zip(&initial)
            .map(|(&(i, j), init)| {
                solved
                    .map(i, j)
                    .iter()
                    .zip(init)
                    .map(|(b, &fallback)| {
                        b.unwrap_or_else(|| {
                            unmatched += 1;
                            fallback
                        })
                    })
                    .collect()
            })
            .collect();
        // Ours.
        let t0 = Instant::now();
        let modules: Vec<ShapeModule> = (0..n)
            .into_par_iter()
            .map(|i| Ok(build_module(&method, shapes[i].name(), &config.descriptors, sampled[i].pool.as_ref())?.0))
            .collect::<Result<_>>()?;
        let ours_modules_seconds = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        pairs.par_iter().try_for_each(|&(i, j)| -> Result<()> {
            Transporter::new(&modules[i], &modules[j], &method.transport)?;
            Ok(())
        })?;
        let ours_setup_seconds = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let ours: Vec<Vec<usize>> = pairs
            .par_iter()
            .map(|&(i, j)| {
                let moved =
                    modlat::transfer(&modules[i], &modules[j], &method)?.transfer(sampled[i].bumps.as_ref())?.values;
                // Match the transported probe of sample a with the target's own
                // probes, compared at the target's samples.
                let (sv, own) = (&sampled[j].vertices, &sampled[j].bumps);
                let gap =
                    |a: usize, b: usize| (0..m).map(|x| (moved[(sv[x], a)] - own[(sv[x], b)]).powi(2)).sum::<f64>();
                Ok((0..m).map(|a| (0..m).min_by(|&x, &y| gap(a, x).total_cmp(&gap(a, y))).unwrap_or(0)).collect())
            })
            .collect::<Result<_>>()?;
        let ours_transport_seconds = t0.elapsed().as_secs_f64();
        let error = |maps: &[Vec<usize>]| -> f64 {
            let total: f64 = pairs
                .iter()
                .zip(maps)
                .map(|(&(_, j), map)| map.iter().enumerate().map(|(a, &b)| sampled[j].between[(a, b)]).sum::<f64>())
                .sum();
            total / (pairs.len() * m) as f64
        };
        let collection = match net.as_mut() {
            Some(g) => Some(g.cell(exp, n, &sampled, initial_seconds + hg13_solve_seconds)?),
            None => None,
        };
        let row = JointRow {
            n,
            pairs: pairs.len(),
            block_size: n * m,
            initial_seconds,
            hg13_solve_seconds,
            hg13_total: initial_seconds + hg13_solve_seconds,
            hg13_iterations: solved.report.iterations,
            hg13_converged: solved.report.converged,
            ours_modules_seconds,
            ours_setup_seconds,
            ours_transport_seconds,
            ours_total: ours_modules_seconds + ours_setup_seconds,
            ours_with_maps: ours_modules_seconds + ours_setup_seconds + ours_transport_seconds,
            error_initial: error(&initial),
            error_hg13: error(&hg13),
            error_ours: error(&ours),
            hg13_unmatched: unmatched,
            hg13_over_ours: (initial_seconds + hg13_solve_seconds)
                / (ours_modules_seconds + ours_setup_seconds).max(1e-9),
            collection,
        };
        exp.progress(&format!(
            "joint n = {n:2}: HG13 {:.3} s ({} it.{}), ours {:.3} s (+ maps {:.3} s); error initial {:.4}, HG13 {:.4}, ours {:.4}",
            row.hg13_total,
            row.hg13_iterations,
            if row.hg13_converged { "" } else { ", not converged" },
            row.ours_total,
            row.ours_with_maps,
            row.error_initial,
            row.error_hg13,
            row.error_ours
        ));
        if let Some(c) = &row.collection {
            exp.progress(&format!(
                "joint n = {n:2}: collection {:.1} s ({} edges: maps {:.1} s, sync {:.1} s), error {:.4} (vertex {:.4}, its edges {:.4})",
                c.total, c.edges, c.maps_seconds, c.sync_seconds, c.error, c.error_vertex, c.error_edges
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The collection as it grows over the sizes: members, the graph on all of
/// them, the pairwise maps computed so far and their wall time.
struct Grown {
    shapes: Vec<Shape>,
    members: Vec<MemberShape>,
    graph: Vec<(usize, usize)>,
    maps: std::collections::BTreeMap<(usize, usize), Vec<usize>>,
    maps_seconds: f64,
    options: NetworkOptions,
    pairwise: PointMapOptions,
}

impl Grown {
    fn new(exp: &Experiment, paths: &[PathBuf], options: &NetworkOptions) -> Result<Self> {
        options.check()?;
        let pairwise = PointMapOptions::default();
        let basis = modlat::network::BasisOptions { network: *options, pairwise: pairwise.clone() };
        let shapes = load_shapes(exp, paths, basis.stored_eigenpairs())?;
        let members: Vec<MemberShape> = shapes.iter().map(modlat::network::member_shape).collect::<Result<_, _>>()?;
        let signatures: Vec<Vec<f64>> = members.iter().map(MemberShape::signature).collect();
        let graph = modlat::consistent::map_graph(&signatures, options.near, options.spread);
        Ok(Self { shapes, members, graph, maps: Default::default(), maps_seconds: 0.0, options: *options, pairwise })
    }

    /// The collection of the first n shapes, scored on the samples.
    fn cell(&mut self, exp: &Experiment, n: usize, sampled: &[Sampled], hg13_total: f64) -> Result<CollectionCell> {
        let edges_n: Vec<(usize, usize)> = self.graph.iter().copied().filter(|&(a, b)| a < n && b < n).collect();
        let new: Vec<(usize, usize)> = edges_n.iter().copied().filter(|e| !self.maps.contains_key(e)).collect();
        let t0 = Instant::now();
        let computed: Vec<((usize, usize), Vec<usize>)> = new
            .par_iter()
            .map(|&(a, b)| {
                let (map, _) = modlat::network::pairwise(&self.shapes[a], &self.shapes[b], &self.pairwise)
                    .with_context(|| format!("pairwise map {} -> {}", self.shapes[a].name(), self.shapes[b].name()))?;
                Ok(((a, b), map.images().to_vec()))
            })
            .collect::<Result<_>>()?;
        self.maps_seconds += t0.elapsed().as_secs_f64();
        self.maps.extend(computed);
        exp.progress(&format!("joint n = {n:2}: {} pairwise maps ({} new)", edges_n.len(), new.len()));
        let edges: Vec<Edge> =
            edges_n.iter().map(|&(a, b)| Edge { from: a, to: b, map: self.maps[&(a, b)].clone() }).collect();
        let members: Vec<&MemberShape> = self.members[..n].iter().collect();
        let t0 = Instant::now();
        let synced = modlat::consistent::sync(&members, &edges, &self.options)?;
        let sync_seconds = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let embedded: Vec<Mat<f64>> = (0..n)
            .into_par_iter()
            .map(|i| modlat::consistent::embedding(&self.members[i], synced.bases[i].as_ref()))
            .collect();
        let pairs: Vec<(usize, usize)> =
            (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect();
        let images: Vec<Vec<usize>> = pairs
            .par_iter()
            .map(|&(i, j)| {
                let e = &embedded[i];
                let queries = Mat::from_fn(sampled[i].vertices.len(), e.ncols(), |a, c| e[(sampled[i].vertices[a], c)]);
                Ok(modlat::fmap::nearest_rows(queries.as_ref(), embedded[j].as_ref())?)
            })
            .collect::<Result<_>>()?;
        let pairs_seconds = t0.elapsed().as_secs_f64();
        // Scores: snapped to the target's nearest sample, and unsnapped.
        let snap = |j: usize, v: usize| -> usize {
            let d = &sampled[j].to_samples;
            (0..d.ncols()).min_by(|&x, &y| d[(v, x)].total_cmp(&d[(v, y)])).unwrap_or(0)
        };
        let (mut snapped, mut vertex, mut count) = (0.0, 0.0, 0usize);
        for (&(_, j), img) in pairs.iter().zip(&images) {
            for (a, &v) in img.iter().enumerate() {
                snapped += sampled[j].between[(a, snap(j, v))];
                vertex += sampled[j].to_samples[(v, a)];
                count += 1;
            }
        }
        let (mut on_edges, mut edge_count) = (0.0, 0usize);
        for &(i, j) in &edges_n {
            let map = &self.maps[&(i, j)];
            for (a, &s) in sampled[i].vertices.iter().enumerate() {
                on_edges += sampled[j].between[(a, snap(j, map[s]))];
                edge_count += 1;
            }
        }
        let total = self.maps_seconds + sync_seconds + pairs_seconds;
        Ok(CollectionCell {
            edges: edges_n.len(),
            maps_seconds: self.maps_seconds,
            sync_seconds,
            pairs_seconds,
            total,
            error: snapped / count.max(1) as f64,
            error_vertex: vertex / count.max(1) as f64,
            error_edges: on_edges / edge_count.max(1) as f64,
            hg13_over_collection: hg13_total / total.max(1e-9),
        })
    }
}

/// Farthest-point sampling of `count` landmark lines on `shape` (Dijkstra on its edge graph), from line 0.
fn farthest_lines(shape: &Shape, landmarks: &[usize], count: usize) -> Result<Vec<usize>> {
    if count == 0 || count > landmarks.len() {
        bail!("{} samples asked, {} landmarks", count, landmarks.len());
    }
    let graph = EdgeGraph::new(shape.mesh());
    let mut lines = vec![0];
    let mut nearest = graph.distances(landmarks[0])?;
    while lines.len() < count {
        let Some(next) = (0..landmarks.len()).max_by(|&a, &b| nearest[landmarks[a]].total_cmp(&nearest[landmarks[b]]))
        else {
            break;
        };
        let d = graph.distances(landmarks[next])?;
        for (x, y) in nearest.iter_mut().zip(&d) {
            *x = x.min(*y);
        }
        lines.push(next);
    }
    Ok(lines)
}

fn sample(
    shape: &Shape,
    landmarks: &[usize],
    lines: &[usize],
    spec: &modlat_descriptors::ResolvedSpec,
    config: &JointConfig,
) -> Result<Sampled> {
    let vertices: Vec<usize> = lines.iter().map(|&l| landmarks[l]).collect();
    let scale = shape.mesh().total_area().sqrt();
    let d = EdgeGraph::new(shape.mesh()).distances_from_each(&vertices)?;
    let m = vertices.len();
    let between = Mat::from_fn(m, m, |a, b| d[(vertices[b], a)] / scale);
    let w = config.width * scale;
    let bumps = match config.probe.as_str() {
        "distance" => Mat::from_fn(d.nrows(), m, |v, a| -d[(v, a)] / scale),
        "bump" => Mat::from_fn(d.nrows(), m, |v, a| (-(d[(v, a)] / w).powi(2)).exp()),
        other => bail!("probe {other:?} is neither \"distance\" nor \"bump\""),
    };
    let pool = shape.descriptors(spec)?.normalized_min_max()?.values;
    let rows = Mat::from_fn(m, pool.ncols(), |a, c| pool[(vertices[a], c)]);
    let to_samples = Mat::from_fn(d.nrows(), m, |v, a| d[(v, a)] / scale);
    Ok(Sampled { vertices, between, bumps, rows, pool, to_samples })
}

/// For every row of `from`, the nearest row of `to` (Euclidean).
fn nearest_rows(from: &Mat<f64>, to: &Mat<f64>) -> Vec<usize> {
    (0..from.nrows())
        .map(|a| {
            let dist = |b: usize| (0..from.ncols()).map(|c| (from[(a, c)] - to[(b, c)]).powi(2)).sum::<f64>();
            (0..to.nrows()).min_by(|&x, &y| dist(x).total_cmp(&dist(y))).unwrap_or(0)
        })
        .collect()
}
