//! Scoring maps in fig7's convention (Dijkstra distance on the target from
//! the image to the true landmark, over √area of the target), the cycle
//! error of map triplets, the function-transfer errors (fig7's bumps, parts
//! and coordinates) and Spearman's rank correlation.

use anyhow::Result;
use faer::Mat;
use modlat_geodesic::EdgeGraph;

use super::data::Loaded;

/// Edge-graph distances from every landmark of a target (f32, |V| per landmark).
pub struct LandmarkDistances {
    values: Vec<f32>,
    n: usize,
    every: usize,
}

impl LandmarkDistances {
    /// One Dijkstra per `every`-th landmark of `shape`.
    pub fn new(shape: &Loaded, every: usize) -> Result<Self> {
        let every = every.max(1);
        let graph = EdgeGraph::new(shape.shape.mesh());
        let n = shape.shape.n_vertices();
        let lines: Vec<usize> = shape.landmarks.iter().step_by(every).copied().collect();
        let mut values = Vec::with_capacity(n * lines.len());
        for chunk in lines.chunks(256) {
            let d = graph.distances_from_each(chunk)?;
            for c in 0..chunk.len() {
                values.extend(d.col(c).iter().map(|&v| v as f32));
            }
        }
        Ok(Self { values, n, every })
    }

    /// Distance from the j-th scored landmark line (line `j · every`) to vertex `v`.
    pub fn get(&self, j: usize, v: usize) -> f64 {
        self.values[j * self.n + v] as f64
    }
}

/// Mean geodesic error / √area of the map `images` (src vertices → tgt vertices).
pub fn map_error(src: &Loaded, tgt: &Loaded, d: &LandmarkDistances, images: &[usize]) -> f64 {
    let scale = tgt.shape.mesh().total_area().sqrt();
    let l = src.landmarks.len().min(tgt.landmarks.len());
    let lines: Vec<usize> = (0..l).step_by(d.every).collect();
    lines.iter().enumerate().map(|(j, &k)| d.get(j, images[src.landmarks[k]])).sum::<f64>() / lines.len() as f64 / scale
}

/// Cycle error of maps a→b, b→c, a→c at the landmarks of a: the mean of
/// `‖x(π_bc(π_ab(v))) − x(π_ac(v))‖ / √area_c` (chordal).
pub fn cycle_error(a: &Loaded, c: &Loaded, ab: &[usize], bc: &[usize], ac: &[usize]) -> f64 {
    let pos = c.shape.mesh().positions();
    let scale = c.shape.mesh().total_area().sqrt();
    let l = a.landmarks.len();
    a.landmarks
        .iter()
        .map(|&v| {
            let (p, q) = (pos[bc[ab[v]]], pos[ac[v]]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / l as f64
        / scale
}

/// fig7's transfer functions of one shape: Gaussian bumps of the Dijkstra
/// distance to `count` evenly spaced landmark lines, and the indicators of
/// their geodesic Voronoi cells.
pub struct Functions {
    pub bumps: Mat<f64>,
    pub parts: Mat<f64>,
}

impl Functions {
    pub fn new(shape: &Loaded, count: usize, sigma: f64) -> Result<Self> {
        let lm = &shape.landmarks;
        let l = count.clamp(1, lm.len().max(1));
        let chosen: Vec<usize> = (0..l).map(|i| lm[i * lm.len() / l]).collect();
        let d = EdgeGraph::new(shape.shape.mesh()).distances_from_each(&chosen)?;
        let sigma = sigma * shape.shape.mesh().total_area().sqrt();
        let n = shape.shape.n_vertices();
        let bumps = Mat::from_fn(n, l, |v, k| (-(d[(v, k)] / sigma).powi(2) / 2.0).exp());
        let cell: Vec<usize> =
            (0..n).map(|v| (0..l).min_by(|&a, &b| d[(v, a)].total_cmp(&d[(v, b)])).unwrap_or(0)).collect();
        let parts = Mat::from_fn(n, l, |v, k| if cell[v] == k { 1.0 } else { 0.0 });
        Ok(Self { bumps, parts })
    }
}

fn relative_l2(mass: &[f64], got: &Mat<f64>, want: &Mat<f64>) -> f64 {
    let per: Vec<f64> = (0..want.ncols())
        .map(|k| {
            let (mut num, mut den) = (0.0, 0.0);
            for (v, m) in mass.iter().enumerate() {
                num += m * (got[(v, k)] - want[(v, k)]).powi(2);
                den += m * want[(v, k)].powi(2);
            }
            (num / den).sqrt()
        })
        .collect();
    per.iter().sum::<f64>() / per.len().max(1) as f64
}

/// fig7's three transfer errors of the target's functions carried to the
/// source along the map src → tgt (`g ∘ π`): bumps, parts (relative `L²(M)`
/// on the source) and coordinates (at the source landmarks against the true
/// images, relative to their spread).
pub fn transfer_errors(src: &Loaded, tgt: &Loaded, fs: &Functions, ft: &Functions, images: &[usize]) -> [f64; 3] {
    let n = images.len();
    let pull = |f: &Mat<f64>| Mat::from_fn(n, f.ncols(), |v, k| f[(images[v], k)]);
    let mass = &src.member.mass;
    let bumps = relative_l2(mass, &pull(&ft.bumps), &fs.bumps);
    let parts = relative_l2(mass, &pull(&ft.parts), &fs.parts);
    let pos = tgt.shape.mesh().positions();
    let total: f64 = src.landmarks.iter().map(|&a| mass[a]).sum();
    let mut centre = [0.0; 3];
    for (&a, &b) in src.landmarks.iter().zip(&tgt.landmarks) {
        for (c, p) in centre.iter_mut().zip(pos[b]) {
            *c += mass[a] * p / total;
        }
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (&a, &b) in src.landmarks.iter().zip(&tgt.landmarks) {
        for x in 0..3 {
            num += mass[a] * (pos[images[a]][x] - pos[b][x]).powi(2);
            den += mass[a] * (pos[b][x] - centre[x]).powi(2);
        }
    }
    [bumps, parts, (num / den).sqrt()]
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for t in i..=j {
            r[idx[t]] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (ties averaged); NaN for fewer than 3 values.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    if x.len() < 3 || x.len() != y.len() {
        return f64::NAN;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    sxy / (sxx * syy).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_and_reversed_orders() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&x, &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Hand-computed: ranks (1,2,3,4) against (2,1,4,3): 1 - 6·4/(4·15) = 0.6.
        assert!((spearman(&x, &[2.0, 1.0, 4.0, 3.0]) - 0.6).abs() < 1e-12);
    }
}
