//! The [`Descriptor`] trait and what a descriptor may read: a
//! [`DescriptorInput`] holding an optional mesh, spectrum and [`Operators`].

use modlat_laplace::{Mass, MassKind, SparseMat, Spectrum, cotan_laplacian, mass_matrix};
use modlat_mesh::TriMesh;

use crate::{DescriptorError, Descriptors, HeatSolver};

/// A family of descriptor functions.
///
/// `compute` reads only what the family needs from the input (the weakest
/// input that serves: spectral families read the [`Spectrum`] only, curvature
/// reads the mesh and its [`Operators`]) and returns |V| × n values with one
/// named [`crate::Column`] per column.
pub trait Descriptor {
    /// The family name, e.g. `hks`.
    fn name(&self) -> &str;
    /// Computes the descriptor columns.
    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError>;
}

/// The cotangent stiffness `L`, a mass `M` and a [`HeatSolver`] for `M + tL`,
/// built once per shape and shared by the curvature and smoothing families.
#[derive(Debug)]
pub struct Operators {
    /// `L`, |V| × |V|, positive semi-definite.
    pub stiffness: SparseMat,
    /// `M`, |V| × |V|.
    pub mass: Mass,
    /// Solver of `(M + tL) u = M f` (symbolic factorisation done once).
    pub heat: HeatSolver,
}

impl Operators {
    /// Assembles `L` and `M` of `mesh` and the symbolic factorisation of `M + tL`.
    pub fn new(mesh: &TriMesh, kind: MassKind) -> Result<Self, DescriptorError> {
        let mass = mass_matrix(mesh, kind)?;
        Self::with_mass(mesh, mass)
    }

    /// As [`Operators::new`] with a given mass matrix (e.g. the one a spectrum
    /// was computed with).
    pub fn with_mass(mesh: &TriMesh, mass: Mass) -> Result<Self, DescriptorError> {
        if mass.diagonal.len() != mesh.n_vertices() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("mass of {} vertices for a mesh of {}", mass.diagonal.len(), mesh.n_vertices()),
            });
        }
        let stiffness = cotan_laplacian(mesh)?;
        let heat = HeatSolver::new(&stiffness, &mass)?;
        Ok(Self { stiffness, mass, heat })
    }

    /// Number of vertices |V|.
    pub fn n_vertices(&self) -> usize {
        self.mass.diagonal.len()
    }
}

/// What descriptors are computed from. Every part is optional; a family that
/// misses what it needs returns [`DescriptorError::MissingInput`].
#[derive(Debug, Clone, Copy, Default)]
pub struct DescriptorInput<'a> {
    /// The mesh.
    pub mesh: Option<&'a TriMesh>,
    /// Its Laplace–Beltrami spectrum.
    pub spectrum: Option<&'a Spectrum>,
    /// Its operators `L`, `M` and heat solver.
    pub operators: Option<&'a Operators>,
}

impl<'a> DescriptorInput<'a> {
    /// Nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// With a mesh.
    pub fn with_mesh(mut self, mesh: &'a TriMesh) -> Self {
        self.mesh = Some(mesh);
        self
    }

    /// With a spectrum.
    pub fn with_spectrum(mut self, spectrum: &'a Spectrum) -> Self {
        self.spectrum = Some(spectrum);
        self
    }

    /// With operators.
    pub fn with_operators(mut self, operators: &'a Operators) -> Self {
        self.operators = Some(operators);
        self
    }

    /// The number of vertices all given parts agree on, or an error if they
    /// disagree or nothing was given.
    pub fn n_vertices(&self) -> Result<usize, DescriptorError> {
        let sizes = [
            self.mesh.map(|m| ("mesh", m.n_vertices())),
            self.spectrum.map(|s| ("spectrum", s.n_vertices())),
            self.operators.map(|o| ("operators", o.n_vertices())),
        ];
        let mut known: Option<(&str, usize)> = None;
        for (what, n) in sizes.into_iter().flatten() {
            match known {
                Some((first, m)) if m != n => {
                    return Err(DescriptorError::ShapeMismatch {
                        what: format!("{first} has {m} vertices but {what} has {n}"),
                    });
                }
                None => known = Some((what, n)),
                _ => {}
            }
        }
        known.map(|(_, n)| n).ok_or(DescriptorError::MissingInput {
            descriptor: "descriptor input".into(),
            needs: "a mesh, a spectrum or operators",
        })
    }

    /// Errors only if given parts disagree in size.
    fn consistent(&self) -> Result<(), DescriptorError> {
        match self.n_vertices() {
            Err(e @ DescriptorError::ShapeMismatch { .. }) => Err(e),
            _ => Ok(()),
        }
    }

    /// The spectrum, or [`DescriptorError::MissingInput`] naming `descriptor`.
    pub fn spectrum_for(&self, descriptor: &str) -> Result<&'a Spectrum, DescriptorError> {
        self.consistent()?;
        self.spectrum
            .ok_or_else(|| DescriptorError::MissingInput { descriptor: descriptor.into(), needs: "a spectrum" })
    }

    /// The mesh, or [`DescriptorError::MissingInput`] naming `descriptor`.
    pub fn mesh_for(&self, descriptor: &str) -> Result<&'a TriMesh, DescriptorError> {
        self.consistent()?;
        self.mesh.ok_or_else(|| DescriptorError::MissingInput { descriptor: descriptor.into(), needs: "a mesh" })
    }

    /// The operators, or [`DescriptorError::MissingInput`] naming `descriptor`.
    pub fn operators_for(&self, descriptor: &str) -> Result<&'a Operators, DescriptorError> {
        self.consistent()?;
        self.operators.ok_or_else(|| DescriptorError::MissingInput {
            descriptor: descriptor.into(),
            needs: "operators (L, M; see Operators::new)",
        })
    }
}
