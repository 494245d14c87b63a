//! The [`Spectrum`] of a mesh: the k smallest Laplace–Beltrami eigenpairs.

use std::time::Instant;

use faer::Mat;
use modlat_mesh::TriMesh;

use modlat_observe::{Observer, Silent};

use crate::{EigsOptions, EigsReport, LaplaceError, Mass, MassKind, cotan_laplacian, eigs_observed, mass_matrix};

/// Options of [`Spectrum::compute`].
#[derive(Debug, Clone, Default)]
pub struct SpectrumOptions {
    /// Which mass matrix (barycentric by default).
    pub mass: MassKind,
    /// Eigensolver options.
    pub eigs: EigsOptions,
}

/// Wall-clock seconds per phase of [`Spectrum::compute`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SpectrumTimings {
    /// Assembling `L` and `M`.
    pub assemble: f64,
    /// The eigensolve (see [`EigsReport`] for its own phases).
    pub eigensolve: f64,
}

/// The `k` smallest eigenpairs of `L φ = λ M φ`.
///
/// `evals` ascend; `evecs` is |V| × k (rows are vertices) with
/// `evecsᵀ M evecs = I` for the `mass` stored beside them.
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Eigenvalues, ascending, `k` entries.
    pub evals: Vec<f64>,
    /// Eigenvectors, |V| × k, M-orthonormal.
    pub evecs: Mat<f64>,
    /// The mass matrix the eigenvectors are orthonormal in.
    pub mass: Mass,
    /// What the eigensolver did.
    pub report: EigsReport,
}

impl Spectrum {
    /// Assembles the cotangent Laplacian and the mass matrix of `mesh` and
    /// solves for the `k` smallest eigenpairs.
    pub fn compute(mesh: &TriMesh, k: usize, options: &SpectrumOptions) -> Result<Self, LaplaceError> {
        Ok(Self::compute_timed(mesh, k, options)?.0)
    }

    /// [`Spectrum::compute`], reporting the eigensolve's progress to
    /// `observer` (see [`crate::eigs_observed`]).
    pub fn compute_observed(
        mesh: &TriMesh,
        k: usize,
        options: &SpectrumOptions,
        observer: &dyn Observer,
    ) -> Result<Self, LaplaceError> {
        Ok(Self::compute_timed_observed(mesh, k, options, observer)?.0)
    }

    /// [`Spectrum::compute`], also returning the time of each phase.
    pub fn compute_timed(
        mesh: &TriMesh,
        k: usize,
        options: &SpectrumOptions,
    ) -> Result<(Self, SpectrumTimings), LaplaceError> {
        Self::compute_timed_observed(mesh, k, options, &Silent)
    }

    /// [`Spectrum::compute_timed`] reporting to `observer`.
    pub fn compute_timed_observed(
        mesh: &TriMesh,
        k: usize,
        options: &SpectrumOptions,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), LaplaceError> {
        let t0 = Instant::now();
        let stiffness = cotan_laplacian(mesh)?;
        let mass = mass_matrix(mesh, options.mass)?;
        let assemble = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (evals, evecs, report) = eigs_observed(&stiffness, &mass, k, &options.eigs, observer)?;
        let eigensolve = t1.elapsed().as_secs_f64();
        Ok((Self { evals, evecs, mass, report }, SpectrumTimings { assemble, eigensolve }))
    }

    /// Builds a spectrum from parts (e.g. read back from a file), checking shapes.
    pub fn from_parts(evals: Vec<f64>, evecs: Mat<f64>, mass: Mass) -> Result<Self, LaplaceError> {
        if evecs.ncols() != evals.len() || evecs.nrows() != mass.diagonal.len() {
            return Err(LaplaceError::ShapeMismatch {
                what: format!(
                    "{} eigenvalues, eigenvectors {} x {}, mass of {} vertices",
                    evals.len(),
                    evecs.nrows(),
                    evecs.ncols(),
                    mass.diagonal.len()
                ),
            });
        }
        if evals.iter().any(|v| !v.is_finite()) {
            return Err(LaplaceError::NonFinite { matrix: "eigenvalues" });
        }
        Ok(Self { evals, evecs, mass, report: EigsReport::unknown() })
    }

    /// Number of eigenpairs `k`.
    pub fn len(&self) -> usize {
        self.evals.len()
    }

    /// Whether the spectrum holds no pairs.
    pub fn is_empty(&self) -> bool {
        self.evals.is_empty()
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.evecs.nrows()
    }

    /// The first `k` pairs only.
    pub fn truncated(&self, k: usize) -> Self {
        let k = k.min(self.len());
        Self {
            evals: self.evals[..k].to_vec(),
            evecs: self.evecs.subcols(0, k).to_owned(),
            mass: self.mass.clone(),
            report: self.report.clone(),
        }
    }
}
