//! NumPy `.npz` archives: a ZIP file of `<name>.npy` entries. Own ZIP container writer/reader
//! and CRC-32; entries are written stored (as `numpy.savez` does) and read stored or deflated
//! (`numpy.savez_compressed`), the latter inflated by `flate2` (pure-Rust `miniz_oxide`).

use std::borrow::Cow;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use crate::IoError;
use crate::fsutil::{read_bytes, write_atomic};
use crate::npy::{
    BLOCK_BYTES, NpyArray, check_columns, data_len_error, decode, f64_preamble, le_f64_into, parse_preamble,
    preamble_len, push_f64_preamble, push_i64_preamble, write_columns_c_order,
};

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), as used by ZIP; `crc32fast` (PCLMULQDQ
/// folding where the CPU has it, chosen at run time; slicing-by-16 tables otherwise).
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// Bytewise reference CRC-32, written from the definition, for testing [`crc32`].
#[cfg(test)]
fn crc32_bytewise(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { 0xEDB8_8320 ^ (crc >> 1) } else { crc >> 1 };
        }
    }
    !crc
}

const LOCAL_SIG: u32 = 0x0403_4b50;
const CENTRAL_SIG: u32 = 0x0201_4b50;
const EOCD_SIG: u32 = 0x0605_4b50;
const ZIP64_EOCD_SIG: u32 = 0x0606_4b50;
const ZIP64_LOCATOR_SIG: u32 = 0x0706_4b50;
/// DOS date 1980-01-01, time 00:00 — fixed so the same arrays give the same bytes.
const DOS_DATE: u16 = (1 << 5) | 1;

fn put16(out: &mut Vec<u8>, v: u16) {
    out.extend_from_slice(&v.to_le_bytes());
}
fn put32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// One array of an `.npz` to write: float64 (`<f8`) or int64 (`<i8`, e.g. indices, labels).
#[derive(Debug, Clone, Copy)]
pub enum NpzArray<'a> {
    /// A float64 array.
    F64(&'a NpyArray),
    /// An int64 array of the given shape, C order.
    I64 {
        /// Extent of each axis.
        shape: &'a [usize],
        /// The values, C order.
        data: &'a [i64],
    },
    /// A `rows × columns.len()` float64 matrix given by its columns (e.g. of a column-major
    /// matrix), written in C order block by block without gathering it first.
    Columns {
        /// Number of rows; every column has this many values.
        rows: usize,
        /// The columns.
        columns: &'a [&'a [f64]],
    },
}

impl<'a> From<&'a NpyArray> for NpzArray<'a> {
    fn from(array: &'a NpyArray) -> Self {
        Self::F64(array)
    }
}

/// Writes `arrays` as an `.npz` (each as `<name>.npy`, `<f8`, stored) that `numpy.load` reads.
///
/// Errors: an empty or duplicate name, an array whose shape does not match its data, an archive
/// beyond the 4 GiB classic ZIP limit, or a failed (atomic) write.
pub fn write_npz(path: &Path, arrays: &[(&str, &NpyArray)]) -> Result<(), IoError> {
    let arrays: Vec<(&str, NpzArray<'_>)> = arrays.iter().map(|&(name, a)| (name, NpzArray::F64(a))).collect();
    write_npz_arrays(path, &arrays)
}

/// One entry, checked and ready to stream: its file name, its `.npy` preamble and its size.
struct Prepared<'a> {
    file_name: String,
    preamble: Vec<u8>,
    array: NpzArray<'a>,
    size: u32,
}

/// Writes the value bytes of `array` (after its preamble) to `w`, hashing them into `hash`.
fn write_values(w: &mut impl Write, array: &NpzArray<'_>, hash: &mut crc32fast::Hasher) -> std::io::Result<()> {
    let mut chunk = |w: &mut dyn Write, bytes: &[u8]| {
        hash.update(bytes);
        w.write_all(bytes)
    };
    let mut buf = Vec::with_capacity(BLOCK_BYTES);
    match *array {
        NpzArray::F64(a) => {
            for block in a.data.chunks(BLOCK_BYTES / 8) {
                buf.clear();
                block.iter().for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
                chunk(w, &buf)?;
            }
        }
        NpzArray::I64 { data, .. } => {
            for block in data.chunks(BLOCK_BYTES / 8) {
                buf.clear();
                block.iter().for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
                chunk(w, &buf)?;
            }
        }
        NpzArray::Columns { rows, columns } => write_columns_c_order(w, rows, columns, Some(hash))?,
    }
    Ok(())
}

/// [`write_npz`] for arrays of either dtype: float64 ones as `<f8`, int64 ones as `<i8`, and
/// float64 matrices given by columns ([`NpzArray::Columns`]). The archive is streamed to the
/// file (values converted block by block; each entry's CRC-32 is patched into its local header
/// once its values are written), so no copy of the arrays is held in memory.
pub fn write_npz_arrays(path: &Path, arrays: &[(&str, NpzArray<'_>)]) -> Result<(), IoError> {
    let mut names: Vec<&str> = Vec::with_capacity(arrays.len());
    for (name, _) in arrays {
        if name.is_empty() || name.contains('\0') {
            return Err(IoError::mismatch(path, format!("invalid npz array name {name:?}")));
        }
        if names.contains(name) {
            return Err(IoError::mismatch(path, format!("npz array name {name:?} is used twice")));
        }
        names.push(name);
    }
    if arrays.len() > usize::from(u16::MAX) {
        return Err(IoError::mismatch(path, "too many arrays for one npz file"));
    }
    let too_big = || IoError::mismatch(path, "npz archive would exceed 4 GiB (ZIP64 is not written)");
    // Check every array and lay out the archive before the file is created.
    let mut prepared = Vec::with_capacity(arrays.len());
    let mut end: u64 = 0;
    for (name, array) in arrays {
        let file_name = format!("{name}.npy");
        u16::try_from(file_name.len()).map_err(|_| too_big())?;
        let (preamble, count) = match *array {
            NpzArray::F64(a) => {
                let mut p = Vec::new();
                push_f64_preamble(&mut p, path, &a.shape, a.data.len())?;
                (p, a.data.len())
            }
            NpzArray::I64 { shape, data } => {
                let mut p = Vec::new();
                push_i64_preamble(&mut p, path, shape, data.len())?;
                (p, data.len())
            }
            NpzArray::Columns { rows, columns } => {
                check_columns(path, rows, columns)?;
                (f64_preamble(path, &[rows, columns.len()])?, rows.checked_mul(columns.len()).ok_or_else(too_big)?)
            }
        };
        let size = (count as u64).checked_mul(8).and_then(|b| b.checked_add(preamble.len() as u64));
        let size = size.and_then(|s| u32::try_from(s).ok()).ok_or_else(too_big)?;
        end += 30 + file_name.len() as u64 + u64::from(size) + 46 + file_name.len() as u64;
        prepared.push(Prepared { file_name, preamble, array: *array, size });
    }
    if end + 22 > u64::from(u32::MAX) {
        return Err(too_big());
    }
    write_atomic(path, |w| {
        let mut central = Vec::new();
        let mut offset: u32 = 0;
        for entry in &prepared {
            let name_len = entry.file_name.len() as u16;
            let mut header = Vec::with_capacity(30 + entry.file_name.len());
            put32(&mut header, LOCAL_SIG);
            put16(&mut header, 20); // version needed
            put16(&mut header, 0); // flags
            put16(&mut header, 0); // method: stored
            put16(&mut header, 0); // time
            put16(&mut header, DOS_DATE);
            put32(&mut header, 0); // crc, patched below
            put32(&mut header, entry.size); // compressed size
            put32(&mut header, entry.size); // uncompressed size
            put16(&mut header, name_len);
            put16(&mut header, 0); // extra length
            header.extend_from_slice(entry.file_name.as_bytes());
            w.write_all(&header)?;
            let mut hash = crc32fast::Hasher::new();
            hash.update(&entry.preamble);
            w.write_all(&entry.preamble)?;
            write_values(w, &entry.array, &mut hash)?;
            let crc = hash.finalize();
            let next = offset + header.len() as u32 + entry.size;
            w.seek(SeekFrom::Start(u64::from(offset) + 14))?;
            w.write_all(&crc.to_le_bytes())?;
            w.seek(SeekFrom::Start(u64::from(next)))?;
            // Central directory entry.
            put32(&mut central, CENTRAL_SIG);
            put16(&mut central, 20); // version made by
            put16(&mut central, 20); // version needed
            put16(&mut central, 0);
            put16(&mut central, 0);
            put16(&mut central, 0);
            put16(&mut central, DOS_DATE);
            put32(&mut central, crc);
            put32(&mut central, entry.size);
            put32(&mut central, entry.size);
            put16(&mut central, name_len);
            put16(&mut central, 0); // extra
            put16(&mut central, 0); // comment
            put16(&mut central, 0); // disk
            put16(&mut central, 0); // internal attributes
            put32(&mut central, 0o600 << 16); // external attributes: rw-------
            put32(&mut central, offset);
            central.extend_from_slice(entry.file_name.as_bytes());
            offset = next;
        }
        let mut tail = central;
        let cd_size = tail.len() as u32;
        let n = prepared.len() as u16;
        put32(&mut tail, EOCD_SIG);
        put16(&mut tail, 0);
        put16(&mut tail, 0);
        put16(&mut tail, n);
        put16(&mut tail, n);
        put32(&mut tail, cd_size);
        put32(&mut tail, offset);
        put16(&mut tail, 0);
        w.write_all(&tail)
    })
}

/// Little-endian field reader over a byte slice that reports truncation instead of panicking.
struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8).map(|b| u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }
}

/// One central-directory entry.
#[derive(Debug, Clone)]
struct Entry {
    name: String,
    flags: u16,
    method: u16,
    crc: u32,
    compressed: u64,
    uncompressed: u64,
    local_offset: u64,
}

/// Reads every array of an `.npz` file, in archive order, names without the `.npy` suffix.
///
/// Stored entries (`numpy.savez`) and deflated ones (`numpy.savez_compressed`) are read; the
/// CRC-32 and the uncompressed size of every entry are checked. ZIP64 records are understood.
pub fn read_npz(path: &Path) -> Result<Vec<(String, NpyArray)>, IoError> {
    let bytes = read_bytes(path)?;
    decode_npz(path, &bytes)
}

/// Parses the bytes of an `.npz` archive as [`read_npz`] reads a file; `path` is only used in
/// error messages (for fuzzing and for data that is not in a file).
pub fn decode_npz(path: &Path, bytes: &[u8]) -> Result<Vec<(String, NpyArray)>, IoError> {
    let entries = central_directory(path, bytes)?;
    let mut arrays = Vec::with_capacity(entries.len());
    for entry in entries {
        let data = entry_data(path, bytes, &entry)?;
        let name = entry.name.strip_suffix(".npy").unwrap_or(&entry.name).to_string();
        let entry_path = path.join(&entry.name);
        let array = decode(&entry_path, &data)?;
        arrays.push((name, array));
    }
    Ok(arrays)
}

/// Receives one array of an `.npz`, a block of rows at a time (see [`read_npz_streamed`]).
pub trait RowSink {
    /// Called once with the array's shape before any values, after the shape was checked
    /// against the size of the entry; an `Err` (the reason) aborts the read.
    fn start(&mut self, shape: &[usize]) -> Result<(), String>;
    /// The values of rows `first..first + values.len() / cols` in C order, `cols` being the
    /// product of the axes after the first. Blocks arrive in order and cover every row once.
    fn rows(&mut self, first: usize, values: &[f64]);
}

/// Reads an `.npz` file as [`read_npz`] does, except that the array `name` is not returned but
/// handed to `sink` block by block as it is read: a stored little-endian float64 array in C
/// order (what modlat and `numpy.savez` write) is never held whole in memory, neither as bytes
/// nor as a second copy of its values; any other (deflated, other dtype, Fortran order) is
/// decoded whole and handed over as one block. Returns the other arrays.
///
/// Every check of [`read_npz`] is made, but the CRC-32 of the streamed array can only be
/// checked after its last block: when this returns an error, `sink` may have received values
/// of a corrupt file and its contents must be discarded. Errors if there is no array `name`.
pub fn read_npz_streamed(path: &Path, name: &str, sink: &mut dyn RowSink) -> Result<Vec<(String, NpyArray)>, IoError> {
    let open = |source| IoError::Open { path: path.to_path_buf(), source };
    let mut file = File::open(path).map_err(open)?;
    let len = file.metadata().map_err(open)?.len();
    let read_at = |file: &mut File, at: u64, n: u64| -> Result<Vec<u8>, IoError> {
        let n = usize::try_from(n).map_err(|_| IoError::format(path, "npz entry too large"))?;
        let mut buf = vec![0u8; n];
        file.seek(SeekFrom::Start(at)).and_then(|_| file.read_exact(&mut buf)).map_err(open)?;
        Ok(buf)
    };
    check_magic(path, &read_at(&mut file, 0, len.min(4))?)?;
    // The end-of-central-directory record lies in the last 22 bytes plus a comment (< 64 KiB).
    let mut base = len.saturating_sub(22 + u64::from(u16::MAX) + 20 + 56 + 4096);
    let entries = loop {
        let tail = read_at(&mut file, base, len - base)?;
        match directory_in(path, &tail, base)? {
            Ok(entries) => break entries,
            Err(at) if at < base => base = at,
            Err(_) => return Err(IoError::format(path, "not a valid npz (ZIP) file: bad central directory")),
        }
    };
    let mut arrays = Vec::with_capacity(entries.len());
    let mut found = false;
    for entry in entries {
        let bad = |reason: String| IoError::format(path, format!("npz entry {:?}: {reason}", entry.name));
        let short = || bad("data truncated".into());
        let array_name = entry.name.strip_suffix(".npy").unwrap_or(&entry.name).to_string();
        let entry_path = path.join(&entry.name);
        // The local header, then the entry's (compressed) bytes, which must lie inside the file.
        let header = read_at(&mut file, entry.local_offset, 30.min(len.saturating_sub(entry.local_offset)))?;
        if header.len() < 30 || !header.starts_with(&LOCAL_SIG.to_le_bytes()) {
            return Err(bad("bad or truncated local file header".into()));
        }
        let skip = 30
            + u64::from(u16::from_le_bytes([header[26], header[27]]))
            + u64::from(u16::from_le_bytes([header[28], header[29]]));
        let data_at = entry.local_offset + skip;
        if data_at.checked_add(entry.compressed).is_none_or(|end| end > len) {
            return Err(short());
        }
        let streams = array_name == name && entry.method == STORED && entry.flags & 1 == 0;
        if array_name == name {
            found = true;
        }
        if !streams {
            // Whole entry: the local header (name and extra included) and its data, checked as
            // `read_npz` checks it.
            let bytes = read_at(&mut file, entry.local_offset, skip + entry.compressed)?;
            let local = Entry { local_offset: 0, ..entry.clone() };
            let data = entry_data(path, &bytes, &local)?.into_owned();
            let array = decode(&entry_path, &data)?;
            if array_name == name {
                sink.start(&array.shape).map_err(bad)?;
                sink.rows(0, &array.data);
            } else {
                arrays.push((array_name, array));
            }
            continue;
        }
        if entry.compressed != entry.uncompressed {
            return Err(bad("stored entry has different compressed and uncompressed sizes".into()));
        }
        let size = entry.compressed;
        // The `.npy` preamble: its length is in the first 12 bytes.
        let head = read_at(&mut file, data_at, size.min(12))?;
        let pre_len = preamble_len(&head).map_or(head.len() as u64, |l| l as u64).min(size);
        let pre = read_at(&mut file, data_at, pre_len)?;
        let preamble = parse_preamble(&entry_path, &pre)?;
        let values_len = size - pre_len;
        if values_len != preamble.data_len as u64 {
            return Err(data_len_error(&entry_path, &preamble, values_len as usize));
        }
        if !preamble.is_le_f64() || preamble.fortran_order {
            let bytes = read_at(&mut file, entry.local_offset, skip + size)?;
            let local = Entry { local_offset: 0, ..entry.clone() };
            let array = decode(&entry_path, &entry_data(path, &bytes, &local)?)?;
            sink.start(&array.shape).map_err(bad)?;
            sink.rows(0, &array.data);
            continue;
        }
        sink.start(&preamble.shape).map_err(bad)?;
        let cols: usize = preamble.shape.iter().skip(1).product();
        let mut hash = crc32fast::Hasher::new();
        hash.update(&pre);
        if cols > 0 && values_len > 0 {
            let row_bytes = 8 * cols;
            let block_rows = (BLOCK_BYTES / row_bytes).max(1);
            let rows = preamble.data_len / row_bytes;
            let mut bytes = vec![0u8; block_rows.min(rows) * row_bytes];
            let mut values = vec![0.0; block_rows.min(rows) * cols];
            let mut first = 0;
            file.seek(SeekFrom::Start(data_at + pre_len)).map_err(open)?;
            while first < rows {
                let n = block_rows.min(rows - first);
                let chunk = &mut bytes[..n * row_bytes];
                file.read_exact(chunk).map_err(open)?;
                hash.update(chunk);
                le_f64_into(chunk, &mut values[..n * cols]);
                sink.rows(first, &values[..n * cols]);
                first += n;
            }
        }
        let crc = hash.finalize();
        if crc != entry.crc {
            return Err(bad(format!("CRC-32 mismatch: stored {:08x}, computed {crc:08x} (corrupt file)", entry.crc)));
        }
    }
    if !found {
        return Err(IoError::format(path, format!("no array `{name}` in the npz archive")));
    }
    Ok(arrays)
}

fn central_directory(path: &Path, bytes: &[u8]) -> Result<Vec<Entry>, IoError> {
    check_magic(path, bytes)?;
    match directory_in(path, bytes, 0)? {
        Ok(entries) => Ok(entries),
        Err(_) => Err(IoError::format(path, "not a valid npz (ZIP) file: bad central directory offset")),
    }
}

/// Errors unless `bytes` starts like a ZIP file (a local header or an empty archive).
fn check_magic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    if !bytes.starts_with(&LOCAL_SIG.to_le_bytes()) && !bytes.starts_with(&EOCD_SIG.to_le_bytes()) {
        return Err(IoError::format(path, "not a valid npz (ZIP) file: bad magic, expected PK\\x03\\x04"));
    }
    Ok(())
}

/// The central directory from `bytes`, the end of the file from offset `base` on; `Ok(Err(at))`
/// when the directory starts at `at < base` (read more of the file and try again).
fn directory_in(path: &Path, bytes: &[u8], base: u64) -> Result<Result<Vec<Entry>, u64>, IoError> {
    let bad = |reason: &str| IoError::format(path, format!("not a valid npz (ZIP) file: {reason}"));
    let rel = |at: u64| -> Result<Result<usize, u64>, IoError> {
        match at.checked_sub(base) {
            None => Ok(Err(at)),
            Some(r) => Ok(Ok(usize::try_from(r).map_err(|_| bad("offset too large"))?)),
        }
    };
    // The end-of-central-directory record is the last 22 bytes plus an optional comment (< 64 KiB).
    let min = bytes.len().saturating_sub(22 + usize::from(u16::MAX));
    let eocd = (min..=bytes.len().saturating_sub(22))
        .rev()
        .find(|&i| bytes[i..].starts_with(&EOCD_SIG.to_le_bytes()))
        .ok_or_else(|| bad("no end-of-central-directory record (truncated file?)"))?;
    let mut f = Fields { bytes, at: eocd + 4 };
    let truncated = || bad("truncated end-of-central-directory record");
    let _disk = f.u16().ok_or_else(truncated)?;
    let _cd_disk = f.u16().ok_or_else(truncated)?;
    let _n_disk = f.u16().ok_or_else(truncated)?;
    let mut n_entries = u64::from(f.u16().ok_or_else(truncated)?);
    let _cd_size = f.u32().ok_or_else(truncated)?;
    let mut cd_offset = u64::from(f.u32().ok_or_else(truncated)?);
    if n_entries == 0xFFFF || cd_offset == 0xFFFF_FFFF {
        // ZIP64: the locator sits just before the classic record.
        let mut loc = Fields { bytes, at: eocd.checked_sub(20).ok_or_else(|| bad("missing ZIP64 locator"))? };
        if loc.u32() != Some(ZIP64_LOCATOR_SIG) {
            return Err(bad("missing ZIP64 end-of-central-directory locator"));
        }
        let _disk = loc.u32();
        let record = loc.u64().ok_or_else(|| bad("truncated ZIP64 locator"))?;
        let at = match rel(record)? {
            Ok(at) => at,
            Err(at) => return Ok(Err(at)),
        };
        let mut z = Fields { bytes, at };
        if z.u32() != Some(ZIP64_EOCD_SIG) {
            return Err(bad("bad ZIP64 end-of-central-directory record"));
        }
        let t = || bad("truncated ZIP64 end-of-central-directory record");
        z.take(8 + 2 + 2 + 4 + 4 + 8).ok_or_else(t)?; // size, versions, disks, entries on disk
        n_entries = z.u64().ok_or_else(t)?;
        let _size = z.u64().ok_or_else(t)?;
        cd_offset = z.u64().ok_or_else(t)?;
    }
    let at = match rel(cd_offset)? {
        Ok(at) => at,
        Err(at) => return Ok(Err(at)),
    };
    let mut f = Fields { bytes, at };
    let mut entries = Vec::new();
    for k in 0..n_entries {
        let t = || bad(&format!("truncated central directory entry {k}"));
        if f.u32() != Some(CENTRAL_SIG) {
            return Err(bad(&format!("bad signature of central directory entry {k}")));
        }
        f.take(4).ok_or_else(t)?; // versions
        let flags = f.u16().ok_or_else(t)?;
        let method = f.u16().ok_or_else(t)?;
        f.take(4).ok_or_else(t)?; // time, date
        let crc = f.u32().ok_or_else(t)?;
        let mut compressed = u64::from(f.u32().ok_or_else(t)?);
        let mut uncompressed = u64::from(f.u32().ok_or_else(t)?);
        let name_len = usize::from(f.u16().ok_or_else(t)?);
        let extra_len = usize::from(f.u16().ok_or_else(t)?);
        let comment_len = usize::from(f.u16().ok_or_else(t)?);
        f.take(2 + 2 + 4).ok_or_else(t)?; // disk, internal, external attributes
        let mut local_offset = u64::from(f.u32().ok_or_else(t)?);
        let name = String::from_utf8_lossy(f.take(name_len).ok_or_else(t)?).into_owned();
        let extra = f.take(extra_len).ok_or_else(t)?;
        f.take(comment_len).ok_or_else(t)?;
        // ZIP64 extended information (id 1): only the fields that are 0xFFFFFFFF, in this order.
        let mut e = Fields { bytes: extra, at: 0 };
        while let (Some(id), Some(size)) = (e.u16(), e.u16()) {
            let Some(body) = e.take(usize::from(size)) else { break };
            if id == 1 {
                let mut z = Fields { bytes: body, at: 0 };
                for field in [&mut uncompressed, &mut compressed, &mut local_offset] {
                    if *field == 0xFFFF_FFFF {
                        *field = z.u64().ok_or_else(t)?;
                    }
                }
            }
        }
        entries.push(Entry { name, flags, method, crc, compressed, uncompressed, local_offset });
    }
    Ok(Ok(entries))
}

/// ZIP compression methods: stored and deflated (the only two numpy writes).
const STORED: u16 = 0;
const DEFLATED: u16 = 8;

/// The uncompressed bytes of one entry, CRC-checked.
fn entry_data<'a>(path: &Path, bytes: &'a [u8], entry: &Entry) -> Result<Cow<'a, [u8]>, IoError> {
    let bad = |reason: String| IoError::format(path, format!("npz entry {:?}: {reason}", entry.name));
    if entry.method != STORED && entry.method != DEFLATED {
        return Err(bad(format!(
            "unsupported ZIP compression method {} (numpy writes 0, stored, or 8, deflated)",
            entry.method
        )));
    }
    if entry.flags & 1 != 0 {
        return Err(bad("encrypted ZIP entries are not supported".into()));
    }
    if entry.method == STORED && entry.compressed != entry.uncompressed {
        return Err(bad("stored entry has different compressed and uncompressed sizes".into()));
    }
    let offset = usize::try_from(entry.local_offset).map_err(|_| bad("offset too large".into()))?;
    let mut f = Fields { bytes, at: offset };
    if f.u32() != Some(LOCAL_SIG) {
        return Err(bad("bad local file header signature".into()));
    }
    let t = || bad("truncated local file header".into());
    f.take(22).ok_or_else(t)?;
    let name_len = usize::from(f.u16().ok_or_else(t)?);
    let extra_len = usize::from(f.u16().ok_or_else(t)?);
    f.take(name_len + extra_len).ok_or_else(t)?;
    let size = usize::try_from(entry.compressed).map_err(|_| bad("entry too large".into()))?;
    let raw = f.take(size).ok_or_else(|| bad(format!("data truncated: expected {size} bytes")))?;
    let data = if entry.method == DEFLATED {
        Cow::Owned(inflate(raw, entry.uncompressed).map_err(bad)?)
    } else {
        Cow::Borrowed(raw)
    };
    let crc = crc32(&data);
    if crc != entry.crc {
        return Err(bad(format!("CRC-32 mismatch: stored {:08x}, computed {crc:08x} (corrupt file)", entry.crc)));
    }
    Ok(data)
}

/// Inflates a raw deflate stream that the directory says holds `expected` bytes; more or fewer is
/// an error (reading stops one byte past `expected`, so a lying size cannot exhaust memory).
fn inflate(raw: &[u8], expected: u64) -> Result<Vec<u8>, String> {
    // Preallocate no more than deflate's best ratio (~1032:1) allows for this input.
    let bound = (raw.len() as u64).saturating_mul(1032).saturating_add(64);
    let capacity = usize::try_from(expected.min(bound)).map_err(|_| "entry too large".to_string())?;
    let mut out = Vec::with_capacity(capacity);
    flate2::read::DeflateDecoder::new(raw)
        .take(expected.saturating_add(1))
        .read_to_end(&mut out)
        .map_err(|e| format!("corrupt deflate data: {e}"))?;
    if out.len() as u64 != expected {
        return Err(format!(
            "deflate data holds {}{} bytes, the directory says {expected} (corrupt file)",
            out.len(),
            if out.len() as u64 > expected { " or more" } else { "" }
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"The quick brown fox jumps over the lazy dog"), 0x414F_A339);
    }

    #[test]
    fn sliced_crc_matches_bytewise_for_every_length_and_offset() {
        let data: Vec<u8> = (0u32..300).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        for start in 0..9 {
            for end in start..data.len() {
                assert_eq!(crc32(&data[start..end]), crc32_bytewise(&data[start..end]), "{start}..{end}");
            }
        }
    }
}
