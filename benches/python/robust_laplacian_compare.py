"""Side by side: modlat's robust Laplacian (`modlat spectrum --laplacian robust`) against the
`robust-laplacian` PyPI package (Sharp & Crane's own implementation), on the same inputs.

    python3 -m venv target/venv && target/venv/bin/pip install robust-laplacian numpy scipy
    cargo build --release -p modlat-cli
    target/venv/bin/python benches/python/robust_laplacian_compare.py fixtures/wolf0.off [more files]

For every file: the Laplacian build time of both (the best of 3), the first K eigenvalues of
L φ = λ M φ of both and their largest relative difference, and the total mass. A file without
faces is a point cloud (robust_laplacian.point_cloud_laplacian, 30 neighbours, as modlat).
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import robust_laplacian
import scipy.sparse.linalg as sla

K = 20
ROOT = Path(__file__).resolve().parents[2]
MODLAT = ROOT / "target" / "release" / "modlat"


def read_off(path):
    words = [w for line in Path(path).read_text().splitlines() for w in line.split("#")[0].split()]
    assert words[0].endswith("OFF")
    nv, nf = int(words[1]), int(words[2])
    at = 4
    verts = np.array(words[at : at + 3 * nv], dtype=float).reshape(nv, 3)
    at += 3 * nv
    faces = []
    for _ in range(nf):
        n = int(words[at])
        poly = [int(w) for w in words[at + 1 : at + 1 + n]]
        faces += [[poly[0], poly[i], poly[i + 1]] for i in range(1, n - 1)]
        at += 1 + n
    return verts, np.array(faces, dtype=np.int64).reshape(-1, 3)


def python_side(verts, faces):
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        if len(faces):
            L, M = robust_laplacian.mesh_laplacian(verts, faces)
        else:
            L, M = robust_laplacian.point_cloud_laplacian(verts, n_neighbors=30)
        best = min(best, time.perf_counter() - t)
    evals = sla.eigsh(L, K, M, sigma=-1e-8, which="LM")[0]
    return best, np.sort(evals), M.diagonal().sum()


def rust_side(path):
    best, out = float("inf"), None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            npz = Path(tmp) / "s.npz"
            res = subprocess.run(
                [MODLAT, "spectrum", path, "--eigs", str(K), "--laplacian", "robust", "--out", npz, "--json"],
                check=True, capture_output=True, text=True,
            )
            summary = json.loads(res.stdout)
            best = min(best, summary["seconds"]["assemble"])
            data = np.load(npz)
            out = (np.array(data["evals"]), np.array(data["mass"]).sum())
    return best, out[0], out[1]


def main():
    rows = []
    for path in sys.argv[1:]:
        verts, faces = read_off(path)
        tp, ep, mp = python_side(verts, faces)
        tr, er, mr = rust_side(path)
        nz = slice(1, K)
        rel = float(np.max(np.abs(er[nz] - ep[nz]) / np.abs(ep[nz])))
        rows.append((Path(path).name, len(verts), len(faces), tp, tr, rel, ep[1], er[1], ep[-1], er[-1], mp, mr))
    print("| input | V | F | robust-laplacian build s | modlat build s | max rel. diff λ1..λ%d | λ1 py / rs | λ%d py / rs | mass py / rs |" % (K - 1, K - 1))
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| %s | %d | %d | %.4f | %.4f | %.2e | %.6g / %.6g | %.6g / %.6g | %.6g / %.6g |" % r)


if __name__ == "__main__":
    main()
