"""Python side of benches/benches/io.rs: the same operations with trimesh and numpy.

pip install numpy trimesh; run: python3 benches/python/io_bench.py [DATA_DIR]
Prints the median of 20 runs per operation, in milliseconds.
"""
import os
import statistics
import sys
import tempfile
import time

import numpy as np
import trimesh

data = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("MODLAT_DATA", os.path.join(os.path.dirname(__file__), "../../../shared/data"))
off = os.path.join(data, "tosca_hires/cat0.off")


def median_ms(f, runs=20):
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


mesh = trimesh.load(off, process=False)
n = len(mesh.vertices)
tmp = tempfile.mkdtemp()
ply = os.path.join(tmp, "cat0.ply")
mesh.export(ply, encoding="binary")
evecs = np.sin(np.arange(n * 100, dtype=np.float64)).reshape(n, 100)
npz = os.path.join(tmp, "evecs.npz")

print(f"trimesh {trimesh.__version__}, numpy {np.__version__}")
print(f"io/read_off/cat0/{n}v          {median_ms(lambda: trimesh.load(off, process=False)):8.2f} ms")
print(f"io/read_ply_binary/cat0/{n}v   {median_ms(lambda: trimesh.load(ply, process=False)):8.2f} ms")
print(f"io/write_off/cat0/{n}v         {median_ms(lambda: mesh.export(os.path.join(tmp, 'out.off'))):8.2f} ms")
print(f"io/write_npz/{n}x100           {median_ms(lambda: np.savez(npz, evecs=evecs)):8.2f} ms")
print(f"io/read_npz/{n}x100            {median_ms(lambda: np.load(npz)['evecs']):8.2f} ms")
