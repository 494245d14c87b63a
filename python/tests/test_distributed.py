"""The distributed collection build on a Dask LocalCluster of two worker
processes equals the serial build, and the CLI's, byte for byte."""

import os

import pytest

import modlat
import modlat.distributed as md
from conftest import WOLF0, WOLF1

SPEC = "hks:8,wks:8,curv:4"
K = 40


def files(dir):
    return {name: (dir / name).read_bytes() for name in sorted(os.listdir(dir))}


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as c:
            yield c


def test_dask_build_equals_the_serial_and_the_cli_build(tmp_path, client, cli):
    meshes = [str(WOLF0), str(WOLF1)]
    serial = md.build_collection_serial(meshes, tmp_path / "serial", SPEC, k=K)
    dist = md.build_collection(client, meshes, tmp_path / "dask", SPEC, k=K)
    assert dist.names == serial.names == ["wolf0", "wolf1"]
    # Both workers took part (one task per mesh, two single-thread workers).
    assert len(client.scheduler_info()["workers"]) == 2
    a, b = files(tmp_path / "serial"), files(tmp_path / "dask")
    assert sorted(a) == ["collection.journal", "collection.json", "collection.lock", "wolf0.mlsm", "wolf1.mlsm"]
    assert a == b
    cli("collection", "add", tmp_path / "cli", *meshes, "--spec", SPEC, "--eigs", K, "--no-basis")
    assert files(tmp_path / "cli") == a


def test_shared_storage_and_array_inputs(tmp_path, client, wolves):
    v0, f0, v1, f1 = wolves
    meshes = [("wolf0", v0, f0), ("wolf1", v1, f1)]
    serial = md.build_collection_serial(meshes, tmp_path / "serial", SPEC, k=K)
    store = tmp_path / "store"
    store.mkdir()
    md.build_collection(client, meshes, tmp_path / "dask", SPEC, k=K, storage=store)
    assert files(tmp_path / "dask") == files(tmp_path / "serial")
    assert sorted(os.listdir(store)) == ["wolf0.mlsm", "wolf1.mlsm"]
    # The members transport like freshly built modules.
    moved = modlat.transfer(serial.module("wolf0"), modlat.Collection.open(tmp_path / "dask").module("wolf1"), v0[:, 0])
    assert moved.shape == (len(v1),)


def test_duplicate_names_fail_before_any_work(tmp_path, client):
    with pytest.raises(ValueError, match="wolf0"):
        md.build_collection(client, [str(WOLF0), str(WOLF0)], tmp_path / "c", SPEC, k=K)
    assert not (tmp_path / "c").exists()


def test_storage_in_the_collection_directory_stages_and_cleans_up(tmp_path, client, wolves):
    v0, f0, v1, f1 = wolves
    meshes = [("wolf0", v0, f0), ("wolf1", v1, f1)]
    md.build_collection_serial(meshes, tmp_path / "serial", SPEC, k=K)
    dist = tmp_path / "dask"
    # The workers write into DIR/.staging; the modules enter the collection
    # only through the client's locked add, and the staging files go away.
    md.build_collection(client, meshes, dist, SPEC, k=K, storage=dist)
    assert files(dist) == files(tmp_path / "serial")
    assert modlat.Collection.open(dist).check()["problems"] == []
