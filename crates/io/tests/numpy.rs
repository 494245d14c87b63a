//! NumPy arrays: files written by NumPy itself (tests/data, see make_fixtures.py), write → read
//! round trips, and the ZIP structure of our `.npz` parsed independently of the reader.
#![allow(clippy::unwrap_used)]

mod common;

use modlat_io::{
    NpyArray, NpzArray, RowSink, crc32, read_npy, read_npz, read_npz_streamed, write_npy, write_npy_columns,
    write_npy_i64, write_npz, write_npz_arrays,
};
use proptest::prelude::*;

/// `10 i + j + frac` on a `rows × cols` grid, row-major — the formula of make_fixtures.py.
fn grid(rows: usize, cols: usize, frac: f64) -> Vec<f64> {
    (0..rows).flat_map(|i| (0..cols).map(move |j| (10 * i + j) as f64 + frac)).collect()
}

#[test]
fn reads_numpy_written_npy_of_every_supported_dtype() {
    let check = |name: &str, shape: &[usize], data: Vec<f64>| {
        let a = read_npy(&common::test_data(name)).unwrap();
        assert_eq!(a.shape, shape, "{name}");
        assert_eq!(a.data, data, "{name}");
    };
    check("f8_2x3.npy", &[2, 3], grid(2, 3, 0.5));
    check("f4_2x3.npy", &[2, 3], grid(2, 3, 0.5));
    check("be_f8_2x3.npy", &[2, 3], grid(2, 3, 0.5));
    check("v2_f8_2x3.npy", &[2, 3], grid(2, 3, 0.5));
    check("v3_f8_2x3.npy", &[2, 3], grid(2, 3, 0.5));
    check("fortran_f8_3x4.npy", &[3, 4], grid(3, 4, 0.5));
    check("i8_4.npy", &[4], vec![-3.0, 0.0, 7.0, (1u64 << 40) as f64]);
    check("i4_2x3.npy", &[2, 3], grid(2, 3, -5.0));
    check("u1_5.npy", &[5], vec![0.0, 1.0, 128.0, 254.0, 255.0]);
    check("b1_4.npy", &[4], vec![1.0, 0.0, 0.0, 1.0]);
    check("scalar_f8.npy", &[], vec![2.25]);
}

#[test]
fn reads_numpy_savez() {
    let arrays = read_npz(&common::test_data("savez.npz")).unwrap();
    let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["evals", "evecs", "labels"]);
    assert_eq!(arrays[0].1.data, vec![0.0, 1.5, 2.5]);
    assert_eq!(arrays[1].1.shape, vec![4, 2]);
    assert_eq!(arrays[1].1.data, grid(4, 2, 0.5));
    assert_eq!(arrays[1].1.get(3, 1), Some(31.5));
    assert_eq!(arrays[2].1.data, vec![1.0, 2.0, 3.0]);
}

#[test]
fn our_npy_is_byte_identical_to_numpy_save() {
    // numpy.save of a C-order <f8 array writes exactly this header and data.
    let dir = common::scratch("npy-bytes");
    let path = dir.join("a.npy");
    write_npy(&path, &NpyArray::matrix(2, 3, grid(2, 3, 0.5)).unwrap()).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(common::test_data("f8_2x3.npy")).unwrap());
}

#[test]
fn i64_labels_round_trip() {
    let dir = common::scratch("npy-i64");
    let path = dir.join("labels.npy");
    write_npy_i64(&path, &[2, 2], &[-1, 0, 5, 1 << 50]).unwrap();
    let a = read_npy(&path).unwrap();
    assert_eq!((a.shape, a.data), (vec![2, 2], vec![-1.0, 0.0, 5.0, (1u64 << 50) as f64]));
    assert!(write_npy_i64(&path, &[3], &[1, 2]).is_err());
}

#[test]
fn mismatched_shape_is_a_write_error() {
    let dir = common::scratch("npy-shape");
    let bad = NpyArray { shape: vec![2, 2], data: vec![1.0; 3] };
    assert!(write_npy(&dir.join("a.npy"), &bad).is_err());
    assert!(write_npz(&dir.join("a.npz"), &[("a", &bad)]).is_err());
    let ok = NpyArray::vector(vec![1.0]);
    assert!(write_npz(&dir.join("b.npz"), &[("a", &ok), ("a", &ok)]).is_err(), "duplicate name");
    assert!(write_npz(&dir.join("c.npz"), &[("", &ok)]).is_err(), "empty name");
    assert!(!dir.join("b.npz").exists());
}

fn u16_at(b: &[u8], at: usize) -> usize {
    usize::from(u16::from_le_bytes([b[at], b[at + 1]]))
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

#[test]
fn npz_zip_structure_is_valid() {
    let dir = common::scratch("npz-structure");
    let path = dir.join("s.npz");
    let evals = NpyArray::vector(vec![0.0, 1.0, 2.0]);
    let evecs = NpyArray::matrix(3, 2, grid(3, 2, 0.25)).unwrap();
    write_npz(&path, &[("evals", &evals), ("evecs", &evecs)]).unwrap();
    let b = std::fs::read(&path).unwrap();
    // End of central directory: the last 22 bytes (no comment).
    let eocd = b.len() - 22;
    assert_eq!(u32_at(&b, eocd), 0x0605_4b50);
    assert_eq!(u16_at(&b, eocd + 10), 2, "two entries");
    let cd_size = u32_at(&b, eocd + 12) as usize;
    let cd_offset = u32_at(&b, eocd + 16) as usize;
    assert_eq!(cd_offset + cd_size, eocd);
    let mut at = cd_offset;
    for (name, array) in [("evals.npy", &evals), ("evecs.npy", &evecs)] {
        assert_eq!(u32_at(&b, at), 0x0201_4b50);
        assert_eq!(u16_at(&b, at + 10), 0, "stored");
        let crc = u32_at(&b, at + 16);
        let size = u32_at(&b, at + 20) as usize;
        assert_eq!(size, u32_at(&b, at + 24) as usize);
        let name_len = u16_at(&b, at + 28);
        assert_eq!(&b[at + 46..at + 46 + name_len], name.as_bytes());
        let local = u32_at(&b, at + 42) as usize;
        assert_eq!(u32_at(&b, local), 0x0403_4b50);
        assert_eq!(u32_at(&b, local + 14), crc, "local and central CRC agree");
        let data_start = local + 30 + u16_at(&b, local + 26) + u16_at(&b, local + 28);
        let data = &b[data_start..data_start + size];
        assert_eq!(crc32(data), crc, "{name}: CRC-32 of the stored data");
        // The entry is exactly the .npy file write_npy produces.
        let single = dir.join("single.npy");
        write_npy(&single, array).unwrap();
        assert_eq!(data, std::fs::read(&single).unwrap().as_slice());
        at += 46 + name_len + u16_at(&b, at + 30) + u16_at(&b, at + 32);
    }
    assert_eq!(at, eocd);
}

#[test]
fn npz_is_deterministic() {
    let dir = common::scratch("npz-det");
    let a = NpyArray::vector(vec![1.0, 2.0]);
    write_npz(&dir.join("1.npz"), &[("a", &a)]).unwrap();
    write_npz(&dir.join("2.npz"), &[("a", &a)]).unwrap();
    assert_eq!(std::fs::read(dir.join("1.npz")).unwrap(), std::fs::read(dir.join("2.npz")).unwrap());
}

fn arb_array() -> impl Strategy<Value = NpyArray> {
    proptest::collection::vec(0usize..5, 0..4).prop_flat_map(|shape| {
        let n: usize = shape.iter().product();
        proptest::collection::vec(any::<f64>(), n).prop_map(move |data| NpyArray { shape: shape.clone(), data })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn npy_and_npz_round_trip_bit_exactly(a in arb_array(), b in arb_array()) {
        let dir = common::scratch("npy-prop");
        let bits = |x: &NpyArray| x.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        write_npy(&dir.join("a.npy"), &a).unwrap();
        let back = read_npy(&dir.join("a.npy")).unwrap();
        prop_assert_eq!(&back.shape, &a.shape);
        prop_assert_eq!(bits(&back), bits(&a));
        write_npz(&dir.join("z.npz"), &[("first", &a), ("second/b", &b)]).unwrap();
        let z = read_npz(&dir.join("z.npz")).unwrap();
        prop_assert_eq!(z.len(), 2);
        prop_assert_eq!(z[0].0.as_str(), "first");
        prop_assert_eq!(z[1].0.as_str(), "second/b");
        prop_assert_eq!(&z[1].1.shape, &b.shape);
        prop_assert_eq!(bits(&z[0].1), bits(&a));
        prop_assert_eq!(bits(&z[1].1), bits(&b));
    }
}

/// A ZIP container laid out the way numpy's `savez_compressed` writes it (Python's `zipfile`
/// with `ZIP_DEFLATED`: local header with CRC and sizes, raw deflate data, central directory,
/// end record), from `(entry name, uncompressed bytes)`; deflated with flate2's encoder.
fn deflated_zip(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    use std::io::Write;
    let (mut out, mut central) = (Vec::new(), Vec::new());
    let p16 = |v: &mut Vec<u8>, x: u16| v.extend_from_slice(&x.to_le_bytes());
    let p32 = |v: &mut Vec<u8>, x: u32| v.extend_from_slice(&x.to_le_bytes());
    for (name, data) in entries {
        let mut encoder = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::default());
        encoder.write_all(data).unwrap();
        let packed = encoder.finish().unwrap();
        let (crc, offset) = (crc32(data), out.len() as u32);
        let fields = |v: &mut Vec<u8>| {
            p16(v, 20); // version needed
            p16(v, 0); // flags
            p16(v, 8); // method: deflated
            p32(v, 0); // time, date
            p32(v, crc);
            p32(v, packed.len() as u32);
            p32(v, data.len() as u32);
            p16(v, name.len() as u16);
            p16(v, 0); // extra
        };
        p32(&mut out, 0x0403_4b50);
        fields(&mut out);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&packed);
        p32(&mut central, 0x0201_4b50);
        p16(&mut central, 20); // version made by
        fields(&mut central);
        p16(&mut central, 0); // comment
        p16(&mut central, 0); // disk
        p16(&mut central, 0); // internal attributes
        p32(&mut central, 0o600 << 16);
        p32(&mut central, offset);
        central.extend_from_slice(name.as_bytes());
    }
    let cd_offset = out.len() as u32;
    out.extend_from_slice(&central);
    p32(&mut out, 0x0605_4b50);
    p32(&mut out, 0); // disks
    p16(&mut out, entries.len() as u16);
    p16(&mut out, entries.len() as u16);
    p32(&mut out, central.len() as u32);
    p32(&mut out, cd_offset);
    p16(&mut out, 0);
    out
}

#[test]
fn savez_compressed_files_are_read_not_refused() {
    // The numpy-written fixture (make_fixtures.py: np.savez_compressed, one deflated entry).
    let arrays = read_npz(&common::test_data("savez_compressed.npz")).unwrap();
    assert_eq!(arrays.len(), 1);
    assert_eq!(arrays[0].0, "evals");
    assert_eq!(arrays[0].1.data, vec![0.0, 1.5, 2.5]);
    // A larger archive in the same layout, deflated here: two arrays, one of them 40 x 30 and
    // compressible, the other int64; values must come back exactly.
    let dir = common::scratch("npz-deflated");
    let big = NpyArray::matrix(40, 30, grid(40, 30, 0.25)).unwrap();
    write_npy(&dir.join("big.npy"), &big).unwrap();
    write_npy_i64(&dir.join("ids.npy"), &[5], &[4, -1, 0, 1 << 40, 7]).unwrap();
    let entries = vec![
        ("big.npy", std::fs::read(dir.join("big.npy")).unwrap()),
        ("ids.npy", std::fs::read(dir.join("ids.npy")).unwrap()),
    ];
    let zip = deflated_zip(&entries);
    assert!(zip.len() < entries[0].1.len(), "the test data must actually be compressed");
    let path = dir.join("deflated.npz");
    std::fs::write(&path, &zip).unwrap();
    let arrays = read_npz(&path).unwrap();
    assert_eq!(arrays[0].0, "big");
    assert_eq!(arrays[0].1, big);
    assert_eq!(arrays[1].0, "ids");
    assert_eq!(arrays[1].1.data, vec![4.0, -1.0, 0.0, (1u64 << 40) as f64, 7.0]);
    // The CRC is still checked, on the inflated bytes: a wrong stored CRC is refused.
    let mut bad_crc = zip.clone();
    bad_crc[14] ^= 0x01; // local header CRC
    let eocd = zip.len() - 22;
    let cd = u32::from_le_bytes(zip[eocd + 16..eocd + 20].try_into().unwrap()) as usize;
    bad_crc[cd + 16] ^= 0x01; // central directory CRC of the first entry
    std::fs::write(&path, &bad_crc).unwrap();
    let e = read_npz(&path).unwrap_err();
    assert!(e.to_string().contains("CRC-32 mismatch"), "{e}");
    // A directory that claims a different uncompressed size is refused, not truncated or padded.
    let mut bad_size = zip.clone();
    let size_at = cd + 24;
    let claimed = u32::from_le_bytes(bad_size[size_at..size_at + 4].try_into().unwrap()) - 8;
    bad_size[size_at..size_at + 4].copy_from_slice(&claimed.to_le_bytes());
    std::fs::write(&path, &bad_size).unwrap();
    let e = read_npz(&path).unwrap_err();
    assert!(e.to_string().contains("the directory says"), "{e}");
    // Garbage instead of deflate data is an error naming the entry, not a panic.
    let mut garbage = zip.clone();
    let data_at = 30 + "big.npy".len();
    for b in &mut garbage[data_at..data_at + 16] {
        *b = 0xff;
    }
    std::fs::write(&path, &garbage).unwrap();
    let e = read_npz(&path).unwrap_err();
    assert!(e.to_string().contains("\"big.npy\""), "{e}");
}

#[test]
fn index_arrays_are_written_as_int64() {
    // write_npz_arrays writes i64 arrays with the `<i8` descr numpy reads as int64.
    use modlat_io::{NpzArray, write_npz_arrays};
    let dir = common::scratch("npz-i64");
    let path = dir.join("mixed.npz");
    let values = NpyArray::vector(vec![0.5, -1.25]);
    let ids = [3i64, 0, (1 << 53) + 1];
    write_npz_arrays(&path, &[("values", NpzArray::from(&values)), ("ids", NpzArray::I64 { shape: &[3], data: &ids })])
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let header = |descr: &str| bytes.windows(descr.len()).any(|w| w == descr.as_bytes());
    assert!(header("'descr': '<i8'") && header("'descr': '<f8'"), "one array of each dtype");
    // The i64 payload is stored verbatim (2^53 + 1 is not representable in f64).
    let raw = ((1i64 << 53) + 1).to_le_bytes();
    assert!(bytes.windows(8).any(|w| w == raw));
    let arrays = read_npz(&path).unwrap();
    assert_eq!(arrays[0].1.data, vec![0.5, -1.25]);
    assert_eq!(arrays[1].1.data[..2], [3.0, 0.0]);
    // A shape that does not match the data is refused.
    assert!(write_npz_arrays(&path, &[("ids", NpzArray::I64 { shape: &[2], data: &ids })]).is_err());
}

/// Collects what [`read_npz_streamed`] hands over: the shape, and the rows in C order with the
/// first row of every block.
#[derive(Default)]
struct Collect {
    shape: Vec<usize>,
    data: Vec<f64>,
    firsts: Vec<usize>,
}

impl RowSink for Collect {
    fn start(&mut self, shape: &[usize]) -> Result<(), String> {
        self.shape = shape.to_vec();
        Ok(())
    }
    fn rows(&mut self, first: usize, values: &[f64]) {
        let cols: usize = self.shape.iter().skip(1).product();
        assert_eq!(first * cols, self.data.len(), "blocks arrive in order, every row once");
        self.firsts.push(first);
        self.data.extend_from_slice(values);
    }
}

/// Columns of the row-major `rows × cols` matrix `data`.
fn columns_of(rows: usize, cols: usize, data: &[f64]) -> Vec<Vec<f64>> {
    (0..cols).map(|j| (0..rows).map(|i| data[i * cols + j]).collect()).collect()
}

#[test]
fn matrices_written_from_columns_are_the_same_bytes_as_from_rows() {
    let dir = common::scratch("npy-columns");
    // 3000 x 50 doubles span two conversion blocks of 1 MiB; 7 x 3 and 0 x 4 are the small cases.
    for (rows, cols) in [(3000, 50), (7, 3), (0, 4), (5, 0)] {
        let data: Vec<f64> = (0..rows * cols).map(|i| (i as f64 * 0.37).sin() * 1e3).collect();
        let columns = columns_of(rows, cols, &data);
        let refs: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
        let array = NpyArray::matrix(rows, cols, data.clone()).unwrap();
        write_npy(&dir.join("rows.npy"), &array).unwrap();
        write_npy_columns(&dir.join("cols.npy"), rows, &refs).unwrap();
        assert_eq!(std::fs::read(dir.join("rows.npy")).unwrap(), std::fs::read(dir.join("cols.npy")).unwrap());
        let evals = NpyArray::vector(vec![0.5, 1.5]);
        write_npz(&dir.join("rows.npz"), &[("evals", &evals), ("evecs", &array)]).unwrap();
        let streamed = [("evals", NpzArray::F64(&evals)), ("evecs", NpzArray::Columns { rows, columns: &refs })];
        write_npz_arrays(&dir.join("cols.npz"), &streamed).unwrap();
        assert_eq!(std::fs::read(dir.join("rows.npz")).unwrap(), std::fs::read(dir.join("cols.npz")).unwrap());
    }
    // A column of the wrong length is refused before anything is written.
    let (a, b) = (vec![1.0, 2.0], vec![3.0]);
    assert!(write_npy_columns(&dir.join("bad.npy"), 2, &[&a, &b]).is_err());
    assert!(!dir.join("bad.npy").exists());
}

#[test]
fn streamed_npz_reads_give_the_values_of_read_npz_and_check_the_crc() {
    let dir = common::scratch("npz-streamed");
    let (rows, cols) = (3000, 50);
    let big = NpyArray::matrix(rows, cols, (0..rows * cols).map(|i| i as f64 - 0.25).collect()).unwrap();
    let evals = NpyArray::vector(vec![0.0, 1.5, 2.5]);
    let path = dir.join("s.npz");
    write_npz(&path, &[("evals", &evals), ("evecs", &big)]).unwrap();
    let mut sink = Collect::default();
    let rest = read_npz_streamed(&path, "evecs", &mut sink).unwrap();
    assert_eq!(sink.shape, vec![rows, cols]);
    assert_eq!(sink.data, big.data);
    assert!(sink.firsts.len() >= 2, "more than one block: {:?}", sink.firsts);
    assert_eq!(rest, vec![("evals".to_string(), evals.clone())]);
    // numpy's own savez file (every array read; `evecs` streamed) and a missing name.
    let mut sink = Collect::default();
    let rest = read_npz_streamed(&common::test_data("savez.npz"), "evecs", &mut sink).unwrap();
    assert_eq!((sink.shape.clone(), sink.data.clone()), (vec![4, 2], grid(4, 2, 0.5)));
    assert_eq!(rest.len(), 2);
    assert!(read_npz_streamed(&path, "nope", &mut Collect::default()).is_err());
    // One flipped bit in the last value: read_npz and the streamed read both refuse the file.
    // The archive is evals then evecs, so the bytes right before the first central directory
    // entry are the last value of evecs.
    let mut bytes = std::fs::read(&path).unwrap();
    let first_central = bytes.windows(4).position(|w| w == [0x50, 0x4b, 0x01, 0x02]).unwrap();
    bytes[first_central - 3] ^= 0x10;
    let corrupt = dir.join("corrupt.npz");
    std::fs::write(&corrupt, &bytes).unwrap();
    assert!(read_npz(&corrupt).unwrap_err().to_string().contains("CRC"));
    let e = read_npz_streamed(&corrupt, "evecs", &mut Collect::default()).unwrap_err().to_string();
    assert!(e.contains("CRC"), "{e}");
    // Truncated: the directory is gone.
    std::fs::write(&corrupt, &bytes[..bytes.len() / 2]).unwrap();
    assert!(read_npz_streamed(&corrupt, "evecs", &mut Collect::default()).is_err());
}

#[test]
fn a_fortran_order_or_deflated_array_is_streamed_as_one_block() {
    let dir = common::scratch("npz-streamed-other");
    // The numpy-written Fortran-order fixture, stored in an archive as is.
    let fortran = std::fs::read(common::test_data("fortran_f8_3x4.npy")).unwrap();
    let zip = deflated_zip(&[("f.npy", fortran)]);
    let path = dir.join("f.npz");
    std::fs::write(&path, zip).unwrap();
    let mut sink = Collect::default();
    read_npz_streamed(&path, "f", &mut sink).unwrap();
    assert_eq!((sink.shape.clone(), sink.data.clone(), sink.firsts.clone()), (vec![3, 4], grid(3, 4, 0.5), vec![0]));
}
