"""Side-by-side eigensolver benchmark: modlat's block Lanczos against
scipy.sparse.linalg.eigsh (ARPACK shift-invert), in one run, alternating.

Both sides solve L phi = lambda M phi on the same mesh (cotangent L,
barycentric lumped M, k smallest pairs) in their own process, so each
process's peak memory can be read. The Rust side is the `eigs` example of
modlat-laplace (eigensolve only, time measured inside); the scipy side is
`eigs_scipy.py` (eigsh only, time measured inside). Operator assembly is not
timed on either side. Prints a markdown table for docs/benchmarks.md.

usage: python3 compare_eigs.py MESH.off [--k 100 200] [--repeat 3]
  (build first: cargo build --release -p modlat-laplace --example eigs)
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))


def run(cmd, env=None):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{cmd[0]} failed:\n{proc.stderr}")
    # ru_maxrss of children is the max over all children so far (KiB on Linux).
    return proc, max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)


def rust(mesh, k, binary):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        out = fh.name
    env = dict(os.environ, MODLAT_EIGS_JSON=out)
    proc = subprocess.run(["/usr/bin/time", "-f", "%M", binary, mesh, str(k)], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"rust side failed:\n{proc.stderr}")
    peak_kib = int(proc.stderr.strip().splitlines()[-1])
    with open(out) as fh:
        row = json.load(fh)
    os.unlink(out)
    row["peak_mib"] = peak_kib / 1024
    return row


def scipy_side(mesh, k):
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        out = fh.name
    cmd = ["/usr/bin/time", "-f", "%M", sys.executable, os.path.join(HERE, "eigs_scipy.py"), mesh, str(k), "--out", out]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"scipy side failed:\n{proc.stderr}")
    peak_kib = int(proc.stderr.strip().splitlines()[-1])
    with open(out) as fh:
        row = json.load(fh)[0]
    os.unlink(out)
    row["peak_mib"] = peak_kib / 1024
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("--k", type=int, nargs="+", default=[100, 200])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "examples", "eigs"))
    args = ap.parse_args()
    rows = []
    for k in args.k:
        rs, ss = [], []
        for _ in range(args.repeat):
            rs.append(rust(args.mesh, k, args.binary))
            ss.append(scipy_side(args.mesh, k))
        ratios = [s["seconds"] / r["seconds"] for r, s in zip(rs, ss)]
        cpu_ratios = [s["cpu_seconds"] / r["cpu_seconds"] for r, s in zip(rs, ss)]
        ev_r, ev_s = rs[0]["evals"], ss[0]["evals"]
        scale = ev_s[-1]
        agree = max(abs(a - b) / max(abs(b), 1e-300) for a, b in zip(ev_r[1:], ev_s[1:]))
        agree0 = abs(ev_r[0] - ev_s[0]) / scale
        rows.append({
            "k": k, "n": rs[0]["n"],
            "rust_s": min(r["seconds"] for r in rs), "scipy_s": min(s["seconds"] for s in ss),
            "ratio_median": statistics.median(ratios), "ratios": ratios,
            "rust_cpu": statistics.median(r["cpu_seconds"] for r in rs),
            "scipy_cpu": statistics.median(s["cpu_seconds"] for s in ss),
            "cpu_ratio_median": statistics.median(cpu_ratios), "cpu_ratios": sorted(cpu_ratios),
            "rust_res": max(r["max_residual"] for r in rs), "scipy_res": max(s["max_residual"] for s in ss),
            "rust_mib": max(r["peak_mib"] for r in rs), "scipy_mib": max(s["peak_mib"] for s in ss),
            "eval_rel_diff": agree, "eval0_diff_over_lmax": agree0,
        })
        print(json.dumps(rows[-1]), flush=True)
    print()
    for r in rows:
        print(f"CPU seconds of the solve, k = {r['k']}: modlat {r['rust_cpu']:.3f}, scipy {r['scipy_cpu']:.3f}, "
              f"{r['cpu_ratio_median']:.2f}x ({', '.join(f'{x:.2f}' for x in r['cpu_ratios'])})")
    print("| mesh | k | modlat (s) | scipy eigsh (s) | speed-up (median of pairs) | max residual modlat / scipy | peak RSS modlat / scipy (MiB) | max rel. eigenvalue diff (λ₁..) |")
    print("|---|---|---|---|---|---|---|---|")
    name = os.path.basename(args.mesh)
    for r in rows:
        print(f"| {name} ({r['n']} v) | {r['k']} | {r['rust_s']:.3f} | {r['scipy_s']:.3f} | {r['ratio_median']:.2f}× "
              f"({', '.join(f'{x:.2f}' for x in r['ratios'])}) | {r['rust_res']:.1e} / {r['scipy_res']:.1e} | "
              f"{r['rust_mib']:.0f} / {r['scipy_mib']:.0f} | {r['eval_rel_diff']:.1e} |")


if __name__ == "__main__":
    main()
