"""modlat from Python: the CLI's numbers, scipy's eigenvalues, array
conversions, progress callbacks and the GIL."""

import json
import pickle
import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import modlat
from conftest import WOLF0, WOLF1


def cotan_and_mass(v, f):
    """Cotangent stiffness L (PSD) and lumped barycentric mass, assembled
    here with numpy/scipy, independently of the Rust code."""
    n = len(v)
    rows, cols, vals = [], [], []
    area = np.zeros(n)
    for i, j, k in [(0, 1, 2), (1, 2, 0), (2, 0, 1)]:
        a, b, c = v[f[:, i]], v[f[:, j]], v[f[:, k]]
        u, w = b - a, c - a
        cot = np.einsum("ij,ij->i", u, w) / np.linalg.norm(np.cross(u, w), axis=1)
        # The angle at vertex i weights the opposite edge (j, k).
        rows += [f[:, j], f[:, k]]
        cols += [f[:, k], f[:, j]]
        vals += [-0.5 * cot, -0.5 * cot]
    tri = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    for c in range(3):
        np.add.at(area, f[:, c], tri / 3)
    off = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    lap = off - sp.diags(np.asarray(off.sum(axis=1)).ravel())
    return lap.tocsc(), area


def test_read_mesh_gives_float64_vertices_and_int64_faces(wolves):
    v, f, _, _ = wolves
    assert v.dtype == np.float64 and v.shape == (4344, 3)
    assert f.dtype == np.int64 and f.shape == (8684, 3)
    assert f.min() == 0 and f.max() == len(v) - 1
    # The first vertex of the file, as written in it.
    first = WOLF0.read_text().splitlines()[2].split()
    assert np.array_equal(v[0], np.array([float(x) for x in first[:3]]))


def test_write_mesh_round_trips(tmp_path, wolves):
    v, f, _, _ = wolves
    modlat.write_mesh(tmp_path / "w.off", v, f)
    v2, f2 = modlat.read_mesh(tmp_path / "w.off")
    assert np.array_equal(f, f2) and np.allclose(v, v2, rtol=1e-15, atol=0)
    modlat.write_mesh(tmp_path / "w.ply", v, f, scalars=v[:, 2])
    v3, f3 = modlat.read_mesh(tmp_path / "w.ply")
    assert np.array_equal(f, f3) and np.allclose(v, v3, rtol=1e-6)


def test_spectrum_equals_the_cli(tmp_path, cli, wolves):
    v, f, _, _ = wolves
    cli("spectrum", WOLF0, "--eigs", 30, "--out", tmp_path / "s.npz")
    ref = np.load(tmp_path / "s.npz")
    evals, evecs, mass = modlat.spectrum(v, f, 30)
    assert evals.dtype == evecs.dtype == mass.dtype == np.float64
    assert np.array_equal(evals, ref["evals"])
    assert np.array_equal(evecs, ref["evecs"])
    assert np.array_equal(mass, ref["mass"])


def test_eigenvalues_equal_scipys_on_the_same_matrices(wolves):
    v, f, _, _ = wolves
    lap, area = cotan_and_mass(v, f)
    evals, evecs, mass = modlat.spectrum(v, f, 20)
    assert np.allclose(mass, area, rtol=1e-12)
    ref = np.sort(sla.eigsh(lap, k=20, M=sp.diags(area).tocsc(), sigma=-1e-6, which="LM")[0])
    assert abs(evals[0]) < 1e-9 and abs(ref[0]) < 1e-9
    assert np.allclose(evals[1:], ref[1:], rtol=1e-9)
    # M-orthonormal eigenvectors that satisfy L phi = lambda M phi.
    assert np.allclose(evecs.T @ (mass[:, None] * evecs), np.eye(20), atol=1e-9)
    resid = lap @ evecs - (mass[:, None] * evecs) * evals
    assert np.abs(resid).max() < 1e-8 * np.abs(lap).max()


def test_descriptors_equal_the_cli(tmp_path, cli, wolves):
    v, f, _, _ = wolves
    spec = "hks:5,wks:5,curv:3"
    cli("descriptors", WOLF0, "--spec", spec, "--eigs", 50, "--out", tmp_path / "d.npy", "--names", tmp_path / "n.json")
    d, names = modlat.descriptors(v, f, spec, k=50)
    ref = np.load(tmp_path / "d.npy")
    meta = json.loads((tmp_path / "n.json").read_text())
    assert d.shape == (4344, 13) and len(names) == 13
    assert np.array_equal(d, ref)
    assert names == [c["name"] for c in meta["columns"]]


def build_cli_modules(cli, tmp_path, spec):
    a, b = tmp_path / "a.mlsm", tmp_path / "b.mlsm"
    cli("build", WOLF0, "--spec", spec, "--eigs", 50, "--out", a)
    cli("build", WOLF1, "--spec-from", a, "--eigs", 50, "--out", b)
    return a, b


def test_modules_and_transfer_equal_the_cli(tmp_path, cli, wolves):
    v0, f0, v1, f1 = wolves
    a, b = build_cli_modules(cli, tmp_path, "hks:10,wks:10,curv:5")
    ma = modlat.ShapeModule.from_mesh(v0, f0, "hks:10,wks:10,curv:5", k=50, name="wolf0")
    mb = modlat.ShapeModule.from_mesh(v1, f1, ma.spec, k=50, name="wolf1")
    assert ma.to_bytes() == a.read_bytes()
    assert mb.to_bytes() == b.read_bytes()
    functions, _ = modlat.descriptors(v0, f0, "hks:3", k=50)
    np.save(tmp_path / "f.npy", functions)
    cli("transfer", "--from", a, "--to", b, "--input", tmp_path / "f.npy", "--out", tmp_path / "g.npy")
    moved = modlat.transfer(ma, mb, functions)
    assert moved.shape == (len(v1), 3)
    assert np.array_equal(moved, np.load(tmp_path / "g.npy"))
    # A single function comes back as a vector; loaded modules transfer the same.
    one = modlat.transfer(modlat.ShapeModule.load(a), modlat.ShapeModule.load(b), functions[:, 0])
    assert one.shape == (len(v1),) and np.array_equal(one, moved[:, 0])


def test_module_save_load_and_pickle(tmp_path, wolves):
    v0, f0, _, _ = wolves
    m = modlat.ShapeModule.from_mesh(v0, f0, "hks:8,wks:8", k=40, name="w")
    m.save(tmp_path / "w.mlsm")
    assert modlat.ShapeModule.load(tmp_path / "w.mlsm").to_bytes() == m.to_bytes()
    assert pickle.loads(pickle.dumps(m)).to_bytes() == m.to_bytes()
    assert m.name == "w" and m.n_vertices == 4344 and m.n_descriptors == 16
    assert 1 <= m.rank <= 16 and m.cond >= 1.0 and len(m.columns) == 16


def test_module_from_a_plain_matrix_transports_between_domains():
    x = np.linspace(0.0, 1.0, 200)
    centers = np.linspace(0.1, 0.9, 12)
    a = np.exp(-((x[:, None] - centers[None, :]) ** 2) / 0.005)
    y = np.linspace(0.0, 1.0, 300)
    b = np.exp(-((y[:, None] - centers[None, :]) ** 2) / 0.005)
    ma = modlat.ShapeModule.from_descriptors(a, key="pulses", name="a")
    mb = modlat.ShapeModule.from_descriptors(b, key="pulses", name="b")
    moved = modlat.transfer(ma, mb, a[:, 5])
    # A training pulse lands on the corresponding pulse of the other domain.
    assert abs(y[np.argmax(moved)] - centers[5]) < 0.05


def test_point_map_equals_the_cli(tmp_path, cli, wolves):
    v0, f0, v1, f1 = wolves
    cli("pointmap", WOLF0, WOLF1, "--out", tmp_path / "m.vts", "--method", "fmap-zoomout", "--k", 20, "--k-max", 30, "--step", 5)
    ref = np.loadtxt(tmp_path / "m.vts", dtype=np.int64) - 1
    images = modlat.point_map(v0, f0, v1, f1, method="fmap-zoomout", k=20, k_max=30, step=5)
    assert images.dtype == np.int64 and images.shape == (len(v0),)
    assert np.array_equal(images, ref)
    # The two poses share their vertex order: most vertices map near themselves.
    dist = np.linalg.norm(v1[images] - v1, axis=1)
    assert np.median(dist) < 0.05 * np.ptp(v1, axis=0).max()


def test_the_default_point_map_and_its_confidence_equal_the_cli(tmp_path, cli, wolves):
    v0, f0, v1, f1 = wolves
    out = cli("pointmap", WOLF0, WOLF1, "--out", tmp_path / "m.vts", "--json")
    summary = json.loads(out)
    ref = np.loadtxt(tmp_path / "m.vts", dtype=np.int64) - 1
    images, confidence = modlat.point_map(v0, f0, v1, f1, with_confidence=True)
    assert summary["method"] == "shells"
    assert np.array_equal(images, ref)
    assert confidence["value"] == summary["confidence"]["value"]
    assert set(confidence) == {"value", "fit", "reversed", "coverage"}
    # The wolves share their vertex order, so the truth is the identity: the default map is
    # near it, and trusted.
    assert np.mean(np.linalg.norm(v1[images] - v1, axis=1)) < 0.01 * np.ptp(v1, axis=0).max()
    assert confidence["value"] > 0.5 and not summary["low_confidence"]


def test_zoomout_refines_and_nearest_point_map_is_exact(wolves):
    v0, f0, v1, f1 = wolves
    ident = np.arange(len(v0))
    assert np.array_equal(modlat.nearest_point_map(v0, v0 + 1e-9), ident)
    _, e0, _ = modlat.spectrum(v0, f0, 10)
    _, e1, _ = modlat.spectrum(v1, f1, 10)
    rough = modlat.nearest_point_map(e0[:, 1:4], e1[:, 1:4])
    refined = modlat.zoomout(v0, f0, v1, f1, rough, k_start=5, k_end=20, step=5)
    err = lambda m: np.linalg.norm(v1[m] - v1, axis=1).mean()
    assert err(refined) <= err(rough)


def test_segmentation_transfer_equals_the_cli(tmp_path, cli, wolves):
    v0, f0, v1, f1 = wolves
    # Three bands along the longest axis of the wolf: a per-face labelling.
    axis = np.argmax(np.ptp(v0, axis=0))
    centroid = v0[f0].mean(axis=1)[:, axis]
    labels = np.digitize(centroid, np.quantile(centroid, [1 / 3, 2 / 3])).astype(np.int64) + 4
    (tmp_path / "a.seg").write_text("".join(f"{l}\n" for l in labels))
    # The defaults are the CLI's (consensus + boundary refinement), and so is a named cleanup.
    args = ("--labels", tmp_path / "a.seg", "--eigs", 40)
    cli("transfer-seg", WOLF0, WOLF1, *args, "--post", "clean", "--out", tmp_path / "b.seg")
    ref = np.loadtxt(tmp_path / "b.seg", dtype=np.int64)
    faces, _ = modlat.transfer_segmentation(v0, f0, v1, f1, labels, k=40, post="clean")
    assert np.array_equal(faces, ref)
    cli("transfer-seg", WOLF0, WOLF1, *args, "--out", tmp_path / "c.seg")
    ref = np.loadtxt(tmp_path / "c.seg", dtype=np.int64)
    faces, verts = modlat.transfer_segmentation(v0, f0, v1, f1, labels, k=40)
    assert np.array_equal(faces, ref)
    assert set(np.unique(faces)) <= {4, 5, 6} and verts.shape == (len(v1),)
    # Same vertex order on both poses: most faces keep their band.
    assert (faces == labels).mean() > 0.8


def test_any_dtype_order_and_striding_gives_the_same_numbers(wolves):
    v, f, _, _ = wolves
    ref = modlat.spectrum(v, f, 10)[0]
    wide = np.zeros((len(v), 6))
    wide[:, ::2] = v
    fortran = np.asfortranarray(f.astype(np.int32))
    cases = [
        (np.asfortranarray(v), f),
        (wide[:, ::2], f[::1]),
        (v, fortran),
        (np.asfortranarray(v), fortran),
        (wide[:, ::2], f.astype(np.int32)[::1]),
        (v, f.astype(np.uint16)),
        (v, f.astype(np.float64)),
        (v.tolist(), f.tolist()),
        (v, np.ascontiguousarray(f[:, ::-1])[:, ::-1]),
    ]
    for vv, ff in cases:
        assert np.array_equal(modlat.spectrum(vv, ff, 10)[0], ref)
    # float32 input is converted (values differ by the rounding only).
    assert np.allclose(modlat.spectrum(v.astype(np.float32), f, 10)[0], ref, rtol=1e-4, atol=1e-9)
    # Non-contiguous functions transfer like contiguous ones.
    m = modlat.ShapeModule.from_mesh(v, f, "hks:6,wks:6", k=30, name="w")
    d, _ = modlat.descriptors(v, f, "hks:4", k=30)
    strided = np.asfortranarray(np.repeat(d, 2, axis=1))[:, ::2]
    assert np.array_equal(modlat.transfer(m, m, strided), modlat.transfer(m, m, d))
    assert np.array_equal(modlat.transfer(m, m, d.astype(np.float32)), modlat.transfer(m, m, d.astype(np.float32).astype(np.float64)))


def test_progress_callback_sees_the_eigensolve_and_its_exception_propagates(wolves):
    v, f, _, _ = wolves
    events = []
    modlat.spectrum(v, f, 20, progress=lambda task, done, total, detail: events.append((task, done, total)))
    assert events and all(t == "eigensolve" for t, _, _ in events)
    tasks = set()
    modlat.descriptors(v, f, "hks:3,wks:3", k=20, progress=lambda t, *_: tasks.add(t))
    assert {"eigensolve", "descriptors"} <= tasks

    def boom(*_):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        modlat.spectrum(v, f, 20, progress=boom)


def test_long_calls_release_the_gil(wolves):
    v, f, _, _ = wolves
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    worker = threading.Thread(target=count)
    worker.start()
    start = time.perf_counter()
    modlat.spectrum(v, f, 60)
    end = time.perf_counter()
    done.set()
    worker.join()
    during = [t for t in ticks if start < t < end]
    # With the GIL held for the whole solve the other thread could not tick.
    assert len(during) > 5, (len(during), end - start)
