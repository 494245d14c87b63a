"""Side-by-side comparison of whole commands, modlat against the Python
stack, alternating the two sides in one run (docs/benchmarks.md, "Per-shape
pipeline"). Each run is its own process; the script records its wall time
and its CPU time (user + sys of the child, which other processes' load on a
shared machine inflates much less than the wall time), plus the stage
seconds a side prints as JSON.

Comparisons (--what, several allowed):
  spectrum     `modlat spectrum MESH --eigs K --out X.npz` against
               `eigs_scipy.py MESH K` (reads the mesh, builds L and M, eigsh)
  descriptors  `modlat descriptors MESH --spec hks:50,wks:50,curv:50
               --spectrum X.npz --out D.npy` against `descriptors_pyfm.py
               MESH NPZ --repeat 1` (pyFM HKS / WKS and scipy curvature on
               modlat's spectrum and scales, values checked against modlat's)
  pipeline     the `pipeline` example of modlat-benches (read, spectrum,
               descriptors, module) against `pipeline_python.py`

usage: python3 compare_pipeline.py MESH [--k 200] [--repeat 5] [--what spectrum descriptors pipeline]
  (build first: cargo build --release -p modlat-cli -p modlat-benches --example pipeline)
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "target", "compare-pipeline")


def run(cmd, env=None):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=HERE)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    stages = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            try:
                stages = json.loads(line)
            except json.JSONDecodeError:
                pass
    return {"wall": wall, "cpu": cpu, "stages": stages}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("mesh")
    p.add_argument("--k", type=int, default=200)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--what", nargs="+", default=["spectrum", "descriptors", "pipeline"])
    p.add_argument("--json")
    a = p.parse_args()
    mesh = os.path.abspath(a.mesh)
    os.makedirs(OUT, exist_ok=True)
    modlat = os.path.join(ROOT, "target", "release", "modlat")
    pipeline = os.path.join(ROOT, "target", "release", "examples", "pipeline")
    py = sys.executable
    spectrum_npz = os.path.join(OUT, "spectrum.npz")
    bench_npz = os.path.join(OUT, "descriptors.npz")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    # Inputs of the descriptor comparison: modlat's spectrum file and, for
    # the Python side, the same spectrum with the resolved scales.
    if "descriptors" in a.what:
        run([modlat, "spectrum", mesh, "--eigs", str(a.k), "--out", spectrum_npz])
        run([pipeline, mesh, str(a.k), "hks:50,wks:50,curv:50", "--export", bench_npz])
    sides = {
        "spectrum": (
            [modlat, "spectrum", mesh, "--eigs", str(a.k), "--out", os.path.join(OUT, "s.npz")],
            [py, "eigs_scipy.py", mesh, str(a.k)],
        ),
        "descriptors": (
            [modlat, "descriptors", mesh, "--spec", "hks:50,wks:50,curv:50", "--spectrum", spectrum_npz,
             "--out", os.path.join(OUT, "d.npy")],
            [py, "descriptors_pyfm.py", mesh, bench_npz, "--repeat", "1"],
        ),
        "pipeline": ([pipeline, mesh, str(a.k)], [py, "pipeline_python.py", mesh, str(a.k)]),
    }
    report = {}
    for what in a.what:
        ours_cmd, theirs_cmd = sides[what]
        rows = []
        for r in range(a.repeat):
            ours = run(ours_cmd, env)
            theirs = run(theirs_cmd, env)
            rows.append({"modlat": ours, "python": theirs})
            print(f"{what} {r}: modlat {ours['wall']:.2f} s wall / {ours['cpu']:.2f} s cpu, "
                  f"python {theirs['wall']:.2f} / {theirs['cpu']:.2f}  "
                  f"ratio {theirs['wall'] / ours['wall']:.1f}x wall, {theirs['cpu'] / ours['cpu']:.1f}x cpu",
                  flush=True)
        med = lambda side, key: statistics.median(row[side][key] for row in rows)
        ratios = lambda key: sorted(row["python"][key] / row["modlat"][key] for row in rows)
        report[what] = {
            "rows": rows,
            "median": {s: {k: med(s, k) for k in ("wall", "cpu")} for s in ("modlat", "python")},
            "pair_ratios": {k: ratios(k) for k in ("wall", "cpu")},
        }
        m = report[what]["median"]
        print(f"| {what} | {m['modlat']['wall']:.2f} / {m['modlat']['cpu']:.2f} | "
              f"{m['python']['wall']:.2f} / {m['python']['cpu']:.2f} | "
              f"{statistics.median(ratios('wall')):.1f}x ({', '.join(f'{x:.1f}' for x in ratios('wall'))}) | "
              f"{statistics.median(ratios('cpu')):.1f}x ({', '.join(f'{x:.1f}' for x in ratios('cpu'))}) |", flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(report, fh, indent=1)


if __name__ == "__main__":
    main()
