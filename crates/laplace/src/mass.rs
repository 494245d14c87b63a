//! Mass matrices.

use faer::sparse::Triplet;
use modlat_mesh::{TriMesh, dot, sub};

use crate::{LaplaceError, SparseMat};

/// Which mass matrix to build.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MassKind {
    /// Lumped: a third of the area of every incident face (diagonal).
    #[default]
    Barycentric,
    /// Lumped mixed Voronoi areas (Meyer et al. 2003): Voronoi cells in
    /// non-obtuse triangles, half/quarter of the area in obtuse ones (diagonal).
    Voronoi,
    /// The consistent piecewise-linear (Galerkin) mass: `M_ij = ∫ φ_i φ_j`,
    /// area/6 on the diagonal and area/12 off it, per face (not diagonal).
    Galerkin,
}

impl MassKind {
    /// The lower-case name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MassKind::Barycentric => "barycentric",
            MassKind::Voronoi => "voronoi",
            MassKind::Galerkin => "galerkin",
        }
    }
}

impl std::str::FromStr for MassKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "barycentric" => Ok(MassKind::Barycentric),
            "voronoi" => Ok(MassKind::Voronoi),
            "galerkin" => Ok(MassKind::Galerkin),
            other => Err(format!("unknown mass kind {other:?} (barycentric, voronoi or galerkin)")),
        }
    }
}

/// A mass matrix `M` (|V| × |V|, symmetric positive definite).
#[derive(Debug, Clone)]
pub struct Mass {
    /// Which construction.
    pub kind: MassKind,
    /// The lumped diagonal: `M_ii` for the lumped kinds, the row sums of `M`
    /// (= the barycentric lumping) for Galerkin. |V| entries, all positive.
    pub diagonal: Vec<f64>,
    /// The full sparse matrix (diagonal for the lumped kinds).
    pub matrix: SparseMat,
}

impl Mass {
    /// Whether `M` is diagonal.
    pub fn is_lumped(&self) -> bool {
        self.kind != MassKind::Galerkin
    }

    /// Total area, `1ᵀ M 1`.
    pub fn total_area(&self) -> f64 {
        self.diagonal.iter().sum()
    }

    /// `M x` for a vector `x` of |V| entries.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        if self.is_lumped() {
            return x.iter().zip(&self.diagonal).map(|(a, m)| a * m).collect();
        }
        let mut out = vec![0.0; x.len()];
        let m = self.matrix.as_ref();
        for (j, xj) in x.iter().enumerate().take(m.ncols()) {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                out[i] += v * xj;
            }
        }
        out
    }
}

/// Builds the mass matrix of `mesh`.
///
/// Errors on a zero-area face and on a vertex used by no face (zero mass).
pub fn mass_matrix(mesh: &TriMesh, kind: MassKind) -> Result<Mass, LaplaceError> {
    let n = mesh.n_vertices();
    let mut diagonal = vec![0.0; n];
    let mut triplets = Vec::new();
    for (f, face) in mesh.faces().iter().enumerate() {
        let area = mesh.face_area(f);
        if !(area.is_finite() && area > 0.0) {
            return Err(LaplaceError::DegenerateFace { face: f });
        }
        match kind {
            MassKind::Barycentric | MassKind::Galerkin => {
                for &v in face {
                    diagonal[v] += area / 3.0;
                }
                if kind == MassKind::Galerkin {
                    for a in 0..3 {
                        for b in 0..3 {
                            let w = if a == b { area / 6.0 } else { area / 12.0 };
                            triplets.push(Triplet::new(face[a], face[b], w));
                        }
                    }
                }
            }
            MassKind::Voronoi => {
                let p = mesh.corners(f);
                let obtuse = (0..3).find(|&c| dot(sub(p[(c + 1) % 3], p[c]), sub(p[(c + 2) % 3], p[c])) < 0.0);
                match obtuse {
                    Some(c) => {
                        for k in 0..3 {
                            diagonal[face[k]] += if k == c { area / 2.0 } else { area / 4.0 };
                        }
                    }
                    None => {
                        // Voronoi area at corner c: (|e_b|² cot β + |e_g|² cot γ) / 8.
                        for c in 0..3 {
                            let (i, j) = ((c + 1) % 3, (c + 2) % 3);
                            let cot_at = |a: usize, b: usize, d: usize| {
                                let u = sub(p[b], p[a]);
                                let v = sub(p[d], p[a]);
                                dot(u, v) / (2.0 * area)
                            };
                            let len2 = |a: usize, b: usize| {
                                let e = sub(p[a], p[b]);
                                dot(e, e)
                            };
                            // Edge (c, i) is opposite corner j; edge (c, j) opposite corner i.
                            diagonal[face[c]] += (len2(c, i) * cot_at(j, c, i) + len2(c, j) * cot_at(i, c, j)) / 8.0;
                        }
                    }
                }
            }
        }
    }
    if let Some(vertex) = diagonal.iter().position(|&m| !(m.is_finite() && m > 0.0)) {
        return Err(LaplaceError::ZeroMass { vertex });
    }
    if kind != MassKind::Galerkin {
        triplets = diagonal.iter().enumerate().map(|(i, &m)| Triplet::new(i, i, m)).collect();
    }
    let matrix = crate::cotan::assemble(n, &triplets, "M")?;
    Ok(Mass { kind, diagonal, matrix })
}
