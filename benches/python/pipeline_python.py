"""Python side of the whole per-shape pipeline comparison (docs/benchmarks.md,
"Whole pipeline"): what `benches/examples/pipeline.rs` does, with the Python
tools, timed per stage in one process:

  read      the OFF file (offmesh.read_off)
  spectrum  cotangent L and barycentric M in numpy (eigs_scipy.operators),
            then scipy.sparse.linalg.eigsh(L, k, M, sigma=-0.01/area)
  descriptors  pyFM's auto_HKS / auto_WKS (50 each) on the non-constant
            eigenpairs and 50 curvature scales by scipy spsolve
            (descriptors_pyfm.curvature, times log-spaced over [h^2, A/64])
  module    the numpy module build of method_numpy.Module (SVD dictionary,
            diffusion embedding with local scaling k = 3, pinv)

Prints one JSON line with the seconds per stage.

usage: python3 pipeline_python.py MESH.off [K]
"""
import json
import sys
import time

import numpy as np
import scipy.sparse.linalg as sla
from pyFM.signatures.HKS_functions import auto_HKS
from pyFM.signatures.WKS_functions import auto_WKS

from descriptors_pyfm import curvature
from eigs_scipy import operators
from method_numpy import Module
from offmesh import read_off


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    t0 = time.perf_counter()
    pos, faces = read_off(path)
    t1 = time.perf_counter()
    L, M, area = operators(pos, faces)
    evals, evecs = sla.eigsh(L, k=k, M=M, sigma=-0.01 / area, which="LM")
    order = np.argsort(evals)
    evals, evecs = evals[order], evecs[:, order]
    t2 = time.perf_counter()
    ev, phi = evals[1:], evecs[:, 1:]
    hks = auto_HKS(ev, phi, 50, scaled=False)
    wks = auto_WKS(ev, phi, 50, scaled=True)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    h = np.linalg.norm(pos[edges[:, 0]] - pos[edges[:, 1]], axis=1).mean()
    ctimes = np.geomspace(h * h, area / 64.0, 50)
    curv = curvature(pos, faces, M.diagonal(), ctimes)
    f = np.concatenate([hks, wks, curv], axis=1)
    t3 = time.perf_counter()
    module = Module(f, k=3)
    t4 = time.perf_counter()
    print(json.dumps({
        "n": len(pos), "k": k, "columns": f.shape[1], "rank": module.u.shape[1],
        "read": t1 - t0, "spectrum": t2 - t1, "descriptors": t3 - t2, "module": t4 - t3, "total": t4 - t0,
    }))


if __name__ == "__main__":
    main()
