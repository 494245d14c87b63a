//! Fuzz target: the `.npy` and `.npz` readers on the same arbitrary bytes.
#![no_main]

use std::path::Path;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(a) = modlat_io::decode_npy(Path::new("fuzz.npy"), data) {
        assert_eq!(a.data.len(), a.shape.iter().product::<usize>());
    }
    if let Ok(arrays) = modlat_io::decode_npz(Path::new("fuzz.npz"), data) {
        for (_, a) in arrays {
            assert_eq!(a.data.len(), a.shape.iter().product::<usize>());
        }
    }
});
