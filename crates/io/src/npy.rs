//! NumPy `.npy` arrays: an own reader (versions 1.0/2.0/3.0, numeric dtypes of either byte order,
//! C or Fortran order, converted to f64 in C order) and writer (`<f8` or `<i8`, C order, version
//! 1.0, header padded so the data starts at a multiple of 64 bytes, as NumPy does).

use std::io::Write;
use std::path::Path;

use crate::IoError;
use crate::fsutil::{read_bytes, write_atomic, write_bytes_atomic};

const MAGIC: &[u8] = b"\x93NUMPY";

/// A dense n-dimensional f64 array in C (row-major) order: element `(i, j)` of a matrix is
/// `data[i * cols + j]`. Per-vertex arrays have one row per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Extent of each axis (empty for a 0-d scalar).
    pub shape: Vec<usize>,
    /// The values, C order; `data.len()` is the product of `shape`.
    pub data: Vec<f64>,
}

impl NpyArray {
    /// An array of any shape; fails if `data.len()` is not the product of `shape`.
    pub fn new(shape: Vec<usize>, data: Vec<f64>) -> Result<Self, IoError> {
        let expected = element_count(&shape);
        if expected != Some(data.len()) {
            return Err(IoError::Shape { expected: expected.unwrap_or(usize::MAX), len: data.len(), shape });
        }
        Ok(Self { shape, data })
    }

    /// A `rows × cols` matrix from row-major `data`.
    pub fn matrix(rows: usize, cols: usize, data: Vec<f64>) -> Result<Self, IoError> {
        Self::new(vec![rows, cols], data)
    }

    /// A 1-d array.
    pub fn vector(data: Vec<f64>) -> Self {
        Self { shape: vec![data.len()], data }
    }

    /// Number of rows: `shape[0]` (1 for a 0-d array).
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(1)
    }

    /// Number of columns: the product of `shape[1..]` (1 for 0-d and 1-d arrays).
    pub fn cols(&self) -> usize {
        self.shape.iter().skip(1).product()
    }

    /// Element `(i, j)` of the array seen as `rows() × cols()`, `None` if out of range.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        if i >= self.rows() || j >= self.cols() {
            return None;
        }
        self.data.get(i * self.cols() + j).copied()
    }
}

fn element_count(shape: &[usize]) -> Option<usize> {
    shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d))
}

/// The header dictionary text for a C-order array (no padding).
fn header_dict(descr: &str, shape: &[usize]) -> String {
    let dims = match shape {
        [n] => format!("{n},"),
        _ => shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "),
    };
    format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({dims}), }}")
}

/// Appends the `.npy` preamble (magic, version 1.0, header padded with spaces and `\n` so the
/// data starts at a multiple of 64 bytes, as NumPy writes it) to `out`.
fn push_preamble(out: &mut Vec<u8>, path: &Path, descr: &str, shape: &[usize]) -> Result<(), IoError> {
    let mut header = header_dict(descr, shape);
    let unpadded = MAGIC.len() + 2 + 2 + header.len() + 1;
    header.extend(std::iter::repeat_n(' ', unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let len = u16::try_from(header.len())
        .map_err(|_| IoError::mismatch(path, format!("npy header for shape {shape:?} is too long")))?;
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    Ok(())
}

fn check_len(path: &Path, shape: &[usize], len: usize) -> Result<(), IoError> {
    if element_count(shape) != Some(len) {
        return Err(IoError::mismatch(path, format!("array shape {shape:?} does not match its {len} values")));
    }
    Ok(())
}

/// Appends the `.npy` preamble of a `<f8` array of the given shape and `len` values to `out`
/// (fails if the shape does not match `len`).
pub(crate) fn push_f64_preamble(out: &mut Vec<u8>, path: &Path, shape: &[usize], len: usize) -> Result<(), IoError> {
    check_len(path, shape, len)?;
    push_preamble(out, path, "<f8", shape)
}

/// As [`push_f64_preamble`] for `<i8`.
pub(crate) fn push_i64_preamble(out: &mut Vec<u8>, path: &Path, shape: &[usize], len: usize) -> Result<(), IoError> {
    check_len(path, shape, len)?;
    push_preamble(out, path, "<i8", shape)
}

/// Appends the `.npy` bytes of an f64 array (`<f8`) to `out`.
pub(crate) fn push_f64(out: &mut Vec<u8>, path: &Path, array: &NpyArray) -> Result<(), IoError> {
    check_len(path, &array.shape, array.data.len())?;
    out.reserve(128 + 8 * array.data.len());
    push_preamble(out, path, "<f8", &array.shape)?;
    for v in &array.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(())
}

/// The `.npy` bytes of an f64 array (`<f8`).
pub(crate) fn encode_f64(path: &Path, array: &NpyArray) -> Result<Vec<u8>, IoError> {
    let mut out = Vec::new();
    push_f64(&mut out, path, array)?;
    Ok(out)
}

/// Writes `array` as `<f8`, C order, npy version 1.0 (atomically).
pub fn write_npy(path: &Path, array: &NpyArray) -> Result<(), IoError> {
    let bytes = encode_f64(path, array)?;
    write_bytes_atomic(path, &bytes)
}

/// Bytes per block when values are converted on their way to or from a file.
pub(crate) const BLOCK_BYTES: usize = 1 << 20;

/// The `.npy` preamble (magic, version, header) of a `<f8` array of the given shape.
pub(crate) fn f64_preamble(path: &Path, shape: &[usize]) -> Result<Vec<u8>, IoError> {
    let mut out = Vec::with_capacity(128);
    push_preamble(&mut out, path, "<f8", shape)?;
    Ok(out)
}

/// Checks that every column of a `rows × columns.len()` matrix has `rows` values.
pub(crate) fn check_columns(path: &Path, rows: usize, columns: &[&[f64]]) -> Result<(), IoError> {
    if let Some(j) = columns.iter().position(|c| c.len() != rows) {
        return Err(IoError::mismatch(
            path,
            format!("column {j} has {} values, the matrix has {rows} rows", columns[j].len()),
        ));
    }
    Ok(())
}

/// Writes the values of the matrix with the given columns in C order (row by row, `<f8`) to
/// `w`, converting one block of rows at a time; every byte written also goes to `hash`.
pub(crate) fn write_columns_c_order(
    w: &mut impl Write,
    rows: usize,
    columns: &[&[f64]],
    mut hash: Option<&mut crc32fast::Hasher>,
) -> std::io::Result<()> {
    let cols = columns.len();
    if cols == 0 || rows == 0 {
        return Ok(());
    }
    let block_rows = (BLOCK_BYTES / (8 * cols)).clamp(1, rows);
    let mut buf = vec![0u8; block_rows * cols * 8];
    let mut first = 0;
    while first < rows {
        let n = block_rows.min(rows - first);
        let bytes = &mut buf[..n * cols * 8];
        for (j, column) in columns.iter().enumerate() {
            for (i, v) in column[first..first + n].iter().enumerate() {
                let at = (i * cols + j) * 8;
                bytes[at..at + 8].copy_from_slice(&v.to_le_bytes());
            }
        }
        if let Some(h) = hash.as_deref_mut() {
            h.update(bytes);
        }
        w.write_all(bytes)?;
        first += n;
    }
    Ok(())
}

/// Writes the `rows × columns.len()` float64 matrix whose column `j` is `columns[j]` as a
/// `.npy` (`<f8`, C order, atomically), converting it block by block: the matrix is never
/// gathered in row-major order in memory. Errors if a column's length is not `rows`.
pub fn write_npy_columns(path: &Path, rows: usize, columns: &[&[f64]]) -> Result<(), IoError> {
    check_columns(path, rows, columns)?;
    let preamble = f64_preamble(path, &[rows, columns.len()])?;
    write_atomic(path, |w| {
        w.write_all(&preamble)?;
        write_columns_c_order(w, rows, columns, None)
    })
}

/// Appends the `.npy` bytes of an i64 array (`<i8`) of the given shape to `out`.
pub(crate) fn push_i64(out: &mut Vec<u8>, path: &Path, shape: &[usize], data: &[i64]) -> Result<(), IoError> {
    check_len(path, shape, data.len())?;
    out.reserve(128 + 8 * data.len());
    push_preamble(out, path, "<i8", shape)?;
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(())
}

/// Writes an `i64` array (`<i8`, e.g. labels) of the given shape (atomically).
pub fn write_npy_i64(path: &Path, shape: &[usize], data: &[i64]) -> Result<(), IoError> {
    let mut bytes = Vec::new();
    push_i64(&mut bytes, path, shape, data)?;
    write_bytes_atomic(path, &bytes)
}

/// Reads an `.npy` file, converting its values to f64 in C order.
///
/// Accepted dtypes: floats `f4 f8`, signed `i1 i2 i4 i8`, unsigned `u1 u2 u4 u8`, booleans `b1`,
/// little or big endian (`<`, `>`, `|`, `=`). Integers above 2^53 in magnitude are rounded.
/// Fortran-order arrays are transposed into C order.
pub fn read_npy(path: &Path) -> Result<NpyArray, IoError> {
    let bytes = read_bytes(path)?;
    decode(path, &bytes)
}

/// Parses the bytes of an `.npy` file as [`read_npy`] reads a file; `path` is only used in error
/// messages (for fuzzing and for data that is not in a file).
pub fn decode_npy(path: &Path, bytes: &[u8]) -> Result<NpyArray, IoError> {
    decode(path, bytes)
}

/// What the preamble of an `.npy` says: shape, dtype, order, and where the values start.
pub(crate) struct Preamble {
    pub(crate) shape: Vec<usize>,
    dtype: Dtype,
    descr: String,
    pub(crate) fortran_order: bool,
    /// Offset of the first value byte.
    pub(crate) data_start: usize,
    /// Number of value bytes the shape and dtype need.
    pub(crate) data_len: usize,
}

impl Preamble {
    /// Little-endian float64 (`<f8`), the layout modlat writes.
    pub(crate) fn is_le_f64(&self) -> bool {
        matches!(self.dtype, Dtype { kind: Kind::Float, size: 8, big_endian: false })
    }
}

/// How many bytes of an `.npy` the preamble takes, from its first 12 bytes (or fewer: then
/// `None`, the file is too short). Used by readers that fetch the preamble before the values.
pub(crate) fn preamble_len(bytes: &[u8]) -> Option<usize> {
    let len_size = match bytes.get(6)? {
        1 => 2,
        _ => 4,
    };
    let len_bytes = bytes.get(8..8 + len_size)?;
    let header_len = len_bytes.iter().rev().fold(0usize, |acc, &b| (acc << 8) | usize::from(b));
    (8 + len_size).checked_add(header_len)
}

/// Parses the preamble (magic, version, header dictionary) of `.npy` bytes; `bytes` may hold
/// just the preamble. `path` is used in error messages.
pub(crate) fn parse_preamble(path: &Path, bytes: &[u8]) -> Result<Preamble, IoError> {
    let bad = |reason: String| IoError::format(path, reason);
    if bytes.len() < MAGIC.len() + 2 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("not a NumPy .npy file (bad magic, expected \\x93NUMPY)".into()));
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (len_size, utf8) = match major {
        1 => (2, false),
        2 => (4, false),
        3 => (4, true),
        _ => return Err(bad(format!("unsupported npy format version {major}.{minor}"))),
    };
    let len_bytes = bytes.get(8..8 + len_size).ok_or_else(|| bad("npy header is truncated".into()))?;
    let header_len = len_bytes.iter().rev().fold(0usize, |acc, &b| (acc << 8) | usize::from(b));
    let start = 8 + len_size;
    let header_bytes = start
        .checked_add(header_len)
        .and_then(|end| bytes.get(start..end))
        .ok_or_else(|| bad(format!("npy header declares {header_len} bytes, but the file is shorter")))?;
    let header_text = if utf8 {
        String::from_utf8(header_bytes.to_vec()).map_err(|_| bad("npy 3.0 header is not valid UTF-8".into()))?
    } else {
        header_bytes.iter().map(|&b| char::from(b)).collect()
    };
    let header = parse_header(&header_text).map_err(|e| bad(format!("bad npy header: {e}")))?;
    let dtype = Dtype::parse(&header.descr).map_err(bad)?;
    let count = element_count(&header.shape)
        .ok_or_else(|| bad(format!("npy shape {:?} overflows the number of elements", header.shape)))?;
    let data_len = count.checked_mul(dtype.size).ok_or_else(|| bad("npy data size overflows".into()))?;
    Ok(Preamble {
        shape: header.shape,
        dtype,
        descr: header.descr,
        fortran_order: header.fortran_order,
        data_start: start + header_len,
        data_len,
    })
}

/// The error for value bytes whose length does not match the preamble.
pub(crate) fn data_len_error(path: &Path, preamble: &Preamble, len: usize) -> IoError {
    IoError::format(
        path,
        format!(
            "npy data has {len} bytes, but shape {:?} of {} needs {}{}",
            preamble.shape,
            preamble.descr,
            preamble.data_len,
            if len < preamble.data_len { " (truncated file)" } else { "" }
        ),
    )
}

/// Little-endian float64 values of `bytes` (a multiple of 8 long) into `out` (`bytes.len() / 8` long).
pub(crate) fn le_f64_into(bytes: &[u8], out: &mut [f64]) {
    for (o, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
        *o = f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
    }
}

/// Parses `.npy` bytes; `path` is used in error messages.
pub(crate) fn decode(path: &Path, bytes: &[u8]) -> Result<NpyArray, IoError> {
    let preamble = parse_preamble(path, bytes)?;
    let data = &bytes[preamble.data_start..];
    if data.len() != preamble.data_len {
        return Err(data_len_error(path, &preamble, data.len()));
    }
    let values: Vec<f64> = if preamble.is_le_f64() {
        // Fast path for the common little-endian f64.
        let mut values = vec![0.0; data.len() / 8];
        le_f64_into(data, &mut values);
        values
    } else {
        let dtype = preamble.dtype;
        data.chunks_exact(dtype.size).map(|c| dtype.value(c)).collect()
    };
    let values = if preamble.fortran_order { fortran_to_c(&preamble.shape, &values) } else { values };
    Ok(NpyArray { shape: preamble.shape, data: values })
}

/// Reorders column-major values into row-major order.
fn fortran_to_c(shape: &[usize], values: &[f64]) -> Vec<f64> {
    if shape.len() < 2 {
        return values.to_vec();
    }
    // Fortran strides: axis 0 fastest.
    let mut strides = vec![1usize; shape.len()];
    for k in 1..shape.len() {
        strides[k] = strides[k - 1] * shape[k - 1];
    }
    let mut index = vec![0usize; shape.len()];
    let mut out = Vec::with_capacity(values.len());
    for _ in 0..values.len() {
        let offset: usize = index.iter().zip(&strides).map(|(i, s)| i * s).sum();
        out.push(values.get(offset).copied().unwrap_or(f64::NAN));
        // Increment the C-order multi-index (last axis fastest).
        for k in (0..shape.len()).rev() {
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Float,
    Signed,
    Unsigned,
    Bool,
}

#[derive(Debug, Clone, Copy)]
struct Dtype {
    kind: Kind,
    size: usize,
    big_endian: bool,
}

impl Dtype {
    fn parse(descr: &str) -> Result<Self, String> {
        let unsupported = || format!("unsupported npy dtype {descr:?} (supported: f4 f8 i1-i8 u1-u8 b1)");
        let mut chars = descr.chars();
        let order = chars.next().ok_or_else(unsupported)?;
        let big_endian = match order {
            '<' | '|' | '=' => false,
            '>' => true,
            _ => return Err(unsupported()),
        };
        let kind = match chars.next() {
            Some('f') => Kind::Float,
            Some('i') => Kind::Signed,
            Some('u') => Kind::Unsigned,
            Some('b') => Kind::Bool,
            Some('O') => return Err("npy object arrays (pickled Python objects) are not supported".into()),
            _ => return Err(unsupported()),
        };
        let size: usize = chars.as_str().parse().map_err(|_| unsupported())?;
        let ok = match kind {
            Kind::Float => matches!(size, 4 | 8),
            Kind::Signed | Kind::Unsigned => matches!(size, 1 | 2 | 4 | 8),
            Kind::Bool => size == 1,
        };
        if !ok {
            return Err(unsupported());
        }
        Ok(Self { kind, size, big_endian })
    }

    /// Converts one element (exactly `size` bytes) to f64.
    fn value(&self, bytes: &[u8]) -> f64 {
        let mut b = [0u8; 8];
        let n = self.size.min(8).min(bytes.len());
        b[..n].copy_from_slice(&bytes[..n]);
        if self.big_endian {
            b[..n].reverse();
        }
        match (self.kind, self.size) {
            (Kind::Float, 4) => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            (Kind::Float, _) => f64::from_le_bytes(b),
            (Kind::Bool, _) => f64::from(u8::from(b[0] != 0)),
            (Kind::Unsigned, _) => u64::from_le_bytes(b) as f64,
            (Kind::Signed, size) => {
                // Sign-extend from `size` bytes.
                let shift = 64 - 8 * size as u32;
                ((i64::from_le_bytes(b) << shift) >> shift) as f64
            }
        }
    }
}

#[derive(Debug)]
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

/// Parses the Python dict literal of an npy header.
fn parse_header(text: &str) -> Result<Header, String> {
    let mut p = DictParser { s: text.as_bytes(), i: 0 };
    p.skip_ws();
    p.expect(b'{')?;
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        p.skip_ws();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.skip_ws();
        p.expect(b':')?;
        p.skip_ws();
        match key.as_str() {
            "descr" => {
                if p.peek() == Some(b'[') {
                    return Err("structured dtypes are not supported".into());
                }
                descr = Some(p.string()?);
            }
            "fortran_order" => fortran = Some(p.boolean()?),
            "shape" => shape = Some(p.tuple()?),
            other => return Err(format!("unexpected key {other:?}")),
        }
        p.skip_ws();
        if !p.eat(b',') {
            p.skip_ws();
            p.expect(b'}')?;
            break;
        }
    }
    Ok(Header {
        descr: descr.ok_or("missing 'descr'")?,
        fortran_order: fortran.ok_or("missing 'fortran_order'")?,
        shape: shape.ok_or("missing 'shape'")?,
    })
}

struct DictParser<'a> {
    s: &'a [u8],
    i: usize,
}

impl DictParser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn skip_ws(&mut self) {
        while self.peek().is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, c: u8) -> Result<(), String> {
        if self.eat(c) { Ok(()) } else { Err(format!("expected '{}' at byte {}", char::from(c), self.i)) }
    }
    fn string(&mut self) -> Result<String, String> {
        let quote = match self.peek() {
            Some(q @ (b'\'' | b'"')) => q,
            _ => return Err(format!("expected a quoted string at byte {}", self.i)),
        };
        self.i += 1;
        let start = self.i;
        while let Some(c) = self.peek() {
            if c == quote {
                let s = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                self.i += 1;
                return Ok(s);
            }
            self.i += 1;
        }
        Err("unterminated string".into())
    }
    fn boolean(&mut self) -> Result<bool, String> {
        let rest = &self.s[self.i..];
        if rest.starts_with(b"True") {
            self.i += 4;
            Ok(true)
        } else if rest.starts_with(b"False") {
            self.i += 5;
            Ok(false)
        } else {
            Err(format!("expected True or False at byte {}", self.i))
        }
    }
    fn tuple(&mut self) -> Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        loop {
            self.skip_ws();
            if self.eat(b')') {
                return Ok(dims);
            }
            let start = self.i;
            while self.peek().is_some_and(|c| c.is_ascii_digit()) {
                self.i += 1;
            }
            let digits = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
            let d = digits.parse::<usize>().map_err(|_| format!("expected a dimension at byte {start}"))?;
            // Python 2 era headers wrote longs as `3L`.
            self.eat(b'L');
            dims.push(d);
            self.skip_ws();
            if !self.eat(b',') {
                self.skip_ws();
                self.expect(b')')?;
                return Ok(dims);
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn header_is_padded_to_64_and_matches_numpy_text() {
        let a = NpyArray::matrix(2, 3, vec![0.0; 6]).unwrap();
        let bytes = encode_f64(Path::new("a.npy"), &a).unwrap();
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let text = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(text.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(text.ends_with('\n'));
        assert_eq!(bytes.len(), 10 + header_len + 48);
    }

    #[test]
    fn one_d_shape_has_trailing_comma() {
        assert!(header_dict("<f8", &[5]).contains("(5,)"));
        assert!(header_dict("<f8", &[]).contains("()"));
    }

    #[test]
    fn parse_header_variants() {
        let h = parse_header("{\"descr\": \">i4\", \"shape\": (3L, 4), \"fortran_order\": True}").unwrap();
        assert_eq!(h.shape, vec![3, 4]);
        assert!(h.fortran_order);
        assert_eq!(h.descr, ">i4");
        assert!(parse_header("{'descr': '<f8', 'shape': (3,)}").is_err());
        assert!(parse_header("{'descr': [('a', '<f8')], 'fortran_order': False, 'shape': (3,)}").is_err());
    }

    #[test]
    fn fortran_order_is_transposed() {
        // 2 x 3 matrix [[1, 2, 3], [4, 5, 6]] stored column-major.
        let c = fortran_to_c(&[2, 3], &[1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert_eq!(c, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // 2 x 2 x 2: element (i, j, k) = 100 i + 10 j + k.
        let mut f = vec![0.0; 8];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..2 {
                    f[i + 2 * j + 4 * k] = (100 * i + 10 * j + k) as f64;
                }
            }
        }
        let c = fortran_to_c(&[2, 2, 2], &f);
        assert_eq!(c, vec![0.0, 1.0, 10.0, 11.0, 100.0, 101.0, 110.0, 111.0]);
    }

    #[test]
    fn dtype_values() {
        let d = Dtype::parse("<i2").unwrap();
        assert_eq!(d.value(&(-3i16).to_le_bytes()), -3.0);
        let d = Dtype::parse(">f8").unwrap();
        assert_eq!(d.value(&1.5f64.to_be_bytes()), 1.5);
        let d = Dtype::parse(">i4").unwrap();
        assert_eq!(d.value(&(-70000i32).to_be_bytes()), -70000.0);
        let d = Dtype::parse("|b1").unwrap();
        assert_eq!(d.value(&[7]), 1.0);
        assert!(Dtype::parse("<c16").is_err());
        assert!(Dtype::parse("|O").is_err());
        assert!(Dtype::parse("<f2").is_err());
    }

    #[test]
    fn matrix_rejects_wrong_length() {
        assert!(matches!(NpyArray::matrix(2, 2, vec![1.0; 3]), Err(IoError::Shape { expected: 4, len: 3, .. })));
        let a = NpyArray::matrix(2, 3, (0..6).map(f64::from).collect()).unwrap();
        assert_eq!((a.rows(), a.cols(), a.get(1, 2), a.get(2, 0)), (2, 3, Some(5.0), None));
    }
}
