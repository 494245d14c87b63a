//! [`Shape`]: a validated mesh with the spectrum and operators its
//! descriptors need, and the per-shape steps of the pipeline.

use std::path::Path;

use faer::Mat;
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Descriptors, HeatSolver, Operators, ResolvedSpec};
use modlat_laplace::{
    EigsOptions, LaplacianKind, MassKind, RobustOperators, RobustOptions, RobustReport, Spectrum, SpectrumOptions,
    SpectrumTimings, eigs_observed, point_cloud_laplacian, robust_laplacian,
};
use modlat_latent::{BuildReport, ShapeModule};
use modlat_mesh::TriMesh;
use modlat_observe::{Observer, Silent};

use crate::{Error, Method, ShapeConfig};

/// A mesh with its first Laplace–Beltrami eigenpairs and sparse operators.
#[derive(Debug)]
pub struct Shape {
    name: String,
    mesh: TriMesh,
    spectrum: Spectrum,
    operators: Operators,
    robust: Option<RobustReport>,
}

impl Shape {
    /// Reads and validates a mesh (OFF, OBJ or PLY) and computes `eigs`
    /// eigenpairs (barycentric mass). The name is the file stem.
    pub fn load(path: impl AsRef<Path>, eigs: usize) -> Result<Self, Error> {
        let path = path.as_ref();
        let mesh = modlat_io::read_mesh(path)?;
        Self::from_mesh(&shape_name(path), mesh, eigs)
    }

    /// [`Shape::load`] with the Laplacian of `config`. With the robust Laplacian a file without
    /// faces is a point cloud ([`Shape::from_points_observed`]); with the cotangent one it is an
    /// error naming the file.
    pub fn load_config(path: impl AsRef<Path>, eigs: usize, config: &ShapeConfig) -> Result<Self, Error> {
        Ok(Self::load_config_observed(path, eigs, config, &Silent)?.0)
    }

    /// [`Shape::load_config`], reporting the eigensolve to `observer`.
    pub fn load_config_observed(
        path: impl AsRef<Path>,
        eigs: usize,
        config: &ShapeConfig,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), Error> {
        let path = path.as_ref();
        let name = shape_name(path);
        match config.laplacian {
            LaplacianKind::Cotan => Self::from_mesh_observed(&name, modlat_io::read_mesh(path)?, eigs, observer),
            LaplacianKind::Robust => {
                let raw = modlat_io::read_raw(path)?;
                if raw.faces.is_empty() {
                    return Self::from_points_observed(&name, &raw.positions, eigs, observer);
                }
                let mesh = modlat_mesh::TriMesh::new(raw.positions, raw.faces)
                    .map_err(|source| modlat_io::IoError::Mesh { path: path.to_path_buf(), source })?;
                Self::from_mesh_config_observed(&name, mesh, eigs, config, observer)
            }
        }
    }

    /// [`Shape::from_mesh_observed`] with the Laplacian of `config`.
    pub fn from_mesh_config_observed(
        name: &str,
        mesh: TriMesh,
        eigs: usize,
        config: &ShapeConfig,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), Error> {
        match config.laplacian {
            LaplacianKind::Cotan => Self::from_mesh_observed(name, mesh, eigs, observer),
            LaplacianKind::Robust => {
                let t0 = std::time::Instant::now();
                let operators = robust_laplacian(&mesh, &RobustOptions::default())?;
                Self::from_robust(name, mesh, operators, eigs, t0, observer)
            }
        }
    }

    /// A shape from a point cloud (no faces) with the robust point-cloud Laplacian of Sharp &
    /// Crane 2020 (§5). Its mesh is the union of the local tangent-plane triangulations, which is
    /// what face-based descriptors (curvature) read.
    pub fn from_points_observed(
        name: &str,
        points: &[[f64; 3]],
        eigs: usize,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), Error> {
        let t0 = std::time::Instant::now();
        let (operators, mesh) = point_cloud_laplacian(points, &RobustOptions::default())?;
        Self::from_robust(name, mesh, operators, eigs, t0, observer)
    }

    fn from_robust(
        name: &str,
        mesh: TriMesh,
        operators: RobustOperators,
        eigs: usize,
        t0: std::time::Instant,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), Error> {
        let robust = Some(operators.report());
        let RobustOperators { stiffness, mass, .. } = operators;
        let assemble = t0.elapsed().as_secs_f64();
        let t1 = std::time::Instant::now();
        let (evals, evecs, report) = eigs_observed(&stiffness, &mass, eigs, &EigsOptions::default(), observer)?;
        let eigensolve = t1.elapsed().as_secs_f64();
        let heat = HeatSolver::new(&stiffness, &mass)?;
        let spectrum = Spectrum { evals, evecs, mass: mass.clone(), report };
        let operators = Operators { stiffness, mass, heat };
        let shape = Self { name: name.to_string(), mesh, spectrum, operators, robust };
        Ok((shape, SpectrumTimings { assemble, eigensolve }))
    }

    /// A shape from a mesh already in memory.
    pub fn from_mesh(name: &str, mesh: TriMesh, eigs: usize) -> Result<Self, Error> {
        Ok(Self::from_mesh_observed(name, mesh, eigs, &Silent)?.0)
    }

    /// [`Shape::from_mesh`], reporting the eigensolve to `observer`
    /// (`task: "eigensolve"`), with the seconds per phase.
    pub fn from_mesh_observed(
        name: &str,
        mesh: TriMesh,
        eigs: usize,
        observer: &dyn Observer,
    ) -> Result<(Self, SpectrumTimings), Error> {
        let options = SpectrumOptions { mass: MassKind::Barycentric, ..SpectrumOptions::default() };
        let (spectrum, timings) = Spectrum::compute_timed_observed(&mesh, eigs, &options, observer)?;
        Ok((Self::from_parts(name, mesh, spectrum)?, timings))
    }

    /// The name, mesh, spectrum and operators, for callers that keep them apart.
    pub fn into_parts(self) -> (String, TriMesh, Spectrum, Operators) {
        (self.name, self.mesh, self.spectrum, self.operators)
    }

    /// A shape from a mesh and a spectrum computed before (e.g. read from a
    /// `modlat spectrum` file); the operators reuse the spectrum's mass.
    pub fn from_parts(name: &str, mesh: TriMesh, spectrum: Spectrum) -> Result<Self, Error> {
        let operators = Operators::with_mass(&mesh, spectrum.mass.clone())?;
        Ok(Self { name: name.to_string(), mesh, spectrum, operators, robust: None })
    }

    /// What the robust Laplacian's construction did, for a shape built with
    /// it (`None` for the cotangent Laplacian): flips, flips skipped, and the
    /// edges left non-Delaunay when the flip budget ran out (not an error:
    /// the operators then have a few negative weights; callers that care check
    /// [`RobustReport::is_delaunay`], `modlat spectrum` warns).
    pub fn robust_report(&self) -> Option<&RobustReport> {
        self.robust.as_ref()
    }

    /// The shape's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// The eigenpairs.
    pub fn spectrum(&self) -> &Spectrum {
        &self.spectrum
    }

    /// `L`, `M` and the heat solver.
    pub fn operators(&self) -> &Operators {
        &self.operators
    }

    /// |V|.
    pub fn n_vertices(&self) -> usize {
        self.mesh.n_vertices()
    }

    /// What descriptor families read from this shape.
    pub fn input(&self) -> DescriptorInput<'_> {
        DescriptorInput::new().with_mesh(&self.mesh).with_spectrum(&self.spectrum).with_operators(&self.operators)
    }

    /// Parses a descriptor spec (`hks:50,wks:50,curv:50`, …) and resolves
    /// its scales on this shape. Use the same resolved spec on every shape,
    /// so that descriptors correspond.
    pub fn resolve(&self, spec: &str) -> Result<ResolvedSpec, Error> {
        Ok(DescriptorSpec::parse(spec)?.resolve(&self.input())?)
    }

    /// The descriptors of a resolved spec on this shape (|V| × N, raw values).
    pub fn descriptors(&self, spec: &ResolvedSpec) -> Result<Descriptors, Error> {
        let d = spec.compute(&self.input())?;
        d.check_finite()?;
        Ok(d)
    }

    /// This shape's module, from this shape's descriptors of `spec` alone.
    pub fn module(&self, spec: &ResolvedSpec, method: &Method) -> Result<ShapeModule, Error> {
        Ok(self.module_with_report(spec, method)?.0)
    }

    /// [`Shape::module`] with the build report.
    pub fn module_with_report(
        &self,
        spec: &ResolvedSpec,
        method: &Method,
    ) -> Result<(ShapeModule, BuildReport), Error> {
        let d = self.descriptors(spec)?;
        let names = d.columns.iter().map(|c| c.name.clone()).collect();
        method.module.build(&self.name, &spec_key(spec), names, d.values.as_ref())
    }

    /// Columns `indices` of a descriptor set, as a matrix (|V| × len).
    pub fn columns(d: &Descriptors, indices: &[usize]) -> Mat<f64> {
        Mat::from_fn(d.n_vertices(), indices.len(), |i, j| d.values[(i, indices[j])])
    }
}

/// The name of the shape of a mesh file: its file stem.
pub fn shape_name(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "shape".into())
}

/// The key a module stores as its spec: the resolved spec as JSON, so two
/// modules match exactly when their descriptors were computed at the same
/// absolute scales.
pub fn spec_key(spec: &ResolvedSpec) -> String {
    // A resolved spec is plain data (numbers and names): serialising it cannot fail.
    serde_json::to_string(spec).unwrap_or_default()
}

/// The resolved spec a module was built from (see [`spec_key`]).
pub fn module_spec(module: &ShapeModule) -> Result<ResolvedSpec, Error> {
    serde_json::from_str(module.spec())
        .map_err(|e| Error::SpecKey { module: module.name().to_string(), why: e.to_string() })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests: a panic is the failure report

    use modlat_laplace::{LaplacianKind, RobustOptions, robust_laplacian};
    use modlat_mesh::primitives::grid;
    use modlat_observe::Silent;

    use super::Shape;
    use crate::ShapeConfig;

    #[test]
    fn a_robust_shape_keeps_the_report_of_its_laplacian() {
        // A grid pushed out of Delaunay: the robust Laplacian flips edges.
        let pi = std::f64::consts::PI;
        let bad = grid(12, 12, 1.0, 1.0)
            .map_positions(|[x, y, z]| [x + 0.12 * (pi * x).sin() * (2.0 * pi * y).sin(), y, z])
            .unwrap();
        let direct = robust_laplacian(&bad, &RobustOptions::default()).unwrap().report();
        assert!(direct.flips > 0 && direct.is_delaunay(), "{direct:?}");
        let robust = ShapeConfig { laplacian: LaplacianKind::Robust };
        let (shape, _) = Shape::from_mesh_config_observed("grid", bad.clone(), 8, &robust, &Silent).unwrap();
        assert_eq!(shape.robust_report(), Some(&direct));
        let (cotan, _) =
            Shape::from_mesh_config_observed("grid", bad, 8, &ShapeConfig { laplacian: LaplacianKind::Cotan }, &Silent)
                .unwrap();
        assert_eq!(cotan.robust_report(), None);
    }
}
