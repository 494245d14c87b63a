#!/usr/bin/env python3
"""Independent numpy/scipy implementation of the modular-latent-space method
(paper section 3 with the defaults of docs/method.md), for the side-by-side
speed comparison of docs/benchmarks.md ("Module build and transport").

Same method as modlat: min-max normalisation, thin SVD dictionary with rank
min(N, 60, numerical rank at rel. cut-off), diffusion embedding with local
scaling (k nearest other atoms, log-sum-exp, difference-form distances),
E column-stochastic, pinv with MATLAB's default cut-off, nearest-atom start,
de-embedding by scipy.optimize.least_squares (Levenberg-Marquardt, analytic
Jacobian) from the nearest atom, then from the z-weighted atom barycentre. Written from the paper and the notes, not from the Rust code.

Usage:
  method_numpy.py SRC.npy DST.npy [--k 10] [--rel-cutoff 1e-6] [--holdout 5]
                  [--repeat 5] [--solver lm|lbfgs|trf] [--start atom|atom+bary]
                  [--json OUT.json]
  (defaults: k = 3, as modlat; lm = least_squares(method="lm"), lbfgs =
  minimize(method="L-BFGS-B"), the counterparts of modlat's two de-embedders;
  trf = least_squares(method="trf") with scipy's default tolerances, an
  independent trust-region reference)
SRC/DST are |V| x 150 descriptor matrices (hks:50,wks:50,curv:50, the same
resolved scales on both), e.g. from `modlat descriptors`.
"""
import argparse
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares, minimize


def normalize(f):
    lo, hi = f.min(axis=0), f.max(axis=0)
    span = hi - lo
    if np.any(span <= 1e-12 * np.maximum(np.abs(lo), np.abs(hi))):
        raise ValueError("constant descriptor")
    return (f - lo) / span


class Module:
    """One shape: dictionary, diffusion embedding, E and its pseudo-inverse."""

    def __init__(self, f, k=10, max_rank=60, rel_cutoff=1e-6, solver="lm", start="atom+bary"):
        self.solver = solver
        self.start = start
        f = normalize(f)
        u, s, _ = np.linalg.svd(f, full_matrices=False)
        r = min(f.shape[1], max_rank, int(np.sum(s > rel_cutoff * s[0])))
        self.u = u[:, :r]
        self.atoms = f.T @ self.u  # N x r, row i = c_i
        self.k = k
        d2 = ((self.atoms[:, None, :] - self.atoms[None, :, :]) ** 2).sum(-1)
        np.fill_diagonal(d2, np.inf)
        self.eps = np.sort(d2, axis=1)[:, :k].mean(axis=1)
        self.zero_sq = (1e-9) ** 2 * self.eps.mean()
        self.e = np.stack([self.embed(c) for c in self.atoms], axis=1)
        self.pinv = np.linalg.pinv(self.e, rcond=max(self.e.shape) * np.finfo(float).eps)

    def _parts(self, c):
        diff = c[None, :] - self.atoms
        d2 = (diff ** 2).sum(1)
        cand = np.where(d2 > self.zero_sq)[0]
        nn = cand[np.argpartition(d2[cand], self.k - 1)[: self.k]]
        eps_c = d2[nn].mean()
        s = np.sqrt(eps_c * self.eps)
        a = -d2 / s
        w = np.exp(a - a.max())
        e = w / w.sum()
        return diff, nn, eps_c, s, a, e

    def embed(self, c):
        return self._parts(c)[-1]

    def jacobian(self, c):
        diff, nn, eps_c, s, a, e = self._parts(c)
        deps = 2.0 / self.k * diff[nn].sum(0)
        g = -2.0 * diff / s[:, None] - (a / (2.0 * eps_c))[:, None] * deps[None, :]
        return e[:, None] * (g - e @ g)

    def _solve(self, z, c0):
        if self.solver == "lbfgs":
            # L-BFGS on ||e(c) - z||^2 with the analytic gradient 2 J^T (e - z),
            # memory 7 and the iteration / tolerance settings of modlat's Lbfgs.
            def fun(c):
                r = self.embed(c) - z
                return r @ r, 2.0 * self.jacobian(c).T @ r
            res = minimize(fun, c0, jac=True, method="L-BFGS-B",
                           options={"maxiter": 50, "maxcor": 7, "ftol": 1e-8, "gtol": 1e-15})
            res.cost = 0.5 * res.fun
            res.resid = np.sqrt(res.fun)
            return res
        if self.solver == "trf":
            # Trust-region reflective least squares with scipy's default tolerances.
            res = least_squares(lambda c: self.embed(c) - z, c0, jac=self.jacobian, method="trf")
            res.resid = np.linalg.norm(res.fun)
            return res
        res = least_squares(lambda c: self.embed(c) - z, c0, jac=self.jacobian, method="lm",
                            xtol=1e-6, ftol=1e-8, gtol=1e-15, max_nfev=100)
        res.resid = np.linalg.norm(res.fun)
        return res

    def deembed(self, z):
        # Nearest atom (nudged off it: e jumps at atoms), then, if that does not
        # reproduce z, the z-weighted barycentre of the atoms; keep the better.
        j = np.argmin(((self.e - z[:, None]) ** 2).sum(0))
        c0 = self.atoms[j]
        if np.linalg.norm(self.e[:, j] - z) <= 1e-14:
            return c0
        best = self._solve(z, c0 + 1e-6 * np.sqrt(self.eps[j] / c0.size))
        if best.resid > 1e-14 and self.start == "atom+bary":
            w = np.clip(z, 0, None)
            other = self._solve(z, (w @ self.atoms) / w.sum())
            if other.cost < best.cost:
                best = other
        return best.x


def transport(a, b, f):
    z = b.e @ (a.pinv @ a.embed(a.u.T @ f))
    return b.u @ b.deembed(z)


def rel_errors(pred, truth, ref):
    return 100 * np.linalg.norm(pred - truth, axis=0) / np.linalg.norm(ref, axis=0)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("src")
    p.add_argument("dst")
    p.add_argument("--k", type=int, default=3)
    p.add_argument("--rel-cutoff", type=float, default=1e-6)
    p.add_argument("--holdout", type=int, default=5)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--solver", choices=["lm", "lbfgs", "trf"], default="lm")
    p.add_argument("--start", choices=["atom", "atom+bary"], default="atom+bary")
    p.add_argument("--json")
    args = p.parse_args()
    fa, fb = np.load(args.src), np.load(args.dst)
    n = fa.shape[1]
    test = [i for i in range(n) if (i % 50) % args.holdout == args.holdout // 2]
    train = [i for i in range(n) if i not in test]

    t = time.perf_counter()
    for _ in range(args.repeat):
        a = Module(fa[:, train], args.k, rel_cutoff=args.rel_cutoff)
    build_s = (time.perf_counter() - t) / args.repeat
    b = Module(fb[:, train], args.k, rel_cutoff=args.rel_cutoff, solver=args.solver, start=args.start)
    a.solver, a.start = args.solver, args.start
    ga, gb = normalize(fa[:, test]), normalize(fb[:, test])

    t = time.perf_counter()
    out = np.stack([transport(a, b, ga[:, j]) for j in range(ga.shape[1])], axis=1)
    per_fn = (time.perf_counter() - t) / ga.shape[1]
    selfo = np.stack([transport(a, a, ga[:, j]) for j in range(ga.shape[1])], axis=1)
    result = {
        "solver": args.solver, "n_vertices": fa.shape[0], "n_train": len(train), "n_test": len(test), "rank": a.u.shape[1],
        "cond_E": float(np.linalg.cond(a.e)), "build_seconds": build_s, "transport_seconds_per_function": per_fn,
        "held_out_se": float(rel_errors(selfo, ga, ga).mean()), "held_out_ce": float(rel_errors(out, gb, ga).mean()),
        "identity_ce": float(rel_errors(ga, gb, ga).mean()),
        "ce_per_function": [float(v) for v in rel_errors(out, gb, ga)],
    }
    print(json.dumps(result, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    sys.exit(main())
