"""Speed of the modlat Python calls against the same work in scipy / pyFM.

On the fixture wolf (4344 vertices), best of REPEAT runs each:
  * spectrum, k = 100: modlat.spectrum vs scipy.sparse.linalg.eigsh
    (shift-invert, sigma = -0.01) on the same cotangent L and lumped M
    (assembled with numpy, not timed) vs pyFM's TriMesh.process(k=100)
    (its own assembly + eigsh);
  * spectrum + 100 WKS: modlat.descriptors(spec "wks:100", k = 100) vs pyFM
    process + signatures.mesh_WKS;
  * point map wolf0 -> wolf1, WKS functional map + ZoomOut 50 -> 100 by 5:
    modlat.point_map(method="fmap-zoomout") vs pyFM preprocess/fit/
    zoomout_refine/get_p2p as benches/python/fig7_pyfm.py runs it.
Prints one JSON object.

usage: OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 target/venv/bin/python benches/python/python_api.py [REPEAT]
"""
import json
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import modlat

HERE = os.path.dirname(os.path.abspath(__file__))
FIX = os.path.join(HERE, "..", "..", "fixtures")
REPEAT = int(sys.argv[1]) if len(sys.argv) > 1 else 3


def best(fn):
    times = []
    for _ in range(REPEAT):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def cotan_and_mass(v, f):
    n = len(v)
    rows, cols, vals = [], [], []
    for i, j, k in [(0, 1, 2), (1, 2, 0), (2, 0, 1)]:
        a, b, c = v[f[:, i]], v[f[:, j]], v[f[:, k]]
        u, w = b - a, c - a
        cot = np.einsum("ij,ij->i", u, w) / np.linalg.norm(np.cross(u, w), axis=1)
        rows += [f[:, j], f[:, k]]
        cols += [f[:, k], f[:, j]]
        vals += [-0.5 * cot, -0.5 * cot]
    off = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    lap = (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsc()
    tri = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    area = np.zeros(n)
    for c in range(3):
        np.add.at(area, f[:, c], tri / 3)
    return lap, sp.diags(area).tocsc()


def main():
    v0, f0 = modlat.read_mesh(os.path.join(FIX, "wolf0.off"))
    v1, f1 = modlat.read_mesh(os.path.join(FIX, "wolf1.off"))
    out = {"vertices": len(v0), "repeat": REPEAT}
    lap, mass = cotan_and_mass(v0, f0)
    out["spectrum_modlat"] = best(lambda: modlat.spectrum(v0, f0, 100))
    out["spectrum_scipy"] = best(lambda: sla.eigsh(lap, k=100, M=mass, sigma=-0.01, which="LM"))
    ours = modlat.spectrum(v0, f0, 100)[0]
    theirs = np.sort(sla.eigsh(lap, k=100, M=mass, sigma=-0.01, which="LM")[0])
    out["spectrum_max_rel_diff"] = float(np.max(np.abs(ours[1:] - theirs[1:]) / theirs[1:]))
    out["wks_modlat"] = best(lambda: modlat.descriptors(v0, f0, "wks:100", k=100))
    try:
        from pyFM.functional import FunctionalMapping
        from pyFM.mesh import TriMesh
        from pyFM.signatures import mesh_WKS
    except ImportError:
        print(json.dumps(out, indent=2))
        return
    out["spectrum_pyfm"] = best(lambda: TriMesh(v0, f0).process(k=100, intrinsic=False, verbose=False))

    def pyfm_wks():
        m = TriMesh(v0, f0).process(k=100, intrinsic=False, verbose=False)
        mesh_WKS(m, num_E=100, k=100)

    out["wks_pyfm"] = best(pyfm_wks)
    out["pointmap_modlat"] = best(
        lambda: modlat.point_map(v0, f0, v1, f1, method="fmap-zoomout", k=50, k_max=100, step=5)
    )

    def pyfm_map():
        model = FunctionalMapping(TriMesh(v1, f1), TriMesh(v0, f0))
        model.preprocess(n_descr=100, descr_type="WKS", k_process=100, verbose=False)
        model.fit(K=(50, 50), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=0, verbose=False)
        fm = model.zoomout_refine(nit=10, step=5, verbose=False)
        return model.get_p2p(FM=fm, n_jobs=1)

    out["pointmap_pyfm"] = best(pyfm_map)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
