"""pyFM's WKS functional map + ZoomOut on the pairs of `cargo xtask fig7`.

The xtask writes the pairs it evaluates to PAIRS (tab-separated: dataset,
source, target). For each pair this script runs pyFM (PyPI `pyfmaps`,
imported as `pyFM`) the way its README does, on one core:
  * mesh1 = target, mesh2 = source (pyFM's `get_p2p` maps mesh2 -> mesh1, so
    the result sends every source vertex to a target vertex),
  * preprocess(n_descr=100, descr_type="WKS", k_process=100),
  * fit(K=(50, 50), w_descr=1, w_lap=1e-2, w_dcomm=1e-1, w_orient=W) with the
    orientation-preserving term (W = 0.1 unless `--w-orient=W`; pyFM's own
    default 0 flips left and right on symmetric shapes),
  * zoomout_refine(nit=10, step=5) (k 50 -> 100), then get_p2p,
and writes OUT/<dataset>/<source>__<target>.txt (one 1-based target vertex
per source vertex, the .vts convention) and .json (seconds: total, and the
fmap / zoomout phases). The xtask reads them when present.

usage (single-threaded BLAS so the timing is per core; `cargo xtask fig7` runs it so):
  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 target/venv-fig7/bin/python \
      benches/python/fig7_pyfm.py PAIRS ../shared/data OUT [--w-orient=0.1]
"""
import json
import os
import sys
import time

import numpy as np
from pyFM.functional import FunctionalMapping
from pyFM.mesh import TriMesh

from offmesh import read_off


def load(data, dataset, name):
    v, f = read_off(os.path.join(data, dataset, name + ".off"))
    return TriMesh(np.asarray(v, dtype=float), np.asarray(f, dtype=int), name=name)


def main():
    pairs_path, data, out = sys.argv[1], sys.argv[2], sys.argv[3]
    w_orient = 0.1
    for arg in sys.argv[4:]:
        if arg.startswith("--w-orient="):
            w_orient = float(arg.split("=", 1)[1])
        else:
            sys.exit(f"unknown argument {arg!r}")
    with open(pairs_path) as fh:
        pairs = [line.rstrip("\n").split("\t") for line in fh if line.strip()]
    for dataset, src, tgt in pairs:
        os.makedirs(os.path.join(out, dataset), exist_ok=True)
        stem = os.path.join(out, dataset, f"{src}__{tgt}")
        if os.path.exists(stem + ".txt") and os.path.exists(stem + ".json"):
            continue
        t0 = time.perf_counter()
        mesh1, mesh2 = load(data, dataset, tgt), load(data, dataset, src)
        model = FunctionalMapping(mesh1, mesh2)
        model.preprocess(n_descr=100, descr_type="WKS", k_process=100, verbose=False)
        model.fit(K=(50, 50), w_descr=1.0, w_lap=1e-2, w_dcomm=1e-1, w_orient=w_orient, verbose=False)
        t1 = time.perf_counter()
        fm_zo = model.zoomout_refine(nit=10, step=5, verbose=False)
        p2p = model.get_p2p(FM=fm_zo, n_jobs=1)
        t2 = time.perf_counter()
        np.savetxt(stem + ".txt", np.asarray(p2p, dtype=int) + 1, fmt="%d")
        with open(stem + ".json", "w") as fh:
            json.dump({"seconds": t2 - t0, "fmap_seconds": t1 - t0, "zoomout_seconds": t2 - t1}, fh)
        print(f"{dataset} {src} -> {tgt}: {t2 - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main()
