"""A minimal reader for the plain triangle OFF files of ../shared/data, shared
by the Python sides of the benchmarks (independent of modlat-io on purpose)."""
import numpy as np


def read_off(path):
    """Positions (|V| x 3) and 0-based triangles (|F| x 3) of an OFF file."""
    with open(path) as fh:
        tokens = [t for line in fh for t in line.split("#")[0].split()]
    assert tokens[0] == "OFF"
    nv, nf = int(tokens[1]), int(tokens[2])
    pos = np.array(tokens[4 : 4 + 3 * nv], dtype=float).reshape(nv, 3)
    faces = np.array(tokens[4 + 3 * nv : 4 + 3 * nv + 4 * nf], dtype=np.int64).reshape(nf, 4)[:, 1:]
    return pos, faces
