"""Python side of the descriptor benchmark (docs/benchmarks.md, "Descriptors").

Loads what `cargo bench -p modlat-benches --bench descriptors` exported to
target/bench-data/descriptors_cat0_k200.npz (the 200-eigenpair spectrum of
TOSCA cat0, its lumped mass, the resolved HKS times / WKS energies and sigma /
curvature times, and modlat's 27894 x 150 values) and times the same set
`hks:50,wks:50,curv:50` with
  * pyFM (PyPI `pyfmaps`, imported as `pyFM`): `HKS(evals, evecs, times)` and
    `WKS(evals, evecs, energies, sigma, scaled=True)`, and
  * numpy/scipy for the curvature: pyFM's `cotangent_weights` stiffness,
    H = |M^-1 L X| / 2 signed by the vertex normal, then one
    `scipy.sparse.linalg.spsolve(M + t L, M H)` per time (SuperLU).
It checks that the values agree with modlat's and prints one JSON line.

usage: python3 descriptors_pyfm.py CAT0.off [NPZ] [--repeat R]
"""
import json
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from pyFM.mesh.laplacian import cotangent_weights
from pyFM.signatures.HKS_functions import HKS
from pyFM.signatures.WKS_functions import WKS
from offmesh import read_off



def curvature(pos, faces, mass, times):
    """Multi-scale signed mean curvature, as modlat-descriptors defines it."""
    L = cotangent_weights(pos, faces).tocsc()  # PSD stiffness, L 1 = 0
    v = (L @ pos) / mass[:, None]
    fn = np.cross(pos[faces[:, 1]] - pos[faces[:, 0]], pos[faces[:, 2]] - pos[faces[:, 0]])
    normals = np.zeros_like(pos)
    for c in range(3):
        np.add.at(normals, faces[:, c], fn)
    h = 0.5 * np.linalg.norm(v, axis=1)
    h[np.einsum("ij,ij->i", v, normals) < 0] *= -1
    M = sp.diags(mass).tocsc()
    rhs = mass * h
    return np.stack([sla.spsolve((M + t * L).tocsc(), rhs) for t in times], axis=1)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
    if "--repeat" in sys.argv:
        args.remove(str(repeat))
    off = args[0]
    npz = args[1] if len(args) > 1 else "target/bench-data/descriptors_cat0_k200.npz"
    pos, faces = read_off(off)
    d = np.load(npz)
    evals, evecs, mass = d["evals"], d["evecs"], d["mass"]
    times, energies, sigma, ctimes = d["hks_times"], d["wks_energies"], float(d["wks_sigma"][0]), d["curv_times"]
    phases = {"hks50": [], "wks50": [], "curv50": [], "total": []}
    for _ in range(repeat):
        t0 = time.perf_counter()
        hks = HKS(evals, evecs, times, scaled=False)
        t1 = time.perf_counter()
        wks = WKS(evals, evecs, energies, sigma, scaled=True)
        t2 = time.perf_counter()
        curv = curvature(pos, faces, mass, ctimes)
        t3 = time.perf_counter()
        for key, dt in zip(phases, [t1 - t0, t2 - t1, t3 - t2, t3 - t0]):
            phases[key].append(dt)
    ours = np.concatenate([hks, wks, curv], axis=1)
    ref = d["modlat_values"]
    scale = np.abs(ref).max(axis=0)
    diff = (np.abs(ours - ref).max(axis=0) / scale)
    out = {
        "mesh": off,
        "n_vertices": int(pos.shape[0]),
        "k": int(evals.size),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "repeat": repeat,
        "seconds_median": {k: float(np.median(v)) for k, v in phases.items()},
        "seconds_min": {k: float(np.min(v)) for k, v in phases.items()},
        "max_rel_diff_vs_modlat": {
            "hks": float(diff[:50].max()),
            "wks": float(diff[50:100].max()),
            "curv": float(diff[100:].max()),
        },
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
