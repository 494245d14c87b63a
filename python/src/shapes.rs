//! Mesh-level functions: reading and writing meshes, spectra, descriptors,
//! point maps (functional maps, ZoomOut) and segmentation transfer. Each
//! mirrors the `modlat` command of the same name (same defaults, same
//! numbers); the long ones release the GIL.

use std::path::PathBuf;

use faer::Mat;
use modlat::descriptors::{DescriptorInput, DescriptorSpec, Operators, ResolvedSpec};
use modlat::fmap::ZoomOutOptions;
use modlat::laplace::{EigsOptions, MassKind, Spectrum, SpectrumOptions};
use modlat::mesh::TriMesh;
use modlat::pointmap::{PointMapMethod, PointMapOptions};
use modlat::segmentation::{Cleanup, SegmentationOptions, SegmentationRoute, transfer_labels};
use modlat::{PointMap, Shape};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::convert::{array1, array2, bad, indices, mesh, method_config, to_py};
use crate::observe::PyObserver;

fn mass_kind(name: &str) -> PyResult<MassKind> {
    name.parse::<MassKind>().map_err(|_| bad(format!("mass must be barycentric, voronoi or galerkin, got '{name}'")))
}

/// A spec string: a resolved spec (JSON, as stored by modules) or a spec to
/// resolve on `input`.
fn resolve(spec: &str, input: &DescriptorInput<'_>) -> PyResult<ResolvedSpec> {
    if spec.trim_start().starts_with('{') {
        return serde_json::from_str(spec).map_err(|e| bad(format!("not a resolved descriptor spec: {e}")));
    }
    let parsed = DescriptorSpec::parse(spec).map_err(to_py)?;
    parsed.resolve(input).map_err(to_py)
}

/// Reads and validates a mesh file (OFF, OBJ or PLY) into `(V, F)`:
/// V (n, 3) float64, F (m, 3) int64, 0-based (polygons fan-triangulated).
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn read_mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)> {
    let m = py.detach(|| modlat::io::read_mesh(&path)).map_err(to_py)?;
    let v = Mat::from_fn(m.n_vertices(), 3, |i, j| m.positions()[i][j]);
    let f = numpy::ndarray::Array2::from_shape_fn((m.n_faces(), 3), |(i, j)| m.faces()[i][j] as i64);
    Ok((array2(py, v.as_ref()), numpy::IntoPyArray::into_pyarray(f, py)))
}

/// Writes a mesh (`.off`, or `.ply` optionally with one scalar per vertex
/// stored as `quality` and as viridis colours).
#[pyfunction]
#[pyo3(signature = (path, v, f, scalars=None))]
pub fn write_mesh(
    py: Python<'_>,
    path: PathBuf,
    v: PyReadonlyArray2<'_, f64>,
    f: PyReadonlyArray2<'_, i64>,
    scalars: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<()> {
    let m = mesh(&v, &f)?;
    let scalars: Option<Vec<f64>> = scalars.map(|s| s.as_array().to_vec());
    if let Some(s) = &scalars {
        if s.len() != m.n_vertices() {
            return Err(bad(format!("scalars has {} entries but the mesh has {} vertices", s.len(), m.n_vertices())));
        }
    }
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    py.detach(|| match (ext.as_str(), &scalars) {
        ("off", None) => modlat::io::write_off(&path, &m).map_err(to_py),
        ("off", Some(_)) => Err(bad("scalars need a .ply file (OFF has no per-vertex values)")),
        ("ply", s) => {
            let options = modlat::io::PlyOptions { scalar: s.as_deref(), ..Default::default() };
            modlat::io::write_ply(&path, &m, &options).map_err(to_py)
        }
        _ => Err(bad(format!("{}: write .off or .ply", path.display()))),
    })
}

/// The `k` smallest eigenpairs of `L φ = λ M φ` (cotangent `L`): `(evals
/// (k,), evecs (n, k) M-orthonormal, mass (n,))`; `mass` is the lumped
/// diagonal (for `galerkin` its row sums).
#[pyfunction]
#[pyo3(signature = (v, f, k, mass="barycentric", tol=None, progress=None))]
#[allow(clippy::type_complexity)]
pub fn spectrum<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    k: usize,
    mass: &str,
    tol: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>)> {
    let m = mesh(&v, &f)?;
    let eigs = EigsOptions { tol: tol.unwrap_or(EigsOptions::default().tol), ..EigsOptions::default() };
    let options = SpectrumOptions { mass: mass_kind(mass)?, eigs };
    let observer = PyObserver::new(progress);
    let result = py.detach(|| Spectrum::compute_timed_observed(&m, k, &options, &observer).map_err(to_py));
    let (s, _) = observer.wrap(result)?;
    Ok((array1(py, s.evals), array2(py, s.evecs.as_ref()), array1(py, s.mass.diagonal)))
}

/// Resolves a descriptor spec on a mesh (`k` eigenpairs): the JSON that
/// fixes the absolute scales, to pass as `spec` on other shapes.
#[pyfunction]
#[pyo3(signature = (v, f, spec, k=200))]
pub fn resolve_spec(
    py: Python<'_>,
    v: PyReadonlyArray2<'_, f64>,
    f: PyReadonlyArray2<'_, i64>,
    spec: &str,
    k: usize,
) -> PyResult<String> {
    let m = mesh(&v, &f)?;
    let spec = spec.to_string();
    py.detach(|| {
        let shape = Shape::from_mesh("shape", m, k).map_err(to_py)?;
        Ok(modlat::spec_key(&resolve(&spec, &shape.input())?))
    })
}

/// Descriptors of `spec` on a mesh: `(D (n, N) float64, names)`, raw
/// values (min-max columns with `normalize`).
#[pyfunction]
#[pyo3(signature = (v, f, spec, k=200, mass="barycentric", normalize=false, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn descriptors<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    spec: &str,
    k: usize,
    mass: &str,
    normalize: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyList>)> {
    let m = mesh(&v, &f)?;
    let options = SpectrumOptions { mass: mass_kind(mass)?, eigs: EigsOptions::default() };
    let spec = spec.to_string();
    let observer = PyObserver::new(progress);
    let result = py.detach(|| {
        let (s, _) = Spectrum::compute_timed_observed(&m, k, &options, &observer).map_err(to_py)?;
        let operators = Operators::with_mass(&m, s.mass.clone()).map_err(to_py)?;
        let input = DescriptorInput::new().with_mesh(&m).with_spectrum(&s).with_operators(&operators);
        let resolved = resolve(&spec, &input)?;
        let d = resolved.compute_observed(&input, &observer).map_err(to_py)?;
        if normalize { d.normalized_min_max().map_err(to_py) } else { d.check_finite().map_err(to_py).map(|_| d) }
    });
    let d = observer.wrap(result)?;
    let names: Vec<String> = d.columns.iter().map(|c| c.name.clone()).collect();
    Ok((array2(py, d.values.as_ref()), PyList::new(py, names)?))
}

/// A shape of `k` eigenpairs (barycentric mass) from a checked mesh.
fn shape(m: TriMesh, k: usize, what: &str) -> PyResult<Shape> {
    if m.n_vertices() <= k {
        return Err(bad(format!("{what}: {} vertices cannot carry {k} eigenpairs", m.n_vertices())));
    }
    Shape::from_mesh(what, m, k).map_err(to_py)
}

/// A point map from shape 1 to shape 2: for each vertex of `(v1, f1)` its
/// 0-based image on `(v2, f2)` (int64, n1 entries), by
/// `modlat::pointmap::point_map`, as `modlat pointmap` computes it, with its
/// confidence `(value, fit, reversed, coverage)`. Methods: `shells` (default),
/// `fmap-orient-zoomout`, `fmap-orient-discrete`, `fmap-energy-zoomout`, `pool-fmap-zoomout`, `fmap`,
/// `fmap-zoomout`, `descriptor-nn`, `descriptor-nn-zoomout`.
/// A map's confidence as Python receives it: (value, fit, reversed, coverage).
type ConfidenceTuple = (f64, f64, f64, f64);

#[pyfunction]
#[pyo3(signature = (v1, f1, v2, f2, method="shells", k=50, k_max=100, step=5))]
#[allow(clippy::too_many_arguments)]
pub fn point_map<'py>(
    py: Python<'py>,
    v1: PyReadonlyArray2<'py, f64>,
    f1: PyReadonlyArray2<'py, i64>,
    v2: PyReadonlyArray2<'py, f64>,
    f2: PyReadonlyArray2<'py, i64>,
    method: &str,
    k: usize,
    k_max: usize,
    step: usize,
) -> PyResult<(Bound<'py, PyArray1<i64>>, ConfidenceTuple)> {
    let (m1, m2) = (mesh(&v1, &f1)?, mesh(&v2, &f2)?);
    let method: PointMapMethod = method.parse().map_err(to_py)?;
    let options = PointMapOptions { method, k, k_max, step, ..Default::default() };
    if k == 0 || k > k_max || step == 0 {
        return Err(bad(format!("need 0 < k <= k_max and step > 0 (got k {k}, k_max {k_max}, step {step})")));
    }
    let eigenpairs = method.eigenpairs_wanted(&options);
    let (map, c) = py.detach(|| -> PyResult<(PointMap, modlat::pointmap::Confidence)> {
        let (src, dst) = rayon::join(|| shape(m1, eigenpairs, "shape 1"), || shape(m2, eigenpairs, "shape 2"));
        let r = modlat::pointmap::point_map(&src?, &dst?, &options).map_err(to_py)?;
        Ok((r.map, r.confidence))
    })?;
    Ok((indices(py, map.images()), (c.value, c.fit, c.reversed, c.coverage)))
}

/// ZoomOut (Melzi et al. 2019): refines `initial`, a point map from shape 1
/// to shape 2 (0-based images, n1 entries), on spectral bases growing from
/// `k_start` to `k_end` by `step`; returns the refined map (int64, n1).
#[pyfunction]
#[pyo3(signature = (v1, f1, v2, f2, initial, k_start=20, k_end=100, step=5))]
#[allow(clippy::too_many_arguments)]
pub fn zoomout<'py>(
    py: Python<'py>,
    v1: PyReadonlyArray2<'py, f64>,
    f1: PyReadonlyArray2<'py, i64>,
    v2: PyReadonlyArray2<'py, f64>,
    f2: PyReadonlyArray2<'py, i64>,
    initial: PyReadonlyArray1<'py, i64>,
    k_start: usize,
    k_end: usize,
    step: usize,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let (m1, m2) = (mesh(&v1, &f1)?, mesh(&v2, &f2)?);
    let images = crate::convert::index_vec(initial.as_array(), "initial")?;
    if images.len() != m1.n_vertices() {
        return Err(bad(format!("initial has {} entries but shape 1 has {} vertices", images.len(), m1.n_vertices())));
    }
    let initial = PointMap::new(images, m2.n_vertices()).map_err(to_py)?;
    let zoom = ZoomOutOptions { k_start, k_end, step };
    zoom.sizes().map_err(to_py)?;
    let map = py.detach(|| -> PyResult<PointMap> {
        let (src, dst) = rayon::join(|| shape(m1, k_end, "shape 1"), || shape(m2, k_end, "shape 2"));
        let (src, dst) = (src?, dst?);
        Ok(modlat::fmap::zoomout(src.spectrum(), dst.spectrum(), &initial, &zoom).map_err(to_py)?.map)
    })?;
    Ok(indices(py, map.images()))
}

/// For each row of `source` (n1 × d), the index of the nearest row of
/// `target` (n2 × d) in Euclidean distance (int64, n1).
#[pyfunction]
pub fn nearest_point_map<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f64>,
    target: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let (a, b) = (crate::convert::mat(source.as_array()), crate::convert::mat(target.as_array()));
    let map = py.detach(|| modlat::fmap::nearest_point_map(a.as_ref(), b.as_ref())).map_err(to_py)?;
    Ok(indices(py, map.images()))
}

/// Carries a per-face segmentation of shape 1 (`face_labels`, one id per
/// face) to shape 2 (paper §4.2) by `modlat::segmentation::transfer_labels`,
/// as `modlat transfer-seg`: `method` a route of `SegmentationRoute` by its
/// name (`deform`, `consensus`, `orient`, ...), `post` a `Cleanup` (`refine`,
/// `clean`, `paper`, `keep` or `none`); `None`: the defaults of
/// `SegmentationOptions`, as the CLI's. Returns
/// `(face labels (m2,), vertex labels (n2,))` in the source's ids.
#[pyfunction]
#[pyo3(signature = (v1, f1, v2, f2, face_labels, method=None, post=None, train="hks:50,wks:50,curv:50", fmap_k=20, zoomout_to=60, k=200, options=None, progress=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub fn transfer_segmentation<'py>(
    py: Python<'py>,
    v1: PyReadonlyArray2<'py, f64>,
    f1: PyReadonlyArray2<'py, i64>,
    v2: PyReadonlyArray2<'py, f64>,
    f2: PyReadonlyArray2<'py, i64>,
    face_labels: PyReadonlyArray1<'py, i64>,
    method: Option<&str>,
    post: Option<&str>,
    train: &str,
    fmap_k: usize,
    zoomout_to: usize,
    k: usize,
    options: Option<&str>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>)> {
    let (m1, m2) = (mesh(&v1, &f1)?, mesh(&v2, &f2)?);
    let labels = crate::convert::index_vec(face_labels.as_array(), "face_labels")?;
    if labels.len() != m1.n_faces() {
        return Err(bad(format!("face_labels has {} entries but shape 1 has {} faces", labels.len(), m1.n_faces())));
    }
    let defaults = SegmentationOptions::default();
    // The route and cleanup names are the enums' own (the CLI's `--method` and `--post`).
    let route = method.map_or(Ok(defaults.route), str::parse::<SegmentationRoute>).map_err(to_py)?;
    let cleanup = post.map_or(Ok(defaults.cleanup), str::parse::<Cleanup>).map_err(to_py)?;
    let config = method_config(options)?.check().map_err(to_py)?;
    let seg = SegmentationOptions { route, cleanup, train: train.to_string(), fmap_k, zoomout_to, ..defaults };
    let observer = PyObserver::new(progress);
    let result = py.detach(|| {
        let src = Shape::from_mesh_observed("src", m1, k, &observer).map_err(to_py)?.0;
        let dst = Shape::from_mesh_observed("dst", m2, k, &observer).map_err(to_py)?.0;
        transfer_labels(&src, &dst, &labels, &seg, &config).map_err(to_py)
    });
    let out = observer.wrap(result)?;
    Ok((indices(py, &out.face_labels), indices(py, &out.vertex_labels)))
}
