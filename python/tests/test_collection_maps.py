"""modlat.Collection's functional bases on the fixture wolves (wolf0 and
wolf1 share their connectivity: the identity is the true map): add with a
basis, point maps near the truth and equal to the CLI's, transfer along
them, sync."""

import numpy as np
import pytest

import modlat
from conftest import WOLF0, WOLF1

SPEC = "hks:4,wks:4"


def test_a_collection_of_wolves_maps_near_the_identity(tmp_path, cli):
    v0, f0 = modlat.read_mesh(WOLF0)
    v1, f1 = modlat.read_mesh(WOLF1)
    c = modlat.Collection.create(tmp_path / "c", modlat.resolve_spec(v0, f0, SPEC, 100))
    first = c.add_with_basis(v0, f0, "wolf0", k=130)
    assert first["neighbours"] == []
    second = c.add_with_basis(v1, f1, "wolf1", k=130)
    assert second["neighbours"] == ["wolf0"] and second["synced"]
    images, info = c.point_map("wolf0", "wolf1")
    assert images.dtype == np.int64 and images.shape == (len(v0),)
    # Near the identity (relative to the shape's size), far from a shuffle.
    scale = np.linalg.norm(v1.max(axis=0) - v1.min(axis=0))
    e = np.linalg.norm(v1[images] - v1, axis=1).mean() / scale
    shuffled = (np.arange(len(v0)) * 2741 + 17) % len(v0)
    chance = np.linalg.norm(v1[shuffled] - v1, axis=1).mean() / scale
    assert e < 0.01 and chance > 10 * e, (e, chance)
    assert 0 < info["confidence"] <= 1 and info["cycle_error"] < 0.05
    # The CLI reads the same collection and gives the same map.
    out = tmp_path / "m.txt"
    cli("collection", "map", str(tmp_path / "c"), "wolf0", "wolf1", "--out", str(out))
    assert np.array_equal(np.loadtxt(out, dtype=np.int64) - 1, images)
    # Transfer is the pull-back along the map dst → src.
    back, _ = c.point_map("wolf1", "wolf0")
    g = c.transfer("wolf0", "wolf1", np.arange(len(v0), dtype=float))
    assert g.shape == (len(v1),) and np.array_equal(g, back.astype(float))
    two = c.transfer("wolf0", "wolf1", np.stack([np.arange(len(v0)), np.ones(len(v0))], axis=1))
    assert two.shape == (len(v1), 2) and np.array_equal(two[:, 0], g)
    s = c.sync()
    assert s["members"] == 2 and s["generation"] >= 2
    images2, _ = c.point_map("wolf0", "wolf1")
    assert np.linalg.norm(v1[images2] - v1, axis=1).mean() / scale < 0.01


def test_unknown_members_and_short_functions_are_clear_errors(tmp_path):
    v0, f0 = modlat.read_mesh(WOLF0)
    c = modlat.Collection.create(tmp_path / "c", modlat.resolve_spec(v0, f0, SPEC, 100))
    c.add_with_basis(v0, f0, "wolf0", k=130)
    with pytest.raises(modlat.ModlatError, match="nobody"):
        c.point_map("wolf0", "nobody")
    with pytest.raises(modlat.ModlatError, match="10"):
        c.transfer("wolf0", "wolf0", np.zeros(10))
    with pytest.raises(modlat.ModlatError, match="eigenpairs"):
        c.add_with_basis(v0, f0, "again", k=20)
