"""Writes the NumPy-made fixtures read by tests/npy.rs (run once with numpy; the Rust tests never need Python).

Every array is a formula of its index so the test can check values without this script:
  a[i, j] = 10 * i + j (+ 0.5 for floats), shapes given per file.
"""
import numpy as np

def grid(rows, cols, dtype, frac=0.0):
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    return (10 * i + j + frac).astype(dtype)

np.save("f8_2x3.npy", grid(2, 3, "<f8", 0.5))
np.save("f4_2x3.npy", grid(2, 3, "<f4", 0.5))
np.save("be_f8_2x3.npy", grid(2, 3, ">f8", 0.5))
np.save("i8_4.npy", np.array([-3, 0, 7, 2**40], dtype="<i8"))
np.save("i4_2x3.npy", grid(2, 3, "<i4") - 5)
np.save("u1_5.npy", np.array([0, 1, 128, 254, 255], dtype="u1"))
np.save("b1_4.npy", np.array([True, False, False, True]))
np.save("fortran_f8_3x4.npy", np.asfortranarray(grid(3, 4, "<f8", 0.5)))
np.save("scalar_f8.npy", np.float64(2.25))
# Version 2.0 header (forced by a long header is awkward; write it explicitly).
with open("v2_f8_2x3.npy", "wb") as f:
    np.lib.format.write_array(f, grid(2, 3, "<f8", 0.5), version=(2, 0))
with open("v3_f8_2x3.npy", "wb") as f:
    np.lib.format.write_array(f, grid(2, 3, "<f8", 0.5), version=(3, 0))
np.savez("savez.npz", evals=np.array([0.0, 1.5, 2.5]), evecs=grid(4, 2, "<f8", 0.5), labels=np.array([1, 2, 3], dtype="<i8"))
np.savez_compressed("savez_compressed.npz", evals=np.array([0.0, 1.5, 2.5]))
