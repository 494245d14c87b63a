//! [`MemberShape`]: what the network needs of one member — its first
//! Laplace–Beltrami eigenpairs, lumped mass and vertex positions — and the
//! per-shape quantities built from it alone: farthest-point samples and the
//! shape-level signature that chooses a new member's neighbours.

use faer::{Mat, MatRef};

use crate::NetworkError;

/// One member's spectral data: `evecs` (|V| × K, M-orthonormal), `evals`
/// (K, ascending), the lumped mass diagonal and the vertex positions (the
/// farthest-point samples and the round-trip confidence are Euclidean).
#[derive(Debug, Clone, PartialEq)]
pub struct MemberShape {
    /// Eigenvectors, |V| × K.
    pub evecs: Mat<f64>,
    /// Eigenvalues, K, ascending.
    pub evals: Vec<f64>,
    /// Lumped mass diagonal, |V|.
    pub mass: Vec<f64>,
    /// Vertex positions, |V|.
    pub positions: Vec<[f64; 3]>,
}

/// Eigenvalues in the shape-level signature (docs/method.md §12).
pub const SIGNATURE_EIGENVALUES: usize = 30;

impl MemberShape {
    /// Checks the sizes agree and the values are finite.
    pub fn new(
        evecs: Mat<f64>,
        evals: Vec<f64>,
        mass: Vec<f64>,
        positions: Vec<[f64; 3]>,
    ) -> Result<Self, NetworkError> {
        let n = evecs.nrows();
        if mass.len() != n || positions.len() != n || evals.len() != evecs.ncols() {
            return Err(NetworkError::Shape {
                what: format!(
                    "a member has {n} x {} eigenvectors, {} eigenvalues, {} masses and {} positions",
                    evecs.ncols(),
                    evals.len(),
                    mass.len(),
                    positions.len()
                ),
            });
        }
        if n == 0 || evals.is_empty() {
            return Err(NetworkError::Shape { what: "a member needs vertices and eigenpairs".into() });
        }
        let finite = evals.iter().chain(&mass).all(|v| v.is_finite())
            && positions.iter().all(|p| p.iter().all(|v| v.is_finite()))
            && (0..evecs.ncols()).all(|j| evecs.col(j).iter().all(|v| v.is_finite()));
        if !finite {
            return Err(NetworkError::NonFinite { what: "a member's spectrum, mass or positions".into() });
        }
        if mass.iter().any(|&m| m <= 0.0) {
            return Err(NetworkError::Shape { what: "a member's lumped mass has a non-positive entry".into() });
        }
        Ok(Self { evecs, evals, mass, positions })
    }

    /// |V|.
    pub fn n_vertices(&self) -> usize {
        self.evecs.nrows()
    }

    /// Eigenpairs available (K).
    pub fn n_eigen(&self) -> usize {
        self.evals.len()
    }

    /// Total area `Σ m_v`.
    pub fn area(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// The first `k` eigenvectors.
    pub fn basis(&self, k: usize) -> MatRef<'_, f64> {
        self.evecs.as_ref().subcols(0, k)
    }

    /// The shape-level signature ("Shape-DNA", Reuter et al. 2006): the
    /// logarithms of `λ_i · area / (4π i)` for the first
    /// [`SIGNATURE_EIGENVALUES`] non-zero eigenvalues (Weyl's law makes
    /// each ratio about 1), invariant to scale, rigid motions and isometric
    /// deformation. Fewer when the member has fewer eigenpairs.
    pub fn signature(&self) -> Vec<f64> {
        let area = self.area();
        let scale = self.evals.last().copied().unwrap_or(1.0).abs().max(f64::MIN_POSITIVE);
        self.evals
            .iter()
            .filter(|&&l| l > 1e-9 * scale)
            .take(SIGNATURE_EIGENVALUES)
            .enumerate()
            .map(|(i, &l)| (l * area / (4.0 * std::f64::consts::PI * (i + 1) as f64)).ln())
            .collect()
    }

    /// `count` vertices by farthest-point sampling in Euclidean distance,
    /// from vertex 0 (every vertex when `count ≥ |V|`); ties to the smaller
    /// index, so the samples are a function of the positions alone.
    pub fn samples(&self, count: usize) -> Vec<usize> {
        farthest_points(&self.positions, count)
    }
}

/// Farthest-point sampling (see [`MemberShape::samples`]).
pub fn farthest_points(positions: &[[f64; 3]], count: usize) -> Vec<usize> {
    let n = positions.len();
    if count >= n {
        return (0..n).collect();
    }
    let mut chosen = Vec::with_capacity(count);
    let mut dist = vec![f64::INFINITY; n];
    let mut next = 0usize;
    for _ in 0..count {
        chosen.push(next);
        let p = positions[next];
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (v, q) in positions.iter().enumerate() {
            let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d < dist[v] {
                dist[v] = d;
            }
            if dist[v] > best.0 {
                best = (dist[v], v);
            }
        }
        next = best.1;
    }
    chosen
}

/// Distance between two signatures: the mean absolute difference over the
/// entries both have (∞ when they share none).
pub fn signature_distance(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return f64::INFINITY;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / n as f64
}

/// The members an add links a new shape to: the `near` members whose
/// signatures are nearest the new one (ties to the earlier member), then
/// `spread` more taken evenly along the order of addition among the rest,
/// so that the map graph stays connected across groups of similar shapes
/// (e.g. the subjects of FAUST, whose poses share a spectrum). Fewer when
/// the collection is smaller.
pub fn choose_neighbours(new: &[f64], existing: &[Vec<f64>], near: usize, spread: usize) -> Vec<usize> {
    let n = existing.len();
    if near + spread >= n {
        return (0..n).collect();
    }
    let mut order: Vec<(f64, usize)> =
        existing.iter().enumerate().map(|(i, s)| (signature_distance(new, s), i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut chosen: Vec<usize> = order.iter().take(near).map(|&(_, i)| i).collect();
    let rest: Vec<usize> = (0..n).filter(|i| !chosen.contains(i)).collect();
    for t in 0..spread {
        // Evenly spaced positions along the rest, offset by half a step.
        let at = ((2 * t + 1) * rest.len()) / (2 * spread);
        chosen.push(rest[at.min(rest.len() - 1)]);
    }
    chosen.sort_unstable();
    chosen.dedup();
    chosen
}

/// The map graph of members added in order: member t (t ≥ 1) gets an edge
/// `t → j` to every neighbour [`choose_neighbours`] picks among members
/// `0..t` by their signatures.
pub fn map_graph(signatures: &[Vec<f64>], near: usize, spread: usize) -> Vec<(usize, usize)> {
    let mut edges = Vec::new();
    for t in 1..signatures.len() {
        for j in choose_neighbours(&signatures[t], &signatures[..t], near, spread) {
            edges.push((t, j));
        }
    }
    edges
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn farthest_points_on_a_line_take_the_ends_then_the_middle() {
        let p: Vec<[f64; 3]> = (0..11).map(|i| [i as f64, 0.0, 0.0]).collect();
        assert_eq!(farthest_points(&p, 3), vec![0, 10, 5]);
        assert_eq!(farthest_points(&p, 20).len(), 11);
    }

    #[test]
    fn neighbours_take_the_nearest_then_spread_along_the_order() {
        let existing: Vec<Vec<f64>> = (0..10).map(|i| vec![i as f64]).collect();
        // Nearest to 7.2: 7 and 8; the rest 0..=6, 9 (8 members), two spread picks at 2 and 6 of them.
        assert_eq!(choose_neighbours(&[7.2], &existing, 2, 2), vec![2, 6, 7, 8]);
        assert_eq!(choose_neighbours(&[0.0], &existing[..3], 2, 2), vec![0, 1, 2]);
    }
}
