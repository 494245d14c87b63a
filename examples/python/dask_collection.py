"""A collection of shape modules built on a Dask cluster.

Starts a LocalCluster of two single-threaded worker processes (or connects
to a running scheduler given as the first argument, e.g.
tcp://scheduler:8786 -- then the mesh paths must be readable by every
worker), builds the collection of the fixture wolves with one task per
shape, and checks it against the serial build byte for byte.

usage: python examples/python/dask_collection.py [SCHEDULER] [OUT_DIR]
"""

import os
import sys
import tempfile
import time

from dask.distributed import Client, LocalCluster

import modlat
import modlat.distributed as md

HERE = os.path.dirname(os.path.abspath(__file__))
MESHES = [os.path.join(HERE, "..", "..", "fixtures", f"wolf{i}.off") for i in (0, 1)]
SPEC = "hks:50,wks:50,curv:50"


def main():
    out = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="modlat-collection-")
    if len(sys.argv) > 1 and sys.argv[1] != "local":
        client, cluster = Client(sys.argv[1]), None
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None)
        client = Client(cluster)
    try:
        t = time.perf_counter()
        coll = md.build_collection(client, MESHES, os.path.join(out, "dask"), SPEC, k=100)
        t_dask = time.perf_counter() - t
        t = time.perf_counter()
        md.build_collection_serial(MESHES, os.path.join(out, "serial"), SPEC, k=100)
        t_serial = time.perf_counter() - t
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    same = all(
        open(os.path.join(out, "dask", n), "rb").read() == open(os.path.join(out, "serial", n), "rb").read()
        for n in ["collection.json", "collection.journal"] + [m["file"] for m in coll.members]
    )
    for m in coll.members:
        print(f"  {m['name']:<8} {m['n_vertices']} vertices, rank {m['rank']}, cond(E) {m['cond']:.3e}")
    print(f"dask {t_dask:.1f} s, serial {t_serial:.1f} s; identical files: {same}  ({out})")
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main()
