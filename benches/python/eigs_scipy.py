"""scipy side of the eigensolver benchmark (docs/benchmarks.md).

Builds the same cotangent Laplacian (PSD) and barycentric lumped mass as
modlat-laplace, independently in numpy, then times
`scipy.sparse.linalg.eigsh(L, k, M, sigma=-0.01/area)` (ARPACK shift-invert
with SuperLU). Prints one JSON line per (mesh, k) with the time, the largest
backward error (same definition as modlat's `relative_residuals`) and the
eigenvalues, so the Rust side can compare them.

usage: python3 eigs_scipy.py MESH.off K [K ...] [--repeat R] [--out evals.json]
"""
import json
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from offmesh import read_off



def operators(pos, faces):
    n = len(pos)
    rows, cols, vals = [], [], []
    area = 0.5 * np.linalg.norm(np.cross(pos[faces[:, 1]] - pos[faces[:, 0]], pos[faces[:, 2]] - pos[faces[:, 0]]), axis=1)
    for c in range(3):
        i, j = faces[:, (c + 1) % 3], faces[:, (c + 2) % 3]
        u, v = pos[i] - pos[faces[:, c]], pos[j] - pos[faces[:, c]]
        w = 0.5 * np.einsum("ij,ij->i", u, v) / (2 * area)
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [-w, -w, w, w]
    L = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    m = np.zeros(n)
    for c in range(3):
        np.add.at(m, faces[:, c], area / 3)
    return L, sp.diags(m).tocsc(), area.sum()


def backward_errors(L, M, evals, evecs):
    nl = abs(L).sum(axis=0).max()
    nm = abs(M).sum(axis=0).max()
    r = L @ evecs - (M @ evecs) * evals
    return np.linalg.norm(r, axis=0) / ((nl + np.abs(evals) * nm) * np.linalg.norm(evecs, axis=0))


def main():
    args = sys.argv[1:]
    repeat = 1
    out = None
    if "--repeat" in args:
        i = args.index("--repeat")
        repeat = int(args[i + 1])
        del args[i : i + 2]
    if "--out" in args:
        i = args.index("--out")
        out = args[i + 1]
        del args[i : i + 2]
    path, ks = args[0], [int(a) for a in args[1:]]
    pos, faces = read_off(path)
    L, M, area = operators(pos, faces)
    results = []
    for k in ks:
        times, cpu = [], []
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            evals, evecs = sla.eigsh(L, k=k, M=M, sigma=-0.01 / area, which="LM")
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        order = np.argsort(evals)
        evals, evecs = evals[order], evecs[:, order]
        res = backward_errors(L, M, evals, evecs)
        row = {"mesh": path, "n": len(pos), "k": k, "seconds": min(times), "all_seconds": times, "cpu_seconds": min(cpu),
               "max_residual": float(res.max()), "evals": evals.tolist()}
        results.append(row)
        print(json.dumps({kk: v for kk, v in row.items() if kk != "evals"}), flush=True)
    if out:
        with open(out, "w") as fh:
            json.dump(results, fh)


if __name__ == "__main__":
    main()
