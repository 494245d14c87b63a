//! `ShapeModule` (one shape's latent space, its `.mlsm` file), `Collection`
//! (a directory of modules many writers share, through `modlat::collection`)
//! and `transfer` (latent transport between two modules), mirroring `modlat
//! build`, `modlat collection add|check` and `modlat transfer`.

use std::path::{Path, PathBuf};

use modlat::collection::CollectionDir;
use modlat::latent::{Collection, MANIFEST};
use modlat::{Shape, ShapeModule};
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};

use crate::convert::{array1, array2, bad, err, mesh, method_config, to_py};
use crate::observe::PyObserver;

fn read_file(path: &Path) -> PyResult<Vec<u8>> {
    std::fs::read(path).map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("reading {}: {e}", path.display())))
}

fn write_file(path: &Path, bytes: &[u8]) -> PyResult<()> {
    modlat::io::write_bytes_atomic(path, bytes).map_err(to_py)
}

/// One shape's latent space (paper §3): SVD dictionary, diffusion embedding
/// and de-embedder, built from that shape's descriptors alone.
#[pyclass(name = "ShapeModule", module = "modlat", frozen)]
pub struct PyShapeModule {
    /// The module.
    pub inner: ShapeModule,
}

#[pymethods]
impl PyShapeModule {
    /// Builds the module of a mesh from the descriptors of `spec` (a spec
    /// such as `hks:50,wks:50,curv:50`, resolved on this mesh, or a
    /// resolved spec from `resolve_spec` / another module's `spec`), with
    /// `k` eigenpairs, as `modlat build`.
    #[staticmethod]
    #[pyo3(signature = (v, f, spec, k=200, name="shape", method=None, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_mesh(
        py: Python<'_>,
        v: PyReadonlyArray2<'_, f64>,
        f: PyReadonlyArray2<'_, i64>,
        spec: &str,
        k: usize,
        name: &str,
        method: Option<&str>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let m = mesh(&v, &f)?;
        let method = method_config(method)?.check().map_err(to_py)?;
        let (spec, name) = (spec.to_string(), name.to_string());
        let observer = PyObserver::new(progress);
        let result = py.detach(|| {
            let shape = Shape::from_mesh_observed(&name, m, k, &observer).map_err(to_py)?.0;
            let resolved = resolved_or_parse(&spec, &shape)?;
            shape.module(&resolved, &method).map_err(err)
        });
        Ok(Self { inner: observer.wrap(result)? })
    }

    /// Builds a module from a training matrix (n × N: rows are the points
    /// of any domain, columns the N training functions), as `modlat build
    /// --samples`. Modules correspond when they share `key` and N; with
    /// `normalize=False` the values are kept as given.
    #[staticmethod]
    #[pyo3(signature = (d, key="samples", names=None, name="shape", method=None, normalize=true))]
    fn from_descriptors(
        py: Python<'_>,
        d: PyReadonlyArray2<'_, f64>,
        key: &str,
        names: Option<Vec<String>>,
        name: &str,
        method: Option<&str>,
        normalize: bool,
    ) -> PyResult<Self> {
        let values = crate::convert::mat(d.as_array());
        let names = names.unwrap_or_else(|| (0..values.ncols()).map(|j| format!("f{j}")).collect());
        if names.len() != values.ncols() {
            return Err(bad(format!("{} names for {} columns", names.len(), values.ncols())));
        }
        let mut config = method_config(method)?;
        config.module.normalize = normalize;
        let method = config.check().map_err(to_py)?;
        let (key, name) = (key.to_string(), name.to_string());
        let module = py.detach(|| method.module.build(&name, &key, names, values.as_ref())).map_err(err)?.0;
        Ok(Self { inner: module })
    }

    /// Reads a `.mlsm` file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let bytes = read_file(&path)?;
        let inner = py
            .detach(|| ShapeModule::from_bytes(&bytes, None))
            .map_err(|e| bad(format!("{}: {}", path.display(), crate::convert::message(&e))))?;
        Ok(Self { inner })
    }

    /// A module from the bytes of a `.mlsm` file.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        Ok(Self { inner: ShapeModule::from_bytes(bytes, None).map_err(to_py)? })
    }

    /// Writes the module as a `.mlsm` file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        write_file(&path, &self.inner.to_bytes())
    }

    /// The `.mlsm` bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = py.get_type::<Self>().getattr("from_bytes")?;
        let bytes = slf.get().to_bytes(py);
        PyTuple::new(py, [ctor.into_any(), PyTuple::new(py, [bytes])?.into_any()])
    }

    /// The shape's name.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// The correspondence key: the resolved descriptor spec (JSON) of a
    /// mesh module, the `key` of a samples module.
    #[getter]
    fn spec(&self) -> &str {
        self.inner.spec()
    }

    /// The training descriptors' names.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.inner.columns().to_vec()
    }

    /// |V| (rows of every function on this shape).
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }

    /// N, the number of training descriptors.
    #[getter]
    fn n_descriptors(&self) -> usize {
        self.inner.n_descriptors()
    }

    /// The dictionary rank r.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.dictionary().rank()
    }

    /// cond(E) of the embedding matrix.
    #[getter]
    fn cond(&self) -> f64 {
        self.inner.operator().cond()
    }

    /// Projection loss of each training descriptor on the dictionary.
    #[getter]
    fn projection_loss<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.inner.projection_loss().to_vec())
    }

    fn __repr__(&self) -> String {
        format!(
            "ShapeModule(name={:?}, n_vertices={}, n_descriptors={}, rank={})",
            self.inner.name(),
            self.inner.n_vertices(),
            self.inner.n_descriptors(),
            self.inner.dictionary().rank()
        )
    }
}

fn resolved_or_parse(spec: &str, shape: &Shape) -> PyResult<modlat::ResolvedSpec> {
    if spec.trim_start().starts_with('{') {
        return serde_json::from_str(spec).map_err(|e| bad(format!("not a resolved descriptor spec: {e}")));
    }
    shape.resolve(spec).map_err(err)
}

/// Latent transport of functions (n_src × m, or one n_src vector) from
/// `src`'s shape to `dst`'s (paper Eq. 8): returns n_dst × m (or n_dst).
/// `efficient` selects the §3.6 formula; `method` holds solver options.
#[pyfunction]
#[pyo3(signature = (src, dst, functions, method=None, efficient=false, progress=None))]
pub fn transfer<'py>(
    py: Python<'py>,
    src: &Bound<'py, PyShapeModule>,
    dst: &Bound<'py, PyShapeModule>,
    functions: &Bound<'py, PyAny>,
    method: Option<&str>,
    efficient: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (f, one) = crate::convert::functions(functions)?;
    let mut config = method_config(method)?;
    config.transport.efficient |= efficient;
    let method = config.check().map_err(to_py)?;
    let (a, b) = (&src.get().inner, &dst.get().inner);
    let observer = PyObserver::new(progress);
    let result = py.detach(|| {
        let t = modlat::transfer(a, b, &method).map_err(to_py)?;
        t.transfer_observed(f.as_ref(), &observer).map_err(to_py)
    });
    let moved = observer.wrap(result)?;
    let g = moved.values;
    if one {
        Ok(array1(py, g.col(0).iter().copied().collect()).into_any())
    } else {
        Ok(array2(py, g.as_ref()).into_any())
    }
}

/// A collection: a directory of shape modules sharing one descriptor spec
/// (`collection.json`, its journal, its lock file, one `<name>.mlsm` per
/// member), read and changed through `modlat::collection`, the code behind
/// `modlat collection`: adds from many threads and processes at once all land,
/// a killed writer leaves a collection that opens. The object keeps the state
/// of its last read or add (`refresh` reads again).
#[pyclass(name = "Collection", module = "modlat")]
pub struct PyCollection {
    store: CollectionDir,
    inner: Collection,
}

/// A collection of up to this many members is re-solved jointly after each
/// add (as `modlat collection add` does for its first members).
const YOUNG: usize = 10;

/// A `check` / `repair` report as JSON text (the Python layer parses it).
fn report_json(report: &modlat::collection::Report) -> PyResult<String> {
    serde_json::to_string(report).map_err(|e| bad(format!("report: {e}")))
}

#[pymethods]
impl PyCollection {
    /// Creates an empty collection in `dir` (created if missing; an
    /// existing manifest is an error). `spec` must be resolved (from
    /// `resolve_spec` or a module's `spec`), so that every member's
    /// descriptors are at the same absolute scales.
    #[staticmethod]
    #[pyo3(signature = (dir, spec, method=None))]
    fn create(dir: PathBuf, spec: &str, method: Option<&str>) -> PyResult<Self> {
        if !spec.trim_start().starts_with('{') {
            return Err(bad(format!(
                "a collection needs a resolved spec (modlat.resolve_spec on its first mesh), got '{spec}'"
            )));
        }
        serde_json::from_str::<modlat::ResolvedSpec>(spec)
            .map_err(|e| bad(format!("not a resolved descriptor spec: {e}")))?;
        let checked = method_config(method)?.check().map_err(to_py)?;
        if checked.module.embedding() != modlat::EmbeddingKind::Diffusion {
            return Err(bad("a collection holds diffusion-embedding modules only"));
        }
        let store = CollectionDir::new(dir);
        if store.exists() {
            return Err(bad(format!("{} exists: open it with Collection.open", store.path().join(MANIFEST).display())));
        }
        let inner = store.create(spec, checked.module.options()).map_err(to_py)?;
        Ok(Self { store, inner })
    }

    /// Opens the collection in `dir`.
    #[staticmethod]
    fn open(py: Python<'_>, dir: PathBuf) -> PyResult<Self> {
        let store = CollectionDir::new(dir);
        let inner = py.detach(|| store.read()).map_err(to_py)?;
        Ok(Self { store, inner })
    }

    /// Reads the collection again (other writers may have added members).
    fn refresh(&mut self, py: Python<'_>) -> PyResult<()> {
        self.inner = py.detach(|| self.store.read()).map_err(to_py)?;
        Ok(())
    }

    /// The module a mesh would get as a member (the collection's spec and
    /// options, `k` eigenpairs), without adding it: the map step of a
    /// distributed build. Its name must be new unless `replace`.
    #[pyo3(signature = (v, f, name, k=200, progress=None, replace=false))]
    #[allow(clippy::too_many_arguments)]
    fn build_module(
        &self,
        py: Python<'_>,
        v: PyReadonlyArray2<'_, f64>,
        f: PyReadonlyArray2<'_, i64>,
        name: &str,
        k: usize,
        progress: Option<Py<PyAny>>,
        replace: bool,
    ) -> PyResult<PyShapeModule> {
        let m = mesh(&v, &f)?;
        if replace {
            Collection::check_name(name).map_err(to_py)?;
        } else {
            self.inner.check_new_name(name).map_err(to_py)?;
        }
        let resolved: modlat::ResolvedSpec =
            serde_json::from_str(self.inner.spec()).map_err(|e| bad(format!("collection spec: {e}")))?;
        let (spec, options, name) = (self.inner.spec().to_string(), *self.inner.options(), name.to_string());
        let observer = PyObserver::new(progress);
        let result = py.detach(|| {
            let shape = Shape::from_mesh_observed(&name, m, k, &observer).map_err(to_py)?.0;
            let d = shape.descriptors(&resolved).map_err(err)?;
            let names = d.columns.iter().map(|c| c.name.clone()).collect();
            ShapeModule::build(shape.name(), &spec, names, d.values.as_ref(), &options)
                .map(|(m, _)| m)
                .map_err(|e| bad(format!("building the module of {name}: {}", crate::convert::message(&e))))
        });
        Ok(PyShapeModule { inner: observer.wrap(result)? })
    }

    /// Adds a built module: `<name>.mlsm` written in full, then its record,
    /// under the directory's lock. Its spec must be the collection's and its
    /// name new (also against members other writers added since this object
    /// was read), unless `replace`, which puts it in the place of the member
    /// of that name. Returns whether a member was replaced.
    #[pyo3(signature = (module, source="", replace=false))]
    fn add(
        &mut self,
        py: Python<'_>,
        module: &Bound<'_, PyShapeModule>,
        source: &str,
        replace: bool,
    ) -> PyResult<bool> {
        let module = &module.get().inner;
        let added = py.detach(|| self.store.add(module, source, replace)).map_err(to_py)?;
        for w in &added.warnings {
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
                &std::ffi::CString::new(w.as_str()).unwrap_or_default(),
                1,
            )?;
        }
        self.inner = added.collection;
        Ok(added.replaced.is_some())
    }

    /// Builds a mesh's module and adds it with its functional basis
    /// (`modlat collection add` of one mesh): its pairwise maps to a few
    /// members, its basis solved with every other basis fixed, its module,
    /// shape, edges and basis files committed together. A collection of
    /// fewer than 10 members is then re-solved jointly, as the CLI does.
    /// `k` eigenpairs (at least the basis's 100). Returns a dict (neighbours,
    /// agreeing, seconds of the maps and of the solve, whether it replaced a
    /// member, synced).
    #[pyo3(signature = (v, f, name, source="", k=200, progress=None, replace=false))]
    #[allow(clippy::too_many_arguments)]
    fn _add_mesh_with_basis<'py>(
        &mut self,
        py: Python<'py>,
        v: PyReadonlyArray2<'py, f64>,
        f: PyReadonlyArray2<'py, i64>,
        name: &str,
        source: &str,
        k: usize,
        progress: Option<Py<PyAny>>,
        replace: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = mesh(&v, &f)?;
        if replace {
            Collection::check_name(name).map_err(to_py)?;
        } else {
            self.inner.check_new_name(name).map_err(to_py)?;
        }
        let options = modlat::network::BasisOptions::default();
        if k < options.stored_eigenpairs() {
            return Err(bad(format!(
                "k = {k} is below the {} eigenpairs a member's functional basis needs",
                options.stored_eigenpairs()
            )));
        }
        let resolved: modlat::ResolvedSpec =
            serde_json::from_str(self.inner.spec()).map_err(|e| bad(format!("collection spec: {e}")))?;
        let (spec, module_options, name) = (self.inner.spec().to_string(), *self.inner.options(), name.to_string());
        let observer = PyObserver::new(progress);
        let store = &self.store;
        let result = py.detach(|| -> PyResult<(modlat::network::MemberAdded, Option<modlat::network::DirSynced>)> {
            let shape = Shape::from_mesh_observed(&name, m, k, &observer).map_err(to_py)?.0;
            let d = shape.descriptors(&resolved).map_err(err)?;
            let names = d.columns.iter().map(|c| c.name.clone()).collect();
            let module = ShapeModule::build(shape.name(), &spec, names, d.values.as_ref(), &module_options)
                .map(|(m, _)| m)
                .map_err(|e| bad(format!("building the module of {name}: {}", crate::convert::message(&e))))?;
            let added = modlat::network::add_member(store, &shape, &module, source, replace, &options, &observer)
                .map_err(err)?;
            let members = added.added.collection.members().len();
            let synced = if (2..=YOUNG).contains(&members) {
                Some(modlat::network::sync_dir(store).map_err(err)?)
            } else {
                None
            };
            Ok((added, synced))
        });
        let (added, synced) = observer.wrap(result)?;
        let mut warnings = added.added.warnings.clone();
        warnings.extend(synced.as_ref().and_then(|s| s.warning.clone()));
        for w in &warnings {
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
                &std::ffi::CString::new(w.as_str()).unwrap_or_default(),
                1,
            )?;
        }
        self.inner = py.detach(|| self.store.read()).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("neighbours", added.neighbours.clone())?;
        d.set_item("agreeing", added.agreeing)?;
        d.set_item("maps_seconds", added.seconds.0)?;
        d.set_item("solve_seconds", added.seconds.1)?;
        d.set_item("replaced", added.added.replaced.is_some())?;
        d.set_item("synced", synced.is_some())?;
        Ok(d)
    }

    /// Re-solves every member's functional basis jointly from the stored
    /// pairwise maps (`modlat collection sync`); a dict (generation, members,
    /// edges, stale_edges, outvoted, seconds).
    fn sync<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = py.detach(|| modlat::network::sync_dir(&self.store)).map_err(err)?;
        if let Some(w) = &s.warning {
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
                &std::ffi::CString::new(w.as_str()).unwrap_or_default(),
                1,
            )?;
        }
        self.inner = py.detach(|| self.store.read()).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("generation", s.generation)?;
        d.set_item("members", s.members)?;
        d.set_item("edges", s.edges)?;
        d.set_item("stale_edges", s.stale_edges)?;
        d.set_item("outvoted", s.outvoted)?;
        d.set_item("seconds", s.seconds)?;
        Ok(d)
    }

    /// The point map `src → dst` through the collection (`modlat collection
    /// map`): for each vertex of `src` its 0-based image on `dst` (int64),
    /// and a dict with its round trip (`cycle_error`) and `confidence`.
    fn point_map<'py>(
        &self,
        py: Python<'py>,
        src: &str,
        dst: &str,
    ) -> PyResult<(Bound<'py, numpy::PyArray1<i64>>, Bound<'py, PyDict>)> {
        let m =
            py.detach(|| modlat::network::DirPair::read(&self.store, src, dst).and_then(|p| p.map())).map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("cycle_error", m.cycle_error)?;
        d.set_item("confidence", m.confidence)?;
        d.set_item("embedding_gap", m.embedding_gap)?;
        d.set_item("member_residuals", m.member_residuals.to_vec())?;
        Ok((crate::convert::indices(py, m.map.images()), d))
    }

    /// Functions (|V_src| × m, or one |V_src| vector) carried from member
    /// `src` to member `dst` through the collection (`modlat collection
    /// transfer`): |V_dst| × m (or |V_dst|).
    fn transfer<'py>(
        &self,
        py: Python<'py>,
        src: &str,
        dst: &str,
        functions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        use modlat::Transfer;
        let (f, one) = crate::convert::functions(functions)?;
        let g = py
            .detach(|| -> Result<faer::Mat<f64>, modlat::Error> {
                let pair = modlat::network::DirPair::read(&self.store, src, dst)?;
                Ok(pair.transfer()?.transfer(f.as_ref())?.values)
            })
            .map_err(err)?;
        if one {
            Ok(array1(py, g.col(0).iter().copied().collect()).into_any())
        } else {
            Ok(array2(py, g.as_ref()).into_any())
        }
    }

    /// Checks every member's module file and lists unrecorded files
    /// (`modlat collection check`), as JSON text.
    fn _check(&self, py: Python<'_>) -> PyResult<String> {
        report_json(&py.detach(|| self.store.check()).map_err(to_py)?)
    }

    /// Repairs what `check` finds (`modlat collection check --repair`) and
    /// reads the collection again; the report as JSON text.
    fn _repair(&mut self, py: Python<'_>) -> PyResult<String> {
        let report = py.detach(|| self.store.repair()).map_err(to_py)?;
        self.inner = py.detach(|| self.store.read()).map_err(to_py)?;
        report_json(&report)
    }

    /// Reads member `name`'s module (checked against its recorded size and
    /// checksum). A name or file another writer changed since the last read
    /// is looked up again.
    fn module(&mut self, py: Python<'_>, name: &str) -> PyResult<PyShapeModule> {
        let first = py.detach(|| self.store.module(&self.inner, name));
        let module = match first {
            Ok(m) => m,
            Err(_) => {
                self.inner = py.detach(|| self.store.read()).map_err(to_py)?;
                py.detach(|| self.store.module(&self.inner, name)).map_err(to_py)?
            }
        };
        Ok(PyShapeModule { inner: module })
    }

    /// The members in order, as dicts (name, file, source, n_vertices, rank, cond, bytes, checksum).
    #[getter]
    fn members<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for m in self.inner.members() {
            let d = PyDict::new(py);
            d.set_item("name", &m.name)?;
            d.set_item("file", &m.file)?;
            d.set_item("source", &m.source)?;
            d.set_item("n_vertices", m.n_vertices)?;
            d.set_item("rank", m.rank)?;
            d.set_item("cond", m.cond)?;
            d.set_item("bytes", m.bytes)?;
            d.set_item("checksum", &m.checksum)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The member names in order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.members().iter().map(|m| m.name.clone()).collect()
    }

    /// The resolved descriptor spec every member shares (JSON).
    #[getter]
    fn spec(&self) -> &str {
        self.inner.spec()
    }

    /// The directory.
    #[getter]
    fn dir(&self) -> PathBuf {
        self.store.path().to_path_buf()
    }

    /// The manifest (the state as last read, journal included) as JSON text.
    #[getter]
    fn manifest(&self) -> String {
        self.inner.to_json()
    }

    /// A collection object for `dir` with this manifest, without touching
    /// the disk (for pickling; workers only call `build_module`).
    #[staticmethod]
    fn _restore(dir: PathBuf, manifest: &str) -> PyResult<Self> {
        Ok(Self { store: CollectionDir::new(dir), inner: Collection::from_json(manifest).map_err(to_py)? })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = py.get_type::<Self>().getattr("_restore")?;
        let this = slf.borrow();
        let args = (this.store.path().to_path_buf(), this.inner.to_json()).into_pyobject(py)?;
        PyTuple::new(py, [ctor.into_any(), args.into_any()])
    }

    fn __len__(&self) -> usize {
        self.inner.members().len()
    }

    fn __repr__(&self) -> String {
        format!("Collection(dir={:?}, members={})", self.store.path().display().to_string(), self.inner.members().len())
    }
}
