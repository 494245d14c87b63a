//! Dijkstra on the edge graph of a mesh: exact shortest paths along edges,
//! an upper bound of the geodesic distance that converges under refinement.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use faer::Mat;
use modlat_mesh::{TriMesh, norm, sub, vertex_neighbors};
use rayon::prelude::*;

use crate::GeodesicError;

/// The edge graph of a mesh in compressed form: the neighbours of vertex `v`
/// are `neighbors[offsets[v]..offsets[v + 1]]`, with the Euclidean edge
/// lengths beside them.
#[derive(Debug, Clone)]
pub struct EdgeGraph {
    offsets: Vec<usize>,
    neighbors: Vec<usize>,
    lengths: Vec<f64>,
}

/// A heap entry ordered by smallest distance first.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    distance: f64,
    vertex: usize,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.distance.total_cmp(&self.distance).then_with(|| other.vertex.cmp(&self.vertex))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl EdgeGraph {
    /// The graph of the face edges of `mesh`, weighted by edge length.
    pub fn new(mesh: &TriMesh) -> Self {
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let p = mesh.positions();
        let mut offsets = Vec::with_capacity(nb.len() + 1);
        offsets.push(0);
        let (mut neighbors, mut lengths) = (Vec::new(), Vec::new());
        for (v, list) in nb.iter().enumerate() {
            for &w in list {
                neighbors.push(w);
                lengths.push(norm(sub(p[v], p[w])));
            }
            offsets.push(neighbors.len());
        }
        Self { offsets, neighbors, lengths }
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.offsets.len() - 1
    }

    fn check(&self, vertices: &[usize], what: &'static str) -> Result<(), GeodesicError> {
        let n_vertices = self.n_vertices();
        match vertices.iter().find(|&&v| v >= n_vertices) {
            Some(&vertex) => Err(GeodesicError::VertexOutOfRange { what, vertex, n_vertices }),
            None => Ok(()),
        }
    }

    /// Runs Dijkstra from `sources` (all at distance 0) and stops once every
    /// vertex with `wanted[v]` is settled (or, with `wanted` empty, when the
    /// heap is empty). Unreached vertices keep `f64::INFINITY`.
    fn run(&self, sources: &[usize], stop_after: Option<&[usize]>) -> Vec<f64> {
        let n = self.n_vertices();
        let mut dist = vec![f64::INFINITY; n];
        let mut settled = vec![false; n];
        let mut heap = BinaryHeap::with_capacity(64);
        for &s in sources {
            dist[s] = 0.0;
            heap.push(Entry { distance: 0.0, vertex: s });
        }
        let mut pending = match stop_after {
            Some(targets) => {
                let mut wanted = vec![false; n];
                let mut count = 0;
                for &t in targets {
                    if !wanted[t] {
                        wanted[t] = true;
                        count += 1;
                    }
                }
                Some((wanted, count))
            }
            None => None,
        };
        while let Some(Entry { distance, vertex }) = heap.pop() {
            if settled[vertex] {
                continue;
            }
            settled[vertex] = true;
            if let Some((wanted, count)) = pending.as_mut() {
                if wanted[vertex] {
                    *count -= 1;
                    if *count == 0 {
                        break;
                    }
                }
            }
            for e in self.offsets[vertex]..self.offsets[vertex + 1] {
                let w = self.neighbors[e];
                let d = distance + self.lengths[e];
                if d < dist[w] {
                    dist[w] = d;
                    heap.push(Entry { distance: d, vertex: w });
                }
            }
        }
        dist
    }

    /// Edge-graph distances from `source` to every vertex (|V| entries;
    /// `f64::INFINITY` on other connected components).
    pub fn distances(&self, source: usize) -> Result<Vec<f64>, GeodesicError> {
        self.distances_from_set(&[source])
    }

    /// Distances to the nearest of `sources` (a multi-source Dijkstra), |V| entries.
    pub fn distances_from_set(&self, sources: &[usize]) -> Result<Vec<f64>, GeodesicError> {
        if sources.is_empty() {
            return Err(GeodesicError::NoSources);
        }
        self.check(sources, "sources")?;
        Ok(self.run(sources, None))
    }

    /// Distances from `source` to each of `targets` (in their order); the
    /// search stops as soon as every target is settled, so close targets are
    /// cheap. This is how point-map errors are evaluated: from each true
    /// landmark to the vertices the methods mapped it to.
    pub fn distances_to(&self, source: usize, targets: &[usize]) -> Result<Vec<f64>, GeodesicError> {
        self.check(&[source], "source")?;
        self.check(targets, "targets")?;
        if targets.is_empty() {
            return Ok(Vec::new());
        }
        let dist = self.run(&[source], Some(targets));
        Ok(targets.iter().map(|&t| dist[t]).collect())
    }

    /// Distances from each of `sources` separately: a |V| × s matrix whose
    /// column `l` holds the distances from `sources[l]` (e.g. from a set of
    /// landmarks). Sources run in parallel (rayon).
    pub fn distances_from_each(&self, sources: &[usize]) -> Result<Mat<f64>, GeodesicError> {
        self.check(sources, "sources")?;
        let columns: Vec<Vec<f64>> = sources.par_iter().map(|&s| self.run(&[s], None)).collect();
        Ok(Mat::from_fn(self.n_vertices(), sources.len(), |i, l| columns[l][i]))
    }
}

/// One-shot edge-graph distances from the nearest of `sources` (|V| entries).
pub fn dijkstra(mesh: &TriMesh, sources: &[usize]) -> Result<Vec<f64>, GeodesicError> {
    EdgeGraph::new(mesh).distances_from_set(sources)
}
