//! A little fuzzing: random bytes and mutated valid files never panic any reader.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use modlat_io::{read_index_map, read_mesh, read_npy, read_npz, read_raw};
use proptest::prelude::*;

const OFF: &[u8] = b"COFF\n# c\n4 2 0\n0 0 0 1 1 1\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n3 0 1 2\n";
const PLY_HEAD: &[u8] = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
    property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
const OBJ: &[u8] = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf -1 -2 -3\n";

/// Applies `edits` (position, new byte) and a truncation to `base`.
fn mutate(base: &[u8], edits: &[(usize, u8)], keep: usize) -> Vec<u8> {
    let mut out = base.to_vec();
    for &(at, byte) in edits {
        if !out.is_empty() {
            let at = at % out.len();
            out[at] = byte;
        }
    }
    out.truncate(keep.max(1));
    out
}

fn every_reader(dir: &Path, bytes: &[u8]) {
    for name in ["f.off", "f.ply", "f.obj"] {
        let path = common::write(dir, name, bytes);
        let _ = read_raw(&path);
        let _ = read_mesh(&path);
    }
    let _ = read_npy(&common::write(dir, "f.npy", bytes));
    let _ = read_npz(&common::write(dir, "f.npz", bytes));
    let _ = read_index_map(&common::write(dir, "f.vts", bytes));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        every_reader(&common::scratch("fuzz-random"), &bytes);
    }

    #[test]
    fn mutated_valid_files_never_panic(
        which in 0usize..5,
        edits in proptest::collection::vec((any::<usize>(), prop_oneof![any::<u8>(), Just(b' '), Just(b'\n'), Just(b'9')]), 0..6),
        keep in 0usize..400,
    ) {
        let npy = std::fs::read(common::test_data("fortran_f8_3x4.npy")).unwrap();
        let npz = std::fs::read(common::test_data("savez.npz")).unwrap();
        let base: &[u8] = match which {
            0 => OFF,
            1 => PLY_HEAD,
            2 => OBJ,
            3 => &npy,
            _ => &npz,
        };
        let keep = if which >= 3 { keep * 3 } else { keep };
        every_reader(&common::scratch("fuzz-mutated"), &mutate(base, &edits, keep));
    }
}
