#!/usr/bin/env python3
"""Real-data check of the eigensolver's interior shift: for every mesh given,
solve the k smallest pairs twice with the `eigs` example of modlat-laplace —
with the default interior shift (LDLT, inertia-placed and certified) and with
the shift below the spectrum (INTERIOR=0, Cholesky) — and compare.

Prints one markdown row per mesh: vertices, seconds both ways, how many
eigenvalues lay below the interior shift, whether it fell back, and the
largest eigenvalue difference relative to lambda_k.

usage: python3 eigs_sweep.py --k 100 MESH.off [MESH.off ...]
  (build first: cargo build --release -p modlat-laplace --example eigs)
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BINARY = os.path.join(ROOT, "target", "release", "examples", "eigs")


def solve(mesh, k, interior):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        out = fh.name
    env = dict(os.environ, MODLAT_EIGS_JSON=out)
    if interior is not None:
        env["INTERIOR"] = interior
    proc = subprocess.run([BINARY, mesh, str(k)], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        return None, proc.stderr.strip().splitlines()[-1:]
    with open(out) as fh:
        result = json.load(fh)
    os.unlink(out)
    line = proc.stdout
    result["below"] = re.search(r"below (\S+)", line).group(1)
    result["fallback"] = re.search(r"fallback (\S+)", line).group(1)
    return result, None


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--k", type=int, default=100)
    p.add_argument("meshes", nargs="+")
    args = p.parse_args()
    print("| mesh | vertices | interior (s) | below σ (s) | eigenvalues below σ | fallback | max abs. diff / λ_k |")
    print("|---|---|---|---|---|---|---|")
    for mesh in args.meshes:
        inside, err1 = solve(mesh, args.k, None)
        below, err2 = solve(mesh, args.k, "0")
        name = os.path.relpath(mesh, os.path.join(ROOT, "..", "shared", "data"))
        if inside is None or below is None:
            print(f"| {name} | | | | | | error: {err1 or err2} |")
            continue
        lk = max(abs(below["evals"][-1]), 1e-300)
        diff = max(abs(a - b) for a, b in zip(inside["evals"], below["evals"])) / lk
        print(f"| {name} | {inside['n']} | {inside['seconds']:.3f} | {below['seconds']:.3f} | "
              f"{inside['below']} | {inside['fallback']} | {diff:.1e} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
