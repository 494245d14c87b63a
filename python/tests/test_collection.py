"""modlat.Collection with many writers: threads and processes adding at once
all land, a taken name is refused or replaced, check and repair find and fix
what a lost module file or an unrecorded one leaves, and the state the CLI
reads is the one Python wrote (one implementation behind both)."""

import multiprocessing
import os
import threading

import numpy as np
import pytest

import modlat

SPEC = "hks:4,wks:4"
K = 20


def sphere(stretch, subdivisions=2):
    """An octahedron subdivided twice (66 vertices) on the unit sphere,
    stretched along the axes by ``stretch``."""
    v = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    v = [np.array(p, dtype=float) for p in v]
    for _ in range(subdivisions):
        mid, nf = {}, []

        def m(a, b):
            key = (min(a, b), max(a, b))
            if key not in mid:
                v.append((v[a] + v[b]) / 2)
                mid[key] = len(v) - 1
            return mid[key]

        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    V = np.array([p / np.linalg.norm(p) for p in v]) * np.asarray(stretch)
    return V, np.array(f, dtype=np.int64)


def shape(i):
    return sphere([1 + 0.07 * i, 1 + 0.05 * (i % 5), 1 + 0.03 * (i % 3)])


def new_collection(dir):
    v, f = shape(0)
    c = modlat.Collection.create(dir, modlat.resolve_spec(v, f, SPEC, K))
    c.add_mesh(v, f, "s00", k=K)
    return c


def test_threads_adding_at_once_all_land(tmp_path):
    c = new_collection(tmp_path / "c")
    modules = [c.build_module(*shape(i), f"t{i:02}", k=K) for i in range(1, 9)]
    errors = []

    def add(m):
        try:
            # Each thread has its own handle, as separate programs would.
            modlat.Collection.open(tmp_path / "c").add(m, "thread")
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=add, args=(m,)) for m in modules]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert sorted(c.refresh().names) == ["s00"] + [f"t{i:02}" for i in range(1, 9)]
    report = c.check()
    assert report["problems"] == [] and report["verified"] == 9


def _add_in_process(dir, i):
    c = modlat.Collection.open(dir)
    c.add_mesh(*shape(i), f"p{i:02}", source=f"process {i}", k=K)


def test_processes_adding_at_once_all_land(tmp_path):
    new_collection(tmp_path / "c")
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_add_in_process, args=(str(tmp_path / "c"), i)) for i in range(1, 5)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    c = modlat.Collection.open(tmp_path / "c")
    assert sorted(c.names) == ["p01", "p02", "p03", "p04", "s00"]
    assert c.check()["problems"] == []


def test_a_taken_name_is_refused_or_replaced(tmp_path):
    c = new_collection(tmp_path / "c")
    other = modlat.Collection.open(tmp_path / "c")
    m = c.build_module(*shape(3), "x", k=K)
    assert c.add(m, "first") is False
    # The other handle has not seen x: the add is refused all the same.
    with pytest.raises(modlat.ModlatError, match="'x' is already in the collection.*--replace"):
        other.add(m, "again")
    with pytest.raises(modlat.ModlatError, match="already in the collection"):
        c.build_module(*shape(4), "x", k=K)
    replacement = c.build_module(*shape(4), "x", k=K, replace=True)
    assert c.add(replacement, "second", replace=True) is True
    assert c.names == ["s00", "x"]
    member = c.members[1]
    assert member["source"] == "second" and member["file"] == "x+3.mlsm"
    assert member["checksum"].startswith("crc32:") and member["bytes"] > 0
    assert c.module("x").to_bytes() == replacement.to_bytes()
    assert not (tmp_path / "c" / "x.mlsm").exists()
    # The stale handle finds the replaced module through a fresh read.
    assert other.module("x").to_bytes() == replacement.to_bytes()


def test_check_and_repair_through_python_and_the_cli_agree(tmp_path, cli):
    c = new_collection(tmp_path / "c")
    for i in (1, 2):
        c.add_mesh(*shape(i), f"m{i}", k=K)
    assert c.check()["problems"] == []
    # A lost module file, and a module written but never recorded.
    os.remove(tmp_path / "c" / "m1.mlsm")
    c.build_module(*shape(5), "orphan", k=K).save(tmp_path / "c" / "orphan.mlsm")
    report = c.check()
    found = sorted((p["kind"], p["file"]) for p in report["problems"])
    assert found == [("missing", "m1.mlsm"), ("orphan", "orphan.mlsm")]
    repaired = c.repair()
    assert repaired["problems"] == []
    assert "adopted orphan.mlsm as 'orphan'" in repaired["repaired"]
    assert c.names == ["s00", "m2", "orphan"]
    # The CLI reads the same collection and finds it sound.
    cli("collection", "check", tmp_path / "c")
    listed = cli("collection", "list", tmp_path / "c")
    assert "3 shapes" in listed and "orphan" in listed


def test_opening_what_is_not_a_collection_names_it(tmp_path):
    with pytest.raises(OSError, match="not a collection"):
        modlat.Collection.open(tmp_path)
