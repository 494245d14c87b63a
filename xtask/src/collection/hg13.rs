//! HG13 (Huang & Guibas 2013, `modlat_sync`) on the collection's map graph,
//! on sampled points: `m` landmark lines by farthest-point sampling of the
//! first member's landmarks (so sample i is the same body point on every
//! member and the true map between samples is the identity), every edge's
//! pairwise map restricted to the samples and snapped to the target's
//! sample nearest (Dijkstra) the image, synchronised, rounded. Scored at
//! the samples: the Dijkstra distance from the image sample to the true
//! sample, over √area; beside it, on the same samples, the input maps
//! snapped the same way and the collection's maps (not snapped).

use std::time::Instant;

use anyhow::Result;
use faer::Mat;
use modlat_geodesic::EdgeGraph;
use modlat_sync::{SyncOptions, SyncProblem};
use rayon::prelude::*;

use super::data::Loaded;

/// Samples and their distances on every member.
pub struct Samples {
    /// Per member, its sample vertices (m).
    pub vertices: Vec<Vec<usize>>,
    /// Per member, |V| × m Dijkstra distances from its samples.
    pub distances: Vec<Mat<f64>>,
}

impl Samples {
    pub fn new(shapes: &[Loaded], m: usize) -> Result<Self> {
        let first = &shapes[0];
        let pos: Vec<[f64; 3]> = first.landmarks.iter().map(|&v| first.shape.mesh().positions()[v]).collect();
        let lines = modlat::consistent::farthest_points(&pos, m);
        let vertices: Vec<Vec<usize>> =
            shapes.iter().map(|s| lines.iter().map(|&l| s.landmarks[l]).collect()).collect();
        let distances = shapes
            .par_iter()
            .zip(&vertices)
            .map(|(s, v)| Ok(EdgeGraph::new(s.shape.mesh()).distances_from_each(v)?))
            .collect::<Result<_>>()?;
        Ok(Self { vertices, distances })
    }

    /// The sample of member `b` nearest vertex `v`.
    pub fn snap(&self, b: usize, v: usize) -> usize {
        let d = &self.distances[b];
        (0..d.ncols()).min_by(|&x, &y| d[(v, x)].total_cmp(&d[(v, y)])).unwrap_or(0)
    }

    /// Mean over samples i of `d_b(vertex_i, sample i) / √area` for the images `vertex_i` on b.
    pub fn error(&self, shapes: &[Loaded], b: usize, images: &[usize]) -> f64 {
        let scale = shapes[b].shape.mesh().total_area().sqrt();
        images.iter().enumerate().map(|(i, &v)| self.distances[b][(v, i)]).sum::<f64>() / images.len() as f64 / scale
    }
}

/// HG13's result on the evaluated pairs.
pub struct Hg13 {
    /// Per evaluated pair: error of HG13, of the snapped pairwise map.
    pub errors: Vec<(f64, f64)>,
    pub seconds: f64,
    pub iterations: usize,
    pub converged: bool,
    pub size: usize,
}

/// Runs HG13 on the graph's maps and scores the evaluated pairs.
pub fn run(
    shapes: &[Loaded],
    samples: &Samples,
    edges: &[(usize, usize)],
    maps: &super::data::Maps,
    tests: &[(usize, usize)],
    iterations: usize,
) -> Result<Hg13> {
    let m = samples.vertices[0].len();
    let t0 = Instant::now();
    let mut problem = SyncProblem::new(vec![m; shapes.len()])?;
    let snapped = |a: usize, b: usize, map: &[usize]| -> Vec<usize> {
        samples.vertices[a].iter().map(|&v| samples.snap(b, map[v])).collect()
    };
    for &(a, b) in edges {
        let map = &maps[&(a, b)].0;
        let s: Vec<Option<usize>> = snapped(a, b, map).into_iter().map(Some).collect();
        problem.add_map(a, b, &s)?;
    }
    let options = SyncOptions { max_iterations: iterations, ..SyncOptions::default() };
    let solved = problem.solve(&options)?;
    let seconds = t0.elapsed().as_secs_f64();
    let errors = tests
        .iter()
        .map(|&(a, b)| {
            let input_snapped = snapped(a, b, &maps[&(a, b)].0);
            // A sample HG13 leaves unmatched keeps its input image.
            let hg: Vec<usize> = solved
                .map(a, b)
                .into_iter()
                .zip(&input_snapped)
                .map(|(j, &fallback)| samples.vertices[b][j.unwrap_or(fallback)])
                .collect();
            let input: Vec<usize> = input_snapped.into_iter().map(|j| samples.vertices[b][j]).collect();
            (samples.error(shapes, b, &hg), samples.error(shapes, b, &input))
        })
        .collect();
    Ok(Hg13 {
        errors,
        seconds,
        iterations: solved.report.iterations,
        converged: solved.report.converged,
        size: solved.report.size,
    })
}
