"""pyFM's functional map against modlat's latent transport on the same pair.

Both carry held-out descriptor functions from wolf0 to wolf1 (the fixture
wolves; the two poses share their vertex order, so the true image of a
function is the same descriptor computed on wolf1 at the same absolute
scales). The error is the paper's (section 4.1): 100 * ||T(f) - f~|| / ||f~||
in percent, averaged over the functions. pyFM (PyPI ``pyfmaps``) runs as its
README does: WKS descriptors, a 50 x 50 map with Laplacian and descriptor
commutativity terms (as benches/python/fig7_pyfm.py); functions are carried by the functional map (spectral)
and by pull-back along its point map. modlat builds each wolf's module from
its own ``hks:50,wks:50,curv:50`` descriptors and transports latently.

usage: python examples/python/pyfm_vs_modlat.py  (pip install ./python pyfmaps)
"""

import os
import time

import numpy as np

import modlat

HERE = os.path.dirname(os.path.abspath(__file__))
FIXTURES = os.path.join(HERE, "..", "..", "fixtures")


def error(moved, truth):
    return float(np.mean(100 * np.linalg.norm(moved - truth, axis=0) / np.linalg.norm(truth, axis=0)))


def main():
    v0, f0 = modlat.read_mesh(os.path.join(FIXTURES, "wolf0.off"))
    v1, f1 = modlat.read_mesh(os.path.join(FIXTURES, "wolf1.off"))
    k = 100
    # Held-out test functions: scales resolved on wolf0, computed on both.
    test = modlat.resolve_spec(v0, f0, "hks:7,wks:7", k=k)
    g0, _ = modlat.descriptors(v0, f0, test, k=k)
    g1, _ = modlat.descriptors(v1, f1, test, k=k)
    print(f"{len(v0)} / {len(v1)} vertices, {g0.shape[1]} held-out functions (hks:7,wks:7)")

    t = time.perf_counter()
    a = modlat.ShapeModule.from_mesh(v0, f0, "hks:50,wks:50,curv:50", k=k, name="wolf0")
    b = modlat.ShapeModule.from_mesh(v1, f1, a.spec, k=k, name="wolf1")
    t_build = time.perf_counter() - t
    t = time.perf_counter()
    moved = modlat.transfer(a, b, g0)
    t_move = time.perf_counter() - t
    print(f"modlat latent transport: error {error(moved, g1):6.2f} %   "
          f"({t_build:.2f} s: spectra, descriptors and both modules; {t_move:.2f} s transport)")

    try:
        from pyFM.functional import FunctionalMapping
        from pyFM.mesh import TriMesh
    except ImportError:
        print("pyFM not installed (pip install pyfmaps): skipped")
        return
    t = time.perf_counter()
    mesh1, mesh2 = TriMesh(v0, f0), TriMesh(v1, f1)
    model = FunctionalMapping(mesh1, mesh2)
    model.preprocess(n_descr=100, descr_type="WKS", k_process=k, verbose=False)
    model.fit(K=(50, 50), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0, verbose=False)
    t_fit = time.perf_counter() - t
    t = time.perf_counter()
    spectral = model.transfer(g0)  # project on wolf0's basis, map, decode on wolf1's
    p2p = model.get_p2p(n_jobs=1)  # for each wolf1 vertex, a wolf0 vertex
    pulled = g0[p2p]
    t_move = time.perf_counter() - t
    print(f"pyFM functional map:     error {error(spectral, g1):6.2f} % (spectral), "
          f"{error(pulled, g1):6.2f} % (point map)   ({t_fit:.2f} s: spectra, WKS and the fit; {t_move:.2f} s transfer)")


if __name__ == "__main__":
    main()
