//! The heat method (Crane, Weischedel & Wardetzky 2013): geodesic distance
//! from a short heat flow, its normalised gradient and one Poisson solve.
//!
//! 1. Heat: `(M + t L) u = δ_S` (one backward-Euler step of `u̇ = −M⁻¹ L u`
//!    from the indicator of the sources `S`).
//! 2. Direction: per face `X = −∇u / |∇u|` (unit, pointing away from `S`).
//! 3. Distance: `φ` with `∇φ ≈ X` in the least-squares sense,
//!    `L φ = b`, `bᵢ = Σ_f A_f ∇φᵢ|_f · X_f` (the integrated divergence with
//!    natural boundary conditions), then shifted so that `φ = 0` on `S`.
//!
//! `L` is the cotangent stiffness matrix (PSD) and `M` the lumped mass of
//! `modlat-laplace`. Both matrices are factorised once, in
//! [`HeatSolver::new`]; every query is two triangular solves per side.
//! `L` is singular (constants); the Poisson system solved is
//! `(L + εM) φ = b` with `ε` far below the first non-zero eigenvalue, exact
//! up to a constant because `b` sums to zero.

use faer::Mat;
use modlat_laplace::{Cholesky, LaplaceError, MassKind, SparseMat, cotan_laplacian, mass_matrix};
use modlat_mesh::{TriMesh, connected_components, cross, dot, norm, sub};
use rayon::prelude::*;

use crate::GeodesicError;

/// Options of the heat method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatOptions {
    /// The time step is `t = time_factor · h²`, `h` the mean edge length
    /// (the paper's choice is `time_factor = 1`).
    pub time_factor: f64,
    /// The mass matrix (barycentric by default, as in the paper).
    pub mass: MassKind,
}

impl Default for HeatOptions {
    fn default() -> Self {
        Self { time_factor: 1.0, mass: MassKind::Barycentric }
    }
}

/// Per-face data: the gradients of the three hat functions and the area.
#[derive(Debug, Clone, Copy)]
struct FaceGradients {
    vertices: [usize; 3],
    gradients: [[f64; 3]; 3],
    area: f64,
}

/// The heat method with its two factorisations, reusable for any number of
/// source sets.
#[derive(Debug, Clone)]
pub struct HeatSolver {
    heat: Cholesky,
    poisson: Cholesky,
    faces: Vec<FaceGradients>,
    components: Vec<usize>,
    time: f64,
}

/// `a + s b` of two sparse matrices with the same size.
fn add_scaled(a: &SparseMat, b: &SparseMat, s: f64) -> Result<SparseMat, GeodesicError> {
    let mut triplets = Vec::with_capacity(a.compute_nnz() + b.compute_nnz());
    for (m, scale) in [(a, 1.0), (b, s)] {
        let m = m.as_ref();
        for j in 0..m.ncols() {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                triplets.push(faer::sparse::Triplet::new(i, j, scale * v));
            }
        }
    }
    SparseMat::try_new_from_triplets(a.nrows(), a.ncols(), &triplets)
        .map_err(|e| GeodesicError::Factorisation { what: "assembly", reason: format!("{e:?}") })
}

/// A failed factorisation as this crate names it (the matrix and faer's reason).
fn factorisation(e: LaplaceError) -> GeodesicError {
    match e {
        LaplaceError::NotFactorable { what, reason } => GeodesicError::Factorisation { what, reason },
        other => GeodesicError::Operators(other),
    }
}

impl HeatSolver {
    /// Builds `L`, `M`, the per-face gradients and factorises `M + tL` and
    /// `L + εM`, with `t = time_factor · h²`.
    pub fn new(mesh: &TriMesh, options: &HeatOptions) -> Result<Self, GeodesicError> {
        if !(options.time_factor.is_finite() && options.time_factor > 0.0) {
            return Err(GeodesicError::BadParameter { name: "time_factor", value: options.time_factor });
        }
        let stiffness = cotan_laplacian(mesh)?;
        let mass = mass_matrix(mesh, options.mass)?;
        let h = mesh.mean_edge_length();
        let time = options.time_factor * h * h;
        let heat = Cholesky::new(&add_scaled(&mass.matrix, &stiffness, time)?, "M + tL").map_err(factorisation)?;
        // ε = 1e-10 / area: a relative change of about 1e-11 on the lowest
        // non-zero mode (λ₁ · area is of order 10 on a closed surface).
        let epsilon = 1e-10 / mass.total_area();
        let poisson =
            Cholesky::new(&add_scaled(&stiffness, &mass.matrix, epsilon)?, "L + εM").map_err(factorisation)?;
        let faces = (0..mesh.n_faces())
            .map(|f| {
                let vertices = mesh.faces()[f];
                let p = mesh.corners(f);
                let n2 = cross(sub(p[1], p[0]), sub(p[2], p[0]));
                let double_area = norm(n2);
                let normal = n2.map(|c| c / double_area);
                // ∇φ_c = N × e_c / (2A), e_c the edge opposite corner c, counter-clockwise.
                let gradients = [0, 1, 2].map(|c| {
                    let e = sub(p[(c + 2) % 3], p[(c + 1) % 3]);
                    cross(normal, e).map(|x| x / double_area)
                });
                FaceGradients { vertices, gradients, area: 0.5 * double_area }
            })
            .collect();
        let components = connected_components(mesh.n_vertices(), mesh.faces()).labels;
        Ok(Self { heat, poisson, faces, components, time })
    }

    /// The time step `t`.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.components.len()
    }

    fn check(&self, sources: &[usize]) -> Result<(), GeodesicError> {
        if sources.is_empty() {
            return Err(GeodesicError::NoSources);
        }
        let n_vertices = self.n_vertices();
        match sources.iter().find(|&&v| v >= n_vertices) {
            Some(&vertex) => Err(GeodesicError::VertexOutOfRange { what: "sources", vertex, n_vertices }),
            None => Ok(()),
        }
    }

    /// Distances to the nearest of `sources` (|V| entries; `f64::INFINITY`
    /// on connected components without a source).
    pub fn distances(&self, sources: &[usize]) -> Result<Vec<f64>, GeodesicError> {
        self.check(sources)?;
        let mut out = self.solve_sets(&[sources])?;
        Ok(out.pop().unwrap_or_default())
    }

    /// Distances from each of `sources` separately: |V| × s, column `l` from
    /// `sources[l]`. The sources are solved in blocks of
    /// [`HeatSolver::BLOCK`] right-hand sides (one multi-column triangular
    /// solve per block, sequential kernels), the blocks in parallel (rayon):
    /// the factorisations are shared, so many sources cost one
    /// factorisation and |S| / BLOCK block solves.
    pub fn distances_from_each(&self, sources: &[usize]) -> Result<Mat<f64>, GeodesicError> {
        self.check(sources)?;
        let blocks = sources
            .par_chunks(Self::BLOCK)
            .map(|block| {
                let sets: Vec<&[usize]> = block.iter().map(std::slice::from_ref).collect();
                self.solve_sets(&sets)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let columns: Vec<Vec<f64>> = blocks.into_iter().flatten().collect();
        Ok(Mat::from_fn(self.n_vertices(), sources.len(), |i, l| columns[l][i]))
    }

    /// Right-hand sides per block in [`HeatSolver::distances_from_each`].
    pub const BLOCK: usize = 16;

    /// The three steps for several source sets at once (one column each).
    fn solve_sets(&self, sets: &[&[usize]]) -> Result<Vec<Vec<f64>>, GeodesicError> {
        let n = self.n_vertices();
        let mut u = Mat::<f64>::zeros(n, sets.len());
        for (c, set) in sets.iter().enumerate() {
            for &s in *set {
                u[(s, c)] = 1.0;
            }
        }
        self.heat.solve_in_place(u.as_mut());
        let mut b = Mat::<f64>::zeros(n, sets.len());
        for c in 0..sets.len() {
            for face in &self.faces {
                let [i, j, k] = face.vertices;
                let g = &face.gradients;
                let (ui, uj, uk) = (u[(i, c)], u[(j, c)], u[(k, c)]);
                let grad = [0, 1, 2].map(|d| ui * g[0][d] + uj * g[1][d] + uk * g[2][d]);
                let len = norm(grad);
                if !(len > 0.0 && len.is_finite()) {
                    continue;
                }
                let x = grad.map(|v| -v / len);
                for (corner, &v) in face.vertices.iter().enumerate() {
                    b[(v, c)] += face.area * dot(g[corner], x);
                }
            }
        }
        self.poisson.solve_in_place(b.as_mut());
        let count = self.components.iter().max().map_or(0, |m| m + 1);
        let mut out = Vec::with_capacity(sets.len());
        for (c, set) in sets.iter().enumerate() {
            // Shift each component so that its sources sit at 0.
            let mut sum = vec![0.0; count];
            let mut hits = vec![0usize; count];
            for &s in *set {
                sum[self.components[s]] += b[(s, c)];
                hits[self.components[s]] += 1;
            }
            let mut phi = vec![f64::INFINITY; n];
            for (v, p) in phi.iter_mut().enumerate() {
                let comp = self.components[v];
                if hits[comp] > 0 {
                    let value = b[(v, c)] - sum[comp] / hits[comp] as f64;
                    if !value.is_finite() {
                        return Err(GeodesicError::NonFinite { vertex: v });
                    }
                    // Smoothing leaves values a rounding error below 0 near S.
                    *p = value.max(0.0);
                }
            }
            for &s in *set {
                phi[s] = 0.0;
            }
            out.push(phi);
        }
        Ok(out)
    }
}

/// One-shot heat-method distances to the nearest of `sources` (|V| entries).
pub fn heat_distances(mesh: &TriMesh, sources: &[usize], options: &HeatOptions) -> Result<Vec<f64>, GeodesicError> {
    HeatSolver::new(mesh, options)?.distances(sources)
}
