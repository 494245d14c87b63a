//! NumPy `.npz` archives: a ZIP file of `<name>.npy` entries. Own ZIP container writer/reader
//! and CRC-32; entries are written stored (as `numpy.savez` does) and read stored or deflated
//! (`numpy.savez_compressed`), the latter inflated by `flate2` (pure-Rust `miniz_oxide`).

use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

use crate::IoError;
use crate::fsutil::{read_bytes, write_bytes_atomic};
use crate::npy::{NpyArray, decode, push_f64, push_i64};

/// Lookup tables for slicing-by-8 CRC-32: `TABLES[0]` is the classic byte table, `TABLES[k][b]`
/// the CRC of byte `b` followed by `k` zero bytes.
const CRC_TABLES: [[u32; 256]; 8] = {
    let mut tables = [[0u32; 256]; 8];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        tables[0][n] = c;
        n += 1;
    }
    let mut t = 1;
    while t < 8 {
        let mut n = 0;
        while n < 256 {
            let prev = tables[t - 1][n];
            tables[t][n] = (prev >> 8) ^ tables[0][(prev & 0xFF) as usize];
            n += 1;
        }
        t += 1;
    }
    tables
};

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), as used by ZIP; slicing-by-8.
pub fn crc32(bytes: &[u8]) -> u32 {
    let t = &CRC_TABLES;
    let mut crc = 0xFFFF_FFFFu32;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let lo = crc ^ u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let hi = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
        crc = t[7][(lo & 0xFF) as usize]
            ^ t[6][((lo >> 8) & 0xFF) as usize]
            ^ t[5][((lo >> 16) & 0xFF) as usize]
            ^ t[4][(lo >> 24) as usize]
            ^ t[3][(hi & 0xFF) as usize]
            ^ t[2][((hi >> 8) & 0xFF) as usize]
            ^ t[1][((hi >> 16) & 0xFF) as usize]
            ^ t[0][(hi >> 24) as usize];
    }
    for &b in chunks.remainder() {
        crc = t[0][((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}

/// Bytewise reference CRC-32, for testing the sliced version.
#[cfg(test)]
fn crc32_bytewise(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc = CRC_TABLES[0][((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8);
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

/// [`write_npz`] for arrays of either dtype: float64 ones as `<f8`, int64 ones as `<i8`.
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
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, array) in arrays {
        let file_name = format!("{name}.npy");
        let name_len = u16::try_from(file_name.len()).map_err(|_| too_big())?;
        let offset = u32::try_from(out.len()).map_err(|_| too_big())?;
        // Local file header; CRC and sizes are patched in once the data is appended.
        put32(&mut out, LOCAL_SIG);
        put16(&mut out, 20); // version needed
        put16(&mut out, 0); // flags
        put16(&mut out, 0); // method: stored
        put16(&mut out, 0); // time
        put16(&mut out, DOS_DATE);
        let fields = out.len();
        put32(&mut out, 0); // crc
        put32(&mut out, 0); // compressed size
        put32(&mut out, 0); // uncompressed size
        put16(&mut out, name_len);
        put16(&mut out, 0); // extra length
        out.extend_from_slice(file_name.as_bytes());
        let start = out.len();
        match *array {
            NpzArray::F64(a) => push_f64(&mut out, path, a)?,
            NpzArray::I64 { shape, data } => push_i64(&mut out, path, shape, data)?,
        }
        let size = u32::try_from(out.len() - start).map_err(|_| too_big())?;
        let crc = crc32(&out[start..]);
        out[fields..fields + 4].copy_from_slice(&crc.to_le_bytes());
        out[fields + 4..fields + 8].copy_from_slice(&size.to_le_bytes());
        out[fields + 8..fields + 12].copy_from_slice(&size.to_le_bytes());
        // Central directory entry.
        put32(&mut central, CENTRAL_SIG);
        put16(&mut central, 20); // version made by
        put16(&mut central, 20); // version needed
        put16(&mut central, 0);
        put16(&mut central, 0);
        put16(&mut central, 0);
        put16(&mut central, DOS_DATE);
        put32(&mut central, crc);
        put32(&mut central, size);
        put32(&mut central, size);
        put16(&mut central, name_len);
        put16(&mut central, 0); // extra
        put16(&mut central, 0); // comment
        put16(&mut central, 0); // disk
        put16(&mut central, 0); // internal attributes
        put32(&mut central, 0o600 << 16); // external attributes: rw-------
        put32(&mut central, offset);
        central.extend_from_slice(file_name.as_bytes());
    }
    let cd_offset = u32::try_from(out.len()).map_err(|_| too_big())?;
    let cd_size = u32::try_from(central.len()).map_err(|_| too_big())?;
    out.extend_from_slice(&central);
    let n = arrays.len() as u16;
    put32(&mut out, EOCD_SIG);
    put16(&mut out, 0);
    put16(&mut out, 0);
    put16(&mut out, n);
    put16(&mut out, n);
    put32(&mut out, cd_size);
    put32(&mut out, cd_offset);
    put16(&mut out, 0);
    write_bytes_atomic(path, &out)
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
#[derive(Debug)]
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

fn central_directory(path: &Path, bytes: &[u8]) -> Result<Vec<Entry>, IoError> {
    let bad = |reason: &str| IoError::format(path, format!("not a valid npz (ZIP) file: {reason}"));
    if !bytes.starts_with(&LOCAL_SIG.to_le_bytes()) && !bytes.starts_with(&EOCD_SIG.to_le_bytes()) {
        return Err(bad("bad magic, expected PK\\x03\\x04"));
    }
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
        let mut z = Fields { bytes, at: usize::try_from(record).map_err(|_| bad("ZIP64 offset too large"))? };
        if z.u32() != Some(ZIP64_EOCD_SIG) {
            return Err(bad("bad ZIP64 end-of-central-directory record"));
        }
        let t = || bad("truncated ZIP64 end-of-central-directory record");
        z.take(8 + 2 + 2 + 4 + 4 + 8).ok_or_else(t)?; // size, versions, disks, entries on disk
        n_entries = z.u64().ok_or_else(t)?;
        let _size = z.u64().ok_or_else(t)?;
        cd_offset = z.u64().ok_or_else(t)?;
    }
    let mut f =
        Fields { bytes, at: usize::try_from(cd_offset).map_err(|_| bad("central directory offset too large"))? };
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
    Ok(entries)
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
