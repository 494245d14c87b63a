"""Collection builds on Dask (``dask.distributed``).

Building a collection is a map over shapes (each module from its own shape
alone, paper section 3) and a merge of the manifest. :func:`build_collection`
runs the map as one Dask task per mesh and the merge on the client, in the
order the meshes were given, so the directory it writes is the same, byte
for byte, as the serial build (:func:`build_collection_serial`, or ``modlat
collection add DIR MESH... --spec SPEC`` with the same mesh paths): module
builds are deterministic and the manifest lists members in input order.

On one machine::

    from dask.distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1) as cluster, Client(cluster) as client:
        modlat.distributed.build_collection(client, meshes, "out/coll", "hks:50,wks:50,curv:50")

On a real cluster, start a scheduler (``dask scheduler``) and workers
(``dask worker tcp://SCHEDULER:8786 --nthreads 1``, one per core or two:
each module build already uses a few threads), install this package on
every worker (``pip install ./python``), and connect with
``Client("tcp://SCHEDULER:8786")``. The mesh paths must be readable by the
workers (a shared file system, or pass ``(name, V, F)`` tuples instead of
paths: the arrays then travel through the scheduler). The module files
come back to the client as bytes and the client writes them (``storage=None``,
the default); with ``storage=DIR`` on a shared file system every worker
writes its ``<name>.mlsm`` there itself and returns only its digest, so no
module travels through the scheduler. ``DIR`` may be the collection
directory: workers then write into its ``.staging`` subdirectory, and each
module enters the collection only through :meth:`modlat.Collection.add` on
the client (the same locked, journaled add as ``modlat collection add``, so
other writers may add to the collection meanwhile), after which its staged
file is removed. Object storage (S3, GCS) works through ``storage=None``:
upload the finished directory; a bucket mount (s3fs, gcsfuse) has neither the
atomic renames nor the locks a shared collection needs, but serves as
``storage``.
"""

from __future__ import annotations

import hashlib
import os

import modlat

__all__ = ["build_collection", "build_collection_serial", "build_member"]


def _load(mesh):
    """(name, V, F, source) of a mesh path or a (name, V, F) tuple."""
    if isinstance(mesh, (str, os.PathLike)):
        path = os.fspath(mesh)
        v, f = modlat.read_mesh(path)
        return os.path.splitext(os.path.basename(path))[0], v, f, path
    name, v, f = mesh
    return name, v, f, name


def _resolve(mesh, spec, k):
    _, v, f, _ = _load(mesh)
    return modlat.resolve_spec(v, f, spec, k)


def build_member(collection_state, mesh, k=200, storage=None):
    """The map step: the module of one mesh as a member of the collection
    (its spec and options). Returns ``(name, source, payload)``: the
    ``.mlsm`` bytes, or with ``storage`` a directory the module is written
    to and its SHA-256 digest."""
    dir, manifest = collection_state
    collection = modlat._restore_collection(dir, manifest)
    name, v, f, source = _load(mesh)
    module = collection.build_module(v, f, name, k)
    data = module.to_bytes()
    if storage is None:
        return name, source, data
    storage = _staging(dir, storage)
    os.makedirs(storage, exist_ok=True)
    path = os.path.join(storage, f"{name}.mlsm")
    module.save(path)
    return name, source, ("file", path, hashlib.sha256(data).hexdigest())


def _staging(dir, storage):
    """Where workers write with ``storage``: the collection directory's
    ``.staging`` when ``storage`` is the collection directory (its own files
    are written only by :meth:`modlat.Collection.add`), else ``storage``."""
    storage = os.fspath(storage)
    if os.path.isdir(storage) and os.path.isdir(dir) and os.path.samefile(storage, dir):
        return os.path.join(storage, ".staging")
    return storage


def _merge(collection, results):
    staging = os.path.join(os.fspath(collection.dir), ".staging")
    for name, source, payload in results:
        staged = None
        if isinstance(payload, tuple):
            _, path, digest = payload
            with open(path, "rb") as fh:
                data = fh.read()
            if hashlib.sha256(data).hexdigest() != digest:
                raise modlat.ModlatError(f"{path} changed after its worker wrote it")
            if os.path.dirname(os.path.abspath(path)) == os.path.abspath(staging):
                staged = path
        else:
            data = payload
        module = modlat.ShapeModule.from_bytes(data)
        if module.name != name:
            raise modlat.ModlatError(f"the module built for '{name}' is named '{module.name}'")
        collection.add(module, source)
        if staged is not None:
            os.remove(staged)
    if os.path.isdir(staging) and not os.listdir(staging):
        os.rmdir(staging)
    return collection


def _create(dir, spec, meshes, k, method, resolve):
    if not meshes:
        raise modlat.ModlatError("no meshes to build a collection from")
    names = [_load_name(m) for m in meshes]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise modlat.ModlatError(f"two meshes are both named '{name}': rename one")
    resolved = spec if spec.lstrip().startswith("{") else resolve(meshes[0], spec, k)
    return modlat.Collection.create(dir, resolved, method)


def _load_name(mesh):
    if isinstance(mesh, (str, os.PathLike)):
        return os.path.splitext(os.path.basename(os.fspath(mesh)))[0]
    return mesh[0]


def build_collection_serial(meshes, dir, spec, k=200, method=None):
    """Build a collection in ``dir`` from ``meshes`` (paths, or ``(name, V,
    F)`` tuples) one after the other: the reference the distributed build
    equals. ``spec`` is resolved on the first mesh unless already resolved."""
    collection = _create(dir, spec, meshes, k, method, _resolve)
    state = (os.fspath(dir), collection.manifest)
    return _merge(collection, (build_member(state, m, k) for m in meshes))


def build_collection(client, meshes, dir, spec, k=200, method=None, storage=None):
    """Build a collection in ``dir`` on a Dask cluster: one task per mesh
    (``build_member``), then the manifest merge on the client in input
    order. ``client`` is a ``dask.distributed.Client``; ``meshes`` paths the
    workers can read, or ``(name, V, F)`` tuples; ``spec`` is resolved on the
    first mesh (on a worker) unless already resolved; ``storage`` as in the
    module docs. Returns the :class:`modlat.Collection`; equal byte for byte
    to :func:`build_collection_serial` on the same input."""
    meshes = list(meshes)

    def resolve(mesh, spec, k):
        return client.submit(_resolve, mesh, spec, k, pure=False).result()

    collection = _create(dir, spec, meshes, k, method, resolve)
    state = (os.fspath(dir), collection.manifest)
    futures = [
        client.submit(build_member, state, m, k, storage, key=f"modlat-member-{i}-{_load_name(m)}", pure=False)
        for i, m in enumerate(meshes)
    ]
    # Results are gathered in input order, so the manifest lists the
    # members as the serial build does, whichever worker finished first.
    return _merge(collection, client.gather(futures))
