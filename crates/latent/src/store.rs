//! The versioned shape-module file (`.mlsm`).
//!
//! Layout (all integers little-endian):
//! `b"MODLATSM"` · `u32` format version · `u64` header length · header (UTF-8
//! JSON) · `u64` payload length · payload (the arrays, column-major `f64` LE,
//! in header order) · `u64` FNV-1a checksum of header and payload.
//! The arrays carry the full state, so a load does no arithmetic and a round
//! trip is bit-exact.

use std::collections::BTreeMap;

use faer::Mat;
use modlat_dictionary::Dictionary;
use modlat_embedding::{EmbeddingState, embedding_from_state};

use crate::operator::LatentOperator;
use crate::{LatentError, ModuleOptions, ShapeModule};

/// Magic bytes opening every module file.
pub const MAGIC: &[u8; 8] = b"MODLATSM";
/// Format version written (and the only one read) by this build.
pub const FORMAT_VERSION: u32 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
struct ArrayEntry {
    name: String,
    rows: usize,
    cols: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    format: String,
    version: u32,
    name: String,
    spec: String,
    columns: Vec<String>,
    options: ModuleOptions,
    numerical_rank: usize,
    embedding_kind: String,
    embedding_params: BTreeMap<String, f64>,
    operator_rank: usize,
    operator_cutoff: f64,
    arrays: Vec<ArrayEntry>,
}

/// FNV-1a, 64 bits (Fowler, Noll, Vo), over `parts` taken as one byte
/// string: the checksum of the `.mlsm` format (the header and the payload),
/// and the workspace's one stable non-cryptographic hash (the experiments'
/// cache keys use it too).
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn col(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), 1, |i, _| v[i])
}

impl ShapeModule {
    /// Serialises the module into the `.mlsm` byte format.
    pub fn to_bytes(&self) -> Vec<u8> {
        let state = self.embedding.to_state();
        let mut arrays: Vec<(String, Mat<f64>)> = vec![
            ("dictionary.basis".into(), self.dictionary.basis().to_owned()),
            ("dictionary.singular_values".into(), col(self.dictionary.singular_values())),
            ("dictionary.projection_loss".into(), col(&self.projection_loss)),
            ("operator.pinv".into(), self.operator.pinv.clone()),
            ("operator.singular_values".into(), col(&self.operator.singular_values)),
            ("operator.theta".into(), col(&self.operator.theta)),
            ("operator.a_pinv".into(), self.operator.a_pinv.clone()),
        ];
        for (name, m) in &state.arrays {
            arrays.push((format!("embedding.{name}"), m.clone()));
        }
        let header = Header {
            format: "modlat-shape-module".into(),
            version: FORMAT_VERSION,
            name: self.name.clone(),
            spec: self.spec.clone(),
            columns: self.columns.clone(),
            options: self.options,
            numerical_rank: self.dictionary.numerical_rank(),
            embedding_kind: state.kind.clone(),
            embedding_params: state.params.clone(),
            operator_rank: self.operator.rank,
            operator_cutoff: self.operator.rel_cutoff,
            arrays: arrays
                .iter()
                .map(|(n, m)| ArrayEntry { name: n.clone(), rows: m.nrows(), cols: m.ncols() })
                .collect(),
        };
        // Serialising plain data to a Vec cannot fail.
        let header_bytes = serde_json::to_vec(&header).unwrap_or_default();
        let mut payload = Vec::new();
        for (_, m) in &arrays {
            for j in 0..m.ncols() {
                for v in m.col_as_slice(j) {
                    payload.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        let mut out = Vec::with_capacity(header_bytes.len() + payload.len() + 40);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header_bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(&header_bytes);
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        out.extend_from_slice(&fnv1a(&[&header_bytes, &payload]).to_le_bytes());
        out
    }

    /// Reads a module from `.mlsm` bytes. With `expected_spec`, a module of
    /// another descriptor spec is a [`LatentError::SpecMismatch`].
    pub fn from_bytes(bytes: &[u8], expected_spec: Option<&str>) -> Result<Self, LatentError> {
        let mut at = 0usize;
        let take = |at: &mut usize, n: u64, what: &'static str| -> Result<std::ops::Range<usize>, LatentError> {
            let available = (bytes.len() - *at) as u64;
            if n > available {
                return Err(LatentError::Truncated { what, needed: n, available });
            }
            let r = *at..*at + n as usize;
            *at += n as usize;
            Ok(r)
        };
        let magic = &bytes[take(&mut at, 8, "magic")?];
        if magic != MAGIC {
            return Err(LatentError::BadMagic { found: magic.to_vec() });
        }
        let version = u32::from_le_bytes(bytes[take(&mut at, 4, "version")?].try_into().unwrap_or([0; 4]));
        if version != FORMAT_VERSION {
            return Err(LatentError::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
        }
        let u64_at = |at: &mut usize, what| -> Result<u64, LatentError> {
            Ok(u64::from_le_bytes(bytes[take(at, 8, what)?].try_into().unwrap_or([0; 8])))
        };
        let header_len = u64_at(&mut at, "header length")?;
        let header_range = take(&mut at, header_len, "header")?;
        let payload_len = u64_at(&mut at, "payload length")?;
        let payload_range = take(&mut at, payload_len, "array payload")?;
        let stored = u64_at(&mut at, "checksum")?;
        if at != bytes.len() {
            return Err(LatentError::BadFile {
                what: format!("{} trailing bytes after the checksum", bytes.len() - at),
            });
        }
        let (header_bytes, payload) = (&bytes[header_range], &bytes[payload_range]);
        let computed = fnv1a(&[header_bytes, payload]);
        if stored != computed {
            return Err(LatentError::Checksum { stored, computed });
        }
        let header: Header =
            serde_json::from_slice(header_bytes).map_err(|e| LatentError::BadFile { what: format!("header: {e}") })?;
        if header.version != version || header.format != "modlat-shape-module" {
            return Err(LatentError::BadFile {
                what: format!(
                    "header says format '{}' v{}, expected 'modlat-shape-module' v{version}",
                    header.format, header.version
                ),
            });
        }
        if let Some(spec) = expected_spec
            && spec != header.spec
        {
            return Err(LatentError::SpecMismatch { left: header.spec, right: spec.to_string() });
        }
        let mut arrays: BTreeMap<String, Mat<f64>> = BTreeMap::new();
        let mut off = 0usize;
        for entry in &header.arrays {
            // Every size comes from the header: check it against the payload before allocating.
            // A dimension may not exceed the payload's byte count even when the other is 0, so
            // an empty `0 × 2^64` array cannot make the reader loop either.
            let count = entry.rows.checked_mul(entry.cols).and_then(|c| c.checked_mul(8));
            let end = count.and_then(|l| off.checked_add(l));
            let dims_fit = entry.rows <= payload.len() && entry.cols <= payload.len();
            let Some(len) = count.filter(|_| dims_fit && end.is_some_and(|e| e <= payload.len())) else {
                return Err(LatentError::BadFile {
                    what: format!(
                        "array '{}' ({} x {}) runs past the payload ({} bytes from offset {off}, {} available)",
                        entry.name,
                        entry.rows,
                        entry.cols,
                        count.map_or_else(|| "more than 2^64".to_string(), |c| c.to_string()),
                        payload.len() - off
                    ),
                });
            };
            let chunk = &payload[off..off + len];
            let mut m = Mat::<f64>::zeros(entry.rows, entry.cols);
            for j in 0..entry.cols {
                for (i, v) in m.col_as_slice_mut(j).iter_mut().enumerate() {
                    let p = 8 * (j * entry.rows + i);
                    *v = f64::from_le_bytes(chunk[p..p + 8].try_into().unwrap_or([0; 8]));
                }
            }
            arrays.insert(entry.name.clone(), m);
            off += len;
        }
        if off != payload.len() {
            return Err(LatentError::BadFile { what: "array payload longer than the arrays listed".into() });
        }
        let mut get = |name: &str| {
            arrays.remove(name).ok_or_else(|| LatentError::BadFile { what: format!("missing array '{name}'") })
        };
        let vec_of = |m: Mat<f64>| -> Vec<f64> { if m.ncols() == 1 { m.col_as_slice(0).to_vec() } else { Vec::new() } };
        let basis = get("dictionary.basis")?;
        let dict_s = vec_of(get("dictionary.singular_values")?);
        let projection_loss = vec_of(get("dictionary.projection_loss")?);
        let dictionary = Dictionary::from_parts(basis, dict_s, header.numerical_rank)?;
        let operator = LatentOperator {
            pinv: get("operator.pinv")?,
            singular_values: vec_of(get("operator.singular_values")?),
            rank: header.operator_rank,
            rel_cutoff: header.operator_cutoff,
            theta: vec_of(get("operator.theta")?),
            a_pinv: get("operator.a_pinv")?,
        };
        let state = EmbeddingState {
            kind: header.embedding_kind.clone(),
            params: header.embedding_params.clone(),
            arrays: arrays
                .into_iter()
                .filter_map(|(k, v)| k.strip_prefix("embedding.").map(|s| (s.to_string(), v)))
                .collect(),
        };
        let embedding = embedding_from_state(&state)?;
        let n = embedding.n_atoms();
        let consistent = embedding.coord_dim() == dictionary.rank()
            && projection_loss.len() == n
            && operator.theta.len() == n
            && operator.pinv.nrows() == n
            && operator.pinv.ncols() == embedding.embed_dim()
            && operator.a_pinv.nrows() == n
            && (header.columns.is_empty() || header.columns.len() == n);
        if !consistent {
            return Err(LatentError::BadFile { what: "array shapes disagree with each other".into() });
        }
        let cache = crate::cache::TransportCache::new(&operator, embedding.matrix())?;
        Ok(Self {
            name: header.name,
            spec: header.spec,
            columns: header.columns,
            options: header.options,
            dictionary,
            projection_loss,
            embedding,
            operator,
            cache,
        })
    }
}
