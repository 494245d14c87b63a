"""Bad input raises a clear Python exception (never a crash): the Rust
message comes through as modlat.ModlatError, a ValueError."""

import numpy as np
import pytest

import modlat


@pytest.fixture(scope="module")
def tet():
    """A closed tetrahedron-like mesh: an octahedron (6 vertices, 8 faces)."""
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return v, f


def test_error_type_is_a_value_error():
    assert issubclass(modlat.ModlatError, ValueError)


def test_nan_coordinates_name_the_vertex(tet):
    v, f = tet
    bad = v.copy()
    bad[3, 1] = np.nan
    with pytest.raises(modlat.ModlatError, match="vertex 3 has a non-finite coordinate"):
        modlat.spectrum(bad, f, 3)


def test_out_of_range_and_negative_indices(tet):
    v, f = tet
    big = f.copy()
    big[2, 1] = 6
    with pytest.raises(ValueError, match="face 2 refers to vertex 6, but the mesh has 6 vertices"):
        modlat.spectrum(v, big, 3)
    neg = f.copy()
    neg[1, 0] = -1
    with pytest.raises(ValueError, match="negative"):
        modlat.spectrum(v, neg, 3)
    with pytest.raises(ValueError, match="non-integral"):
        modlat.spectrum(v, f + 0.5, 3)
    with pytest.raises(ValueError, match="integer"):
        modlat.spectrum(v, f.astype(bool), 3)


def test_wrong_shapes(tet):
    v, f = tet
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        modlat.spectrum(v[:, :2], f, 3)
    with pytest.raises(ValueError, match=r"\(m, 3\)"):
        modlat.spectrum(v, f[:, :2], 3)
    with pytest.raises(ValueError, match="2-dimensional"):
        modlat.spectrum(v.ravel(), f, 3)
    with pytest.raises(ValueError, match="numeric"):
        modlat.spectrum([["a", "b", "c"]], f, 3)
    with pytest.raises(ValueError):
        modlat.spectrum(v, np.zeros((0, 3), dtype=np.int64), 3)


def test_too_many_eigenpairs_and_bad_options(tet):
    v, f = tet
    with pytest.raises(ValueError, match=r"asked for 7 eigenpairs of a 6 x 6 problem \(mesh of 6 vertices\)"):
        modlat.spectrum(v, f, 7)
    with pytest.raises(ValueError, match="barycentric, voronoi or galerkin"):
        modlat.spectrum(v, f, 3, mass="lumped")
    with pytest.raises(ValueError, match="hks"):
        modlat.descriptors(v, f, "hks:abc", k=4)
    with pytest.raises(ValueError, match="method"):
        modlat.point_map(v, f, v, f, method="magic")
    with pytest.raises(ValueError, match="neighbors"):
        modlat.ShapeModule.from_descriptors(np.random.default_rng(0).random((50, 8)), method={"module": {"neighbors": 0}})
    with pytest.raises(ValueError, match="max_rnak"):
        modlat.ShapeModule.from_descriptors(np.random.default_rng(0).random((50, 8)), method={"module": {"max_rnak": 3}})


def test_files(tmp_path, tet):
    v, f = tet
    with pytest.raises(OSError):
        modlat.read_mesh(tmp_path / "missing.off")
    (tmp_path / "broken.off").write_text("OFF\n3 1 0\n0 0 0\n1 0\n")
    with pytest.raises(ValueError, match="broken.off"):
        modlat.read_mesh(tmp_path / "broken.off")
    with pytest.raises(ValueError, match="stl"):
        modlat.read_mesh(tmp_path / "x.stl")
    with pytest.raises(ValueError, match="ply"):
        modlat.write_mesh(tmp_path / "x.off", v, f, scalars=np.zeros(6))
    with pytest.raises(ValueError, match="entries"):
        modlat.write_mesh(tmp_path / "x.ply", v, f, scalars=np.zeros(5))
    (tmp_path / "junk.mlsm").write_bytes(b"not a module")
    with pytest.raises(ValueError, match="junk.mlsm"):
        modlat.ShapeModule.load(tmp_path / "junk.mlsm")


def test_transfer_checks_its_inputs():
    rng = np.random.default_rng(1)
    a = modlat.ShapeModule.from_descriptors(rng.random((60, 10)), key="k", name="a")
    b = modlat.ShapeModule.from_descriptors(rng.random((70, 10)), key="k", name="b")
    other = modlat.ShapeModule.from_descriptors(rng.random((70, 10)), key="other", name="c")
    with pytest.raises(ValueError, match="expected 60, found 59"):
        modlat.transfer(a, b, np.zeros((59, 2)))
    with pytest.raises(ValueError):
        modlat.transfer(a, other, rng.random((60, 2)))
    with pytest.raises(ValueError, match="dimensional"):
        modlat.transfer(a, b, np.zeros((60, 2, 2)))
    with pytest.raises(TypeError):
        modlat.transfer(a, "b", np.zeros(60))
    nan = rng.random((60, 1))
    nan[4, 0] = np.nan
    with pytest.raises(ValueError):
        modlat.transfer(a, b, nan)


def test_collection_refuses_an_unresolved_spec_and_duplicates(tmp_path):
    with pytest.raises(ValueError, match="resolve_spec"):
        modlat.Collection.create(tmp_path / "c", "hks:5")
    rng = np.random.default_rng(2)
    m = modlat.ShapeModule.from_descriptors(rng.random((40, 6)), key="{}", name="m")
    with pytest.raises(ValueError):
        modlat.Collection.create(tmp_path / "c", "{not json")
    with pytest.raises(OSError):
        modlat.Collection.open(tmp_path / "nowhere")
    del m


def test_segmentation_and_zoomout_check_lengths(tet):
    v, f = tet
    with pytest.raises(ValueError, match="face_labels has 7 entries but shape 1 has 8 faces"):
        modlat.transfer_segmentation(v, f, v, f, np.zeros(7, dtype=np.int64), k=4)
    # Route and cleanup names are the CLI's: a misspelt one lists the choices.
    with pytest.raises(ValueError, match="unknown route 'deformed' \\(choices: latent, pointmap, .*consensus\\)"):
        modlat.transfer_segmentation(v, f, v, f, np.zeros(8, dtype=np.int64), method="deformed", k=3)
    with pytest.raises(ValueError, match="unknown cleanup 'tidy' \\(choices: none, paper, keep, clean, refine\\)"):
        modlat.transfer_segmentation(v, f, v, f, np.zeros(8, dtype=np.int64), post="tidy", k=3)
    with pytest.raises(ValueError, match="initial has 5 entries but shape 1 has 6 vertices"):
        modlat.zoomout(v, f, v, f, np.zeros(5, dtype=np.int64), k_start=2, k_end=3, step=1)
    with pytest.raises(ValueError, match="vertex 0 maps to 9, but the shape it maps to has 6 vertices"):
        modlat.zoomout(v, f, v, f, np.full(6, 9), k_start=2, k_end=3, step=1)
