"""Whole-process comparisons of modlat with its Python peers, in wall time
with default threads (the headline) and with one thread, CPU seconds beside
(docs/benchmarks.md). Each run is its own process; in every repetition the
two sides and the two thread settings run one after the other, the order of
the sides alternating between repetitions, so that a change of load on the
shared machine hits both. Prints the commit, the load average before and
after, one line per run, and markdown rows to paste verbatim.

Comparisons (several allowed, any order):
  spectrum:MESH:K     `modlat spectrum MESH --eigs K --out X.npz` against
                      `eigs_scipy.py MESH K` (read, L and M in numpy,
                      eigsh(L, K, M, sigma=-0.01/area) in one process)
  pointmap:SRC:DST    `modlat pointmap SRC DST --out MAP` (default method)
                      against `fig7_pyfm.py` on the pair (pyFM WKS functional
                      map, 100 eigenpairs, zoomout_refine 50 -> 100 by 5)
  descriptors:MESH:K  `modlat descriptors MESH --spec hks:50,wks:50,curv:50
                      --spectrum X.npz` against `descriptors_pyfm.py`
  pipeline:MESH:K     the `pipeline` example of modlat-benches against
                      `pipeline_python.py`

Threads: `default` leaves RAYON_NUM_THREADS, OMP_NUM_THREADS,
OPENBLAS_NUM_THREADS and MKL_NUM_THREADS unset (rayon and OpenBLAS take
every core); `1` sets all four to 1.

usage: python3 compare_wall.py [--repeat 5] [--threads default 1] [--json OUT] WHAT [WHAT ...]
  (build first: cargo build --release -p modlat-cli -p modlat-benches --example pipeline;
   Python: numpy, scipy and pyfmaps, e.g. the venv target/venv of `cargo xtask test`
   with `pip install pyfmaps`)
"""
import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
THREAD_VARS = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def environment(threads):
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    if threads != "default":
        env.update({k: str(threads) for k in THREAD_VARS})
    return env


def run(cmd, env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=HERE)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu}


def commit():
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return git("rev-parse", "--short", "HEAD") + (" (with uncommitted changes)" if dirty else "")


def load():
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


def sides(what, scratch):
    """(label, modlat command, python command, prepare) of one comparison."""
    kind, *args = what.split(":")
    modlat = os.path.join(ROOT, "target", "release", "modlat")
    py = sys.executable
    if kind == "spectrum":
        mesh, k = os.path.abspath(args[0]), args[1]
        label = f"`modlat spectrum` {os.path.basename(mesh)}, k = {k}"
        return (label, lambda: [modlat, "spectrum", mesh, "--eigs", k, "--out", os.path.join(scratch, "s.npz")],
                lambda: [py, "eigs_scipy.py", mesh, k], None)
    if kind == "pointmap":
        src, dst = os.path.abspath(args[0]), os.path.abspath(args[1])
        dataset = os.path.basename(os.path.dirname(src))
        data = os.path.dirname(os.path.dirname(src))
        name = lambda p: os.path.splitext(os.path.basename(p))[0]
        pairs = os.path.join(scratch, "pair.tsv")
        with open(pairs, "w") as fh:
            fh.write(f"{dataset}\t{name(src)}\t{name(dst)}\n")
        label = f"`modlat pointmap` {dataset} {name(src)} → {name(dst)}"

        def pyfm():
            out = tempfile.mkdtemp(dir=scratch)  # fig7_pyfm.py skips pairs it has written
            return [py, "fig7_pyfm.py", pairs, data, out]
        return (label, lambda: [modlat, "pointmap", src, dst, "--out", os.path.join(scratch, "map.txt")], pyfm, None)
    if kind == "descriptors":
        mesh, k = os.path.abspath(args[0]), args[1]
        spectrum, exported = os.path.join(scratch, "desc-spectrum.npz"), os.path.join(scratch, "desc-export.npz")
        pipeline = os.path.join(ROOT, "target", "release", "examples", "pipeline")

        def prepare():
            run([modlat, "spectrum", mesh, "--eigs", k, "--out", spectrum], environment("default"))
            run([pipeline, mesh, k, "hks:50,wks:50,curv:50", "--export", exported], environment("default"))
        label = f"`modlat descriptors` hks:50,wks:50,curv:50 {os.path.basename(mesh)}, k = {k}"
        return (label, lambda: [modlat, "descriptors", mesh, "--spec", "hks:50,wks:50,curv:50", "--spectrum",
                                spectrum, "--out", os.path.join(scratch, "d.npy")],
                lambda: [py, "descriptors_pyfm.py", mesh, exported, "--repeat", "1"], prepare)
    if kind == "pipeline":
        mesh, k = os.path.abspath(args[0]), args[1]
        pipeline = os.path.join(ROOT, "target", "release", "examples", "pipeline")
        label = f"per-shape pipeline (read, spectrum, descriptors, module) {os.path.basename(mesh)}, k = {k}"
        return label, lambda: [pipeline, mesh, k], lambda: [py, "pipeline_python.py", mesh, k], None
    sys.exit(f"unknown comparison {what!r}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", nargs="+")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", nargs="+", default=["default", "1"])
    ap.add_argument("--json")
    a = ap.parse_args()
    scratch = tempfile.mkdtemp(prefix="compare-wall-")
    print(f"commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
          f"load average {load()}", flush=True)
    report = []
    try:
        for what in a.what:
            label, ours, theirs, prepare = sides(what, scratch)
            if prepare:
                prepare()
            runs = {t: {"modlat": [], "python": []} for t in a.threads}
            for r in range(a.repeat):
                for t in a.threads:
                    env = environment(t)
                    order = [("modlat", ours), ("python", theirs)]
                    for side, cmd in (order if r % 2 == 0 else order[::-1]):
                        row = run(cmd(), env)
                        runs[t][side].append(row)
                        print(f"{what} threads={t} {side}: {row['wall']:.3f} s wall, {row['cpu']:.3f} s CPU",
                              flush=True)
            report.append({"what": what, "label": label, "runs": runs})
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"load average after: {load()}")
    print()
    print("| work | threads | modlat wall (CPU) s | Python wall (CPU) s | ratio, wall (each pair) | ratio, CPU |")
    print("|---|---|---|---|---|---|")
    med = lambda rows, key: statistics.median(x[key] for x in rows)
    for item in report:
        for t in a.threads:
            m, p = item["runs"][t]["modlat"], item["runs"][t]["python"]
            pairs = sorted(y["wall"] / x["wall"] for x, y in zip(m, p))
            cpu = statistics.median(y["cpu"] / x["cpu"] for x, y in zip(m, p))
            print(f"| {item['label']} | {t} | {med(m, 'wall'):.3f} ({med(m, 'cpu'):.3f}) | "
                  f"{med(p, 'wall'):.3f} ({med(p, 'cpu'):.3f}) | **{statistics.median(pairs):.2f}×** "
                  f"({', '.join(f'{x:.2f}' for x in pairs)}) | {cpu:.2f}× |")
    if "default" in a.threads and "1" in a.threads:
        print()
        print("| work | modlat: 1 thread / default (wall) | Python: 1 thread / default (wall) |")
        print("|---|---|---|")
        for item in report:
            r = item["runs"]
            speed = lambda side: med(r["1"][side], "wall") / med(r["default"][side], "wall")
            print(f"| {item['label']} | {speed('modlat'):.2f}× | {speed('python'):.2f}× |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"commit": commit(), "report": report}, fh, indent=1)


if __name__ == "__main__":
    main()
