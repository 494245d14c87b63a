"""modlat: shape correspondence through modular latent spaces.

Ganapathi-Subramanian, Diamanti, Guibas, *Modular Latent Spaces for Shape
Correspondences* (SGP 2018), with the Rust core underneath (the ``modlat``
crates of this repository; the bindings are ``modlat._modlat``).

Meshes are ``(V, F)`` pairs as pyFM and potpourri3d take them: ``V`` an
``(n, 3)`` array of positions, ``F`` an ``(m, 3)`` array of 0-based vertex
indices. Any dtype, memory order or striding is accepted: arrays are
converted to float64 / int64 first (an index array with non-integral
values is an error). Per-vertex matrices are ``(n, m)``: rows are
vertices. Results are new float64 / int64 arrays.

Every long call releases the GIL and takes an optional ``progress``
callable ``progress(task, done, total, detail)`` (``total`` may be
``None``), called from the computation's progress events (``eigensolve``,
``descriptors``, ``transport``, ...). An exception it raises is re-raised
when the call returns.

Errors of the core raise :class:`ModlatError` (a ``ValueError``) carrying
the Rust message with its causes; numerical failures (valid input, but an
eigensolver that did not converge or a system singular at run time) raise
its subclass :class:`NumericalError`; unreadable or unwritable files raise
``OSError``.

Main entry points: :func:`read_mesh`, :func:`write_mesh`, :func:`spectrum`,
:func:`descriptors`, :class:`ShapeModule`, :class:`Collection`,
:func:`transfer`, :func:`point_map`, :func:`zoomout`,
:func:`nearest_point_map`, :func:`transfer_segmentation`, and
:mod:`modlat.distributed` for collection builds on Dask.
"""

from __future__ import annotations

import json as _json
import os as _os

import numpy as _np

from . import _modlat

ModlatError = _modlat.ModlatError
NumericalError = _modlat.NumericalError

__all__ = [
    "ModlatError",
    "NumericalError",
    "read_mesh",
    "write_mesh",
    "spectrum",
    "resolve_spec",
    "descriptors",
    "ShapeModule",
    "Collection",
    "transfer",
    "point_map",
    "zoomout",
    "nearest_point_map",
    "transfer_segmentation",
]


def _floats(a, name, ndim=None, cols=None):
    """``a`` as a float64 array (a copy only when needed), shape-checked."""
    try:
        out = _np.asarray(a, dtype=_np.float64)
    except (TypeError, ValueError) as e:
        raise ModlatError(f"{name} must be a numeric array: {e}") from None
    if ndim is not None and out.ndim != ndim:
        raise ModlatError(f"{name} must be {ndim}-dimensional, got shape {out.shape}")
    if cols is not None and out.shape[1] != cols:
        raise ModlatError(f"{name} must have shape (n, {cols}), got {out.shape}")
    return out


def _ints(a, name, ndim=None, cols=None):
    """``a`` as an int64 array; non-integral or out-of-range values are errors."""
    arr = _np.asarray(a)
    if arr.dtype.kind == "b" or arr.dtype.kind not in "iuf":
        raise ModlatError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.dtype.kind == "f":
        if not _np.all(_np.isfinite(arr)) or not _np.all(arr == _np.round(arr)):
            raise ModlatError(f"{name} holds non-integral values")
    if arr.dtype.kind == "u" and arr.size and arr.max() > _np.iinfo(_np.int64).max:
        raise ModlatError(f"{name} holds values beyond int64")
    out = arr.astype(_np.int64, copy=False)
    if ndim is not None and out.ndim != ndim:
        raise ModlatError(f"{name} must be {ndim}-dimensional, got shape {out.shape}")
    if cols is not None and out.shape[1] != cols:
        raise ModlatError(f"{name} must have shape (m, {cols}), got {out.shape}")
    return out


def _mesh(v, f, suffix=""):
    return _floats(v, "V" + suffix, 2, 3), _ints(f, "F" + suffix, 2, 3)


def _method(method):
    if method is None:
        return None
    if isinstance(method, str):
        return method
    return _json.dumps(method)


def read_mesh(path):
    """Read and validate a mesh file (OFF, OBJ or PLY).

    Returns ``(V, F)``: ``V`` (n, 3) float64, ``F`` (m, 3) int64, 0-based
    (polygons fan-triangulated). Vertex order is the file's.
    """
    return _modlat.read_mesh(_os.fspath(path))


def write_mesh(path, V, F, scalars=None):
    """Write a mesh: ``.off``, or ``.ply`` with an optional per-vertex scalar
    (stored as a ``quality`` property and as viridis colours)."""
    v, f = _mesh(V, F)
    s = None if scalars is None else _floats(scalars, "scalars", 1)
    _modlat.write_mesh(_os.fspath(path), v, f, s)


def spectrum(V, F, k, mass="barycentric", tol=None, progress=None):
    """The ``k`` smallest eigenpairs of ``L phi = lambda M phi``.

    ``L`` is the cotangent stiffness matrix (positive semi-definite),
    ``M`` the mass matrix (``barycentric``, ``voronoi`` or ``galerkin``).
    Returns ``(evals, evecs, mass)``: ``evals`` (k,) ascending, ``evecs``
    (n, k) M-orthonormal, each with its largest-magnitude entry positive,
    ``mass`` (n,) the lumped diagonal (row sums for ``galerkin``). Same
    numbers as ``modlat spectrum``.
    """
    v, f = _mesh(V, F)
    return _modlat.spectrum(v, f, int(k), mass, tol, progress)


def resolve_spec(V, F, spec, k=200):
    """Resolve a descriptor spec (``hks:50,wks:50,curv:50``, ...) on a mesh.

    Returns the resolved spec as JSON: absolute times, energies and scales
    fixed on this shape. Pass it as ``spec`` on other shapes so that their
    descriptors correspond (a module's ``spec`` is the same string).
    """
    v, f = _mesh(V, F)
    return _modlat.resolve_spec(v, f, spec, int(k))


def descriptors(V, F, spec, k=200, mass="barycentric", normalize=False, progress=None):
    """Descriptor functions of a mesh.

    ``spec`` is a spec string (scales resolved on this mesh, with ``k``
    eigenpairs) or a resolved spec (:func:`resolve_spec`,
    :attr:`ShapeModule.spec`). Returns ``(D, names)``: ``D`` (n, N) float64
    raw values (min-max normalised columns with ``normalize``), ``names``
    the N column names. Same numbers as ``modlat descriptors``.
    """
    v, f = _mesh(V, F)
    return _modlat.descriptors(v, f, spec, int(k), mass, bool(normalize), progress)


class ShapeModule:
    """One shape's latent space (paper section 3): SVD dictionary, diffusion
    embedding and de-embedder, built from that shape's descriptors alone.

    Build with :meth:`from_mesh` or :meth:`from_descriptors`; save and load
    ``.mlsm`` files with :meth:`save` / :meth:`load`. Modules pickle (as
    their ``.mlsm`` bytes). Attributes: ``name``, ``spec`` (the
    correspondence key), ``columns``, ``n_vertices``, ``n_descriptors``,
    ``rank``, ``cond``, ``projection_loss``.
    """

    __slots__ = ("_inner",)

    def __init__(self, inner):
        if not isinstance(inner, _modlat.ShapeModule):
            raise TypeError("build a ShapeModule with ShapeModule.from_mesh, from_descriptors or load")
        self._inner = inner

    @classmethod
    def from_mesh(cls, V, F, spec, k=200, name="shape", method=None, progress=None):
        """The module of a mesh, from the descriptors of ``spec`` (resolved on
        this mesh unless already resolved) with ``k`` eigenpairs, as
        ``modlat build``. ``method``: a dict of method options as in the
        ``method`` table of the experiment configs (``{"module":
        {"neighbors": 3}, "solve": {"solver": "lm"}}``)."""
        v, f = _mesh(V, F)
        return cls(_modlat.ShapeModule.from_mesh(v, f, spec, int(k), name, _method(method), progress))

    @classmethod
    def from_descriptors(cls, D, key="samples", names=None, name="shape", method=None, normalize=True):
        """A module from a training matrix ``D`` (n, N): rows are the points of
        any domain, columns the N training functions (``modlat build
        --samples``). Modules correspond when they share ``key`` and N."""
        d = _floats(D, "D", 2)
        return cls(
            _modlat.ShapeModule.from_descriptors(d, key, names, name, _method(method), bool(normalize))
        )

    @classmethod
    def load(cls, path):
        """Read a ``.mlsm`` file."""
        return cls(_modlat.ShapeModule.load(_os.fspath(path)))

    @classmethod
    def from_bytes(cls, data):
        """A module from the bytes of a ``.mlsm`` file."""
        return cls(_modlat.ShapeModule.from_bytes(bytes(data)))

    def save(self, path):
        """Write the module as a ``.mlsm`` file (atomically)."""
        self._inner.save(_os.fspath(path))

    def to_bytes(self):
        """The ``.mlsm`` bytes."""
        return self._inner.to_bytes()

    def __reduce__(self):
        return (ShapeModule.from_bytes, (self.to_bytes(),))

    def __getattr__(self, attr):
        if attr.startswith("_"):
            raise AttributeError(attr)
        return getattr(self._inner, attr)

    def __repr__(self):
        return repr(self._inner)


def transfer(src, dst, functions, method=None, efficient=False, progress=None):
    """Latent transport of functions from ``src``'s shape to ``dst``'s
    (paper Eq. 8), as ``modlat transfer``.

    ``functions``: (n_src, m) or (n_src,); returns (n_dst, m) or (n_dst,).
    Each function is normalised as the module's training descriptors were,
    carried, and mapped back to its own range. ``efficient`` selects the
    section 3.6 formula; ``method`` holds solver options (see
    :meth:`ShapeModule.from_mesh`).
    """
    f = _floats(functions, "functions")
    if f.ndim not in (1, 2):
        raise ModlatError(f"functions must be 1- or 2-dimensional, got shape {f.shape}")
    return _modlat.transfer(_unwrap(src), _unwrap(dst), f, _method(method), bool(efficient), progress)


def _unwrap(module):
    if isinstance(module, ShapeModule):
        return module._inner
    if isinstance(module, _modlat.ShapeModule):
        return module
    raise TypeError(f"expected a modlat.ShapeModule, got {type(module).__name__}")


class Collection:
    """A directory of shape modules sharing one descriptor spec:
    ``collection.json`` (spec, build options, members), its journal
    ``collection.journal``, the lock file ``collection.lock`` and one
    ``<name>.mlsm`` per member, kept by the same code as ``modlat
    collection``. Adding a shape builds only its module; any number of
    threads and processes may add at once (none is lost), and a writer killed
    part-way leaves a collection that opens (:meth:`check`, :meth:`repair`).
    :mod:`modlat.distributed` builds many on a Dask cluster. The object keeps
    the state of its last read or add; :meth:`refresh` reads again."""

    __slots__ = ("_inner",)

    def __init__(self, inner):
        self._inner = inner

    @classmethod
    def create(cls, dir, spec, method=None):
        """Create an empty collection in ``dir``; ``spec`` must be resolved
        (:func:`resolve_spec` on the first mesh)."""
        return cls(_modlat.Collection.create(_os.fspath(dir), spec, _method(method)))

    @classmethod
    def open(cls, dir):
        """Open the collection in ``dir``."""
        return cls(_modlat.Collection.open(_os.fspath(dir)))

    def refresh(self):
        """Read the collection again (members other writers added since)."""
        self._inner.refresh()
        return self

    def build_module(self, V, F, name, k=200, progress=None, replace=False):
        """The module a mesh would get as member ``name`` (this collection's
        spec and options, ``k`` eigenpairs), without adding it. The name must
        be new unless ``replace``."""
        v, f = _mesh(V, F)
        return ShapeModule(self._inner.build_module(v, f, name, int(k), progress, bool(replace)))

    def add(self, module, source="", replace=False):
        """Add a built module: ``<name>.mlsm`` is written in full, then its
        record, under the directory's lock. A name already in the collection
        (also one another writer added meanwhile) raises ``ModlatError``
        unless ``replace``, which puts the module in that member's place.
        Returns whether a member was replaced."""
        return self._inner.add(_unwrap(module), source, bool(replace))

    def add_mesh(self, V, F, name, source="", k=200, progress=None, replace=False):
        """Build a mesh's module and add it (``modlat collection add``)."""
        module = self.build_module(V, F, name, k, progress, replace)
        self.add(module, source, replace)
        return module

    def add_with_basis(self, V, F, name, source="", k=200, progress=None, replace=False):
        """Build a mesh's module and add it with its functional basis, as
        ``modlat collection add`` does: its pairwise maps to a few members
        (the default point map), its basis solved with every other member's
        fixed, all its files committed together; a collection of at most 10
        members is then re-solved jointly. ``k`` eigenpairs (at least 100).
        Members added by :meth:`add` or :meth:`add_mesh` have no basis and
        are left out of :meth:`point_map`, :meth:`transfer` and :meth:`sync`.
        Returns a dict: neighbours, agreeing, maps_seconds, solve_seconds,
        replaced, synced."""
        v, f = _mesh(V, F)
        return self._inner._add_mesh_with_basis(v, f, name, source, int(k), progress, bool(replace))

    def sync(self):
        """Re-solve every member's functional basis jointly from the stored
        pairwise maps (``modlat collection sync``), the next generation. A
        dict: generation, members, edges, stale_edges, outvoted, seconds."""
        return self._inner.sync()

    def point_map(self, src, dst):
        """The point map from member ``src`` to member ``dst`` through the
        collection (``modlat collection map``): the 0-based image on ``dst``
        of each vertex of ``src`` (int64), and a dict with its round trip
        ``cycle_error`` and ``confidence`` (in (0, 1], higher is better)."""
        return self._inner.point_map(src, dst)

    def transfer(self, src, dst, functions):
        """Carry functions (|V_src| × m, or one |V_src| vector) from member
        ``src`` to member ``dst`` through the collection (``modlat collection
        transfer``): |V_dst| × m (or |V_dst|)."""
        return self._inner.transfer(src, dst, _np.ascontiguousarray(functions, dtype=_np.float64))

    def check(self):
        """Check every member's module file (it exists, has the recorded size
        and checksum, holds that shape with the collection's spec) and list the
        files no record lists (``modlat collection check --json``): a dict with
        ``problems`` and ``notes`` (lists of dicts with ``kind``, ``file``,
        ``name``, ``detail``); the check passed when ``problems`` is empty."""
        return _json.loads(self._inner._check())

    def repair(self):
        """Repair what :meth:`check` finds (``modlat collection check
        --repair``): adopt unrecorded modules of this spec, drop entries whose
        module is gone, remove what killed writers left. Returns the check of
        the result, with what was done under ``repaired``."""
        return _json.loads(self._inner._repair())

    def module(self, name):
        """Member ``name``'s module."""
        return ShapeModule(self._inner.module(name))

    @property
    def members(self):
        """The members in order: dicts of name, file, source, n_vertices, rank, cond, bytes, checksum."""
        return self._inner.members

    @property
    def names(self):
        """The member names in order."""
        return self._inner.names

    @property
    def spec(self):
        """The resolved descriptor spec every member shares (JSON)."""
        return self._inner.spec

    @property
    def dir(self):
        """The collection's directory."""
        return self._inner.dir

    @property
    def manifest(self):
        """The manifest as JSON text."""
        return self._inner.manifest

    def __len__(self):
        return len(self._inner)

    def __reduce__(self):
        return (_restore_collection, (_os.fspath(self.dir), self.manifest))

    def __repr__(self):
        return repr(self._inner)


def _restore_collection(dir, manifest):
    return Collection(_modlat.Collection._restore(dir, manifest))


def point_map(V1, F1, V2, F2, method="shells", k=50, k_max=100, step=5, with_confidence=False):
    """A point map from shape 1 to shape 2, as ``modlat pointmap``: for
    every vertex of shape 1 its 0-based image on shape 2 (int64, n1).

    Methods: ``shells`` (default: intrinsic and rigid hypotheses, each
    refined by a smooth-shells alignment, the best fit kept),
    ``fmap-orient-zoomout`` (the WKS functional-map energy with the
    orientation-preserving term, size ``k``, refined by ZoomOut to ``k_max``
    by ``step``), ``fmap-orient-discrete`` (the same fit, both directions
    refined together by bijective ZoomOut on the same schedule),
    ``fmap-energy-zoomout`` (the same without the orientation
    term), ``pool-fmap-zoomout`` (functional map on the
    ``hks:50,wks:50,curv:50`` pool, then ZoomOut), ``fmap`` /
    ``fmap-zoomout`` (classical WKS functional map), ``descriptor-nn`` /
    ``descriptor-nn-zoomout``. ``k``, ``k_max`` and ``step`` set the ZoomOut
    methods.

    With ``with_confidence=True`` returns ``(images, confidence)``, the
    confidence a dict with ``value`` (in [0, 1]; below 0.3 the map probably
    holds a flipped or misplaced part), ``fit``, ``reversed`` and
    ``coverage``, as ``modlat pointmap --json`` prints them.
    """
    v1, f1 = _mesh(V1, F1, "1")
    v2, f2 = _mesh(V2, F2, "2")
    images, (value, fit, reversed_, coverage) = _modlat.point_map(
        v1, f1, v2, f2, method, int(k), int(k_max), int(step)
    )
    if with_confidence:
        return images, {"value": value, "fit": fit, "reversed": reversed_, "coverage": coverage}
    return images


def zoomout(V1, F1, V2, F2, initial, k_start=20, k_end=100, step=5):
    """ZoomOut (Melzi et al. 2019): refine ``initial``, a point map from
    shape 1 to shape 2 (0-based images, n1 entries), on spectral bases of
    growing size; returns the refined map (int64, n1)."""
    v1, f1 = _mesh(V1, F1, "1")
    v2, f2 = _mesh(V2, F2, "2")
    init = _ints(initial, "initial", 1)
    return _modlat.zoomout(v1, f1, v2, f2, init, int(k_start), int(k_end), int(step))


def nearest_point_map(source, target):
    """For each row of ``source`` (n1, d), the index of the nearest row of
    ``target`` (n2, d) (int64, n1): the point map of two embeddings."""
    a = _floats(source, "source", 2)
    b = _floats(target, "target", 2)
    return _modlat.nearest_point_map(a, b)


def transfer_segmentation(
    V1,
    F1,
    V2,
    F2,
    face_labels,
    method=None,
    post=None,
    train="hks:50,wks:50,curv:50",
    fmap_k=20,
    zoomout_to=60,
    k=200,
    options=None,
    progress=None,
):
    """Carry a per-face segmentation of shape 1 to shape 2 (paper section
    4.2), as ``modlat transfer-seg`` (``None`` takes its defaults).

    The part indicators (area shares) travel by ``method``: ``deform``
    (default; see below), ``consensus`` (of the ``deform``, ``orient`` and
    ``rigid`` labellings, the one that agrees best with the other two), ``zoomout`` (the point map
    of a classical functional map of size ``fmap_k`` on the ``train``
    descriptors, refined by ZoomOut to ``zoomout_to``), ``orient`` (the
    default point map of :func:`point_map`), ``rigid`` / ``rigid-zoomout``
    (a rigid alignment of shape 2 onto shape 1, nearest neighbours, then
    ZoomOut), ``affine`` (the rigid alignment, then affine ICP),
    ``deform`` / ``deform-zoomout`` (the rigid alignment, an
    affine one, then a smooth deformation of shape 2 onto shape 1 in its
    eigenfunctions, nearest neighbours, then ZoomOut), ``pointmap`` (the functional map's point map without ZoomOut)
    or ``latent`` (transport through both shapes' latent spaces trained on
    ``train``). The argmax is then cleaned by ``post``: ``refine`` (default:
    the boundary refinement on the target's creases, then ``clean``),
    ``clean`` (the largest connected component of every label), ``paper``
    (the paper's post-processing), ``keep`` (the paper's, sparing every
    label's largest component) or ``none``. Returns ``(face_labels (m2,),
    vertex_labels (n2,))`` int64, in the source's label ids. An unknown
    ``method`` or ``post`` raises :class:`ModlatError` listing the choices.
    """
    v1, f1 = _mesh(V1, F1, "1")
    v2, f2 = _mesh(V2, F2, "2")
    labels = _ints(face_labels, "face_labels", 1)
    return _modlat.transfer_segmentation(
        v1,
        f1,
        v2,
        f2,
        labels,
        None if method is None else str(method),
        None if post is None else str(post),
        train,
        int(fmap_k),
        int(zoomout_to),
        int(k),
        _method(options),
        progress,
    )
