//! The versioned bytes of a member's files in a collection directory
//! (the directory itself is `modlat-collection`'s; this crate opens no file).
//!
//! Three roles, each its own file listed in the member's record:
//! * `shape` ([`ShapeFile`], `<name>.shape.mlnb`): the member's eigenpairs
//!   (as many as the pairwise method uses), lumped mass, vertex positions
//!   and faces — what a later add needs to compute a pairwise map to this
//!   member and what every map reads. Written once, by the member's add.
//! * `edges` ([`EdgesFile`], `<name>.edges.mlnb`): the member's pairwise
//!   point maps to the members it was linked to when it was added (with
//!   their seconds). Written once, by the member's add; a sync reads them.
//! * `basis` ([`BasisFile`], `<name>.g<G>.basis.mlnb`): its latent basis
//!   (K × m), its fit residual, the network options and the generation G
//!   it was solved in. Written by its add; a sync writes every member's
//!   under the next generation's name.
//!
//! Layout (integers little-endian): `b"MODLATNB"` · `u32` format version ·
//! `u64` header length · header (UTF-8 JSON: kind, member name, metadata,
//! and per array its name, element type and dimensions) · the arrays in
//! header order (`f64` column-major, or `u32`) · `u64` FNV-1a of header and
//! arrays. A newer version is refused with an error naming the upgrade.

use faer::Mat;

use crate::{MemberShape, NetworkError, NetworkOptions};

/// Magic bytes opening every file.
pub const MAGIC: &[u8; 8] = b"MODLATNB";
/// Format version written (and the highest read).
pub const FORMAT_VERSION: u32 = 1;

/// File name of a member's shape file.
pub fn shape_file(name: &str) -> String {
    format!("{name}.shape.mlnb")
}

/// File name of a member's edges file.
pub fn edges_file(name: &str) -> String {
    format!("{name}.edges.mlnb")
}

/// File name of a member's basis file of generation `generation`.
pub fn basis_file(name: &str, generation: u64) -> String {
    format!("{name}.g{generation}.basis.mlnb")
}

#[derive(serde::Serialize, serde::Deserialize)]
struct ArrayEntry {
    name: String,
    /// `f64` or `u32`.
    kind: String,
    rows: usize,
    cols: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    format: String,
    version: u32,
    kind: String,
    name: String,
    meta: serde_json::Value,
    arrays: Vec<ArrayEntry>,
}

enum Array<'a> {
    F64 { rows: usize, cols: usize, data: std::borrow::Cow<'a, [f64]> },
    U32 { rows: usize, cols: usize, data: Vec<u32> },
}

fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn mat_data(m: &Mat<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        v.extend(m.col(j).iter().copied());
    }
    v
}

fn encode(kind: &str, name: &str, meta: serde_json::Value, arrays: Vec<(&str, Array<'_>)>) -> Vec<u8> {
    let entries = arrays
        .iter()
        .map(|(n, a)| match a {
            Array::F64 { rows, cols, .. } => {
                ArrayEntry { name: n.to_string(), kind: "f64".into(), rows: *rows, cols: *cols }
            }
            Array::U32 { rows, cols, .. } => {
                ArrayEntry { name: n.to_string(), kind: "u32".into(), rows: *rows, cols: *cols }
            }
        })
        .collect();
    let header = Header {
        format: "modlat-network".into(),
        version: FORMAT_VERSION,
        kind: kind.into(),
        name: name.into(),
        meta,
        arrays: entries,
    };
    // Plain data: serialising cannot fail.
    let head = serde_json::to_vec(&header).unwrap_or_default();
    let mut payload = Vec::new();
    for (_, a) in &arrays {
        match a {
            Array::F64 { data, .. } => data.iter().for_each(|v| payload.extend_from_slice(&v.to_le_bytes())),
            Array::U32 { data, .. } => data.iter().for_each(|v| payload.extend_from_slice(&v.to_le_bytes())),
        }
    }
    let mut out = Vec::with_capacity(8 + 4 + 8 + head.len() + payload.len() + 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(head.len() as u64).to_le_bytes());
    out.extend_from_slice(&head);
    out.extend_from_slice(&payload);
    out.extend_from_slice(&fnv1a(&[&head, &payload]).to_le_bytes());
    out
}

struct Decoded {
    name: String,
    meta: serde_json::Value,
    arrays: Vec<(String, Array<'static>)>,
}

fn bad(what: impl Into<String>) -> NetworkError {
    NetworkError::Format { what: what.into() }
}

fn decode(bytes: &[u8], kind: &str) -> Result<Decoded, NetworkError> {
    if bytes.len() < 20 || &bytes[..8] != MAGIC {
        return Err(bad(format!("not a modlat-network {kind} file (no MODLATNB header)")));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version == 0 || version > FORMAT_VERSION {
        return Err(bad(format!(
            "a modlat-network {kind} file of format v{version}; this modlat reads v1..v{FORMAT_VERSION}: upgrade modlat"
        )));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[12..20]);
    let head_len = u64::from_le_bytes(len) as usize;
    let body = bytes.len().checked_sub(28).ok_or_else(|| bad("truncated file"))?;
    if head_len > body {
        return Err(bad("truncated file (header beyond the end)"));
    }
    let head = &bytes[20..20 + head_len];
    let payload = &bytes[20 + head_len..bytes.len() - 8];
    let mut sum = [0u8; 8];
    sum.copy_from_slice(&bytes[bytes.len() - 8..]);
    if u64::from_le_bytes(sum) != fnv1a(&[head, payload]) {
        return Err(bad(format!("the {kind} file's checksum does not match (a damaged or truncated file)")));
    }
    let header: Header = serde_json::from_slice(head).map_err(|e| bad(format!("bad {kind} header: {e}")))?;
    if header.format != "modlat-network" || header.kind != kind {
        return Err(bad(format!("a '{}' file of '{}', not a {kind} file", header.kind, header.format)));
    }
    let mut at = 0usize;
    let mut arrays = Vec::new();
    for e in &header.arrays {
        let count = e.rows.checked_mul(e.cols).ok_or_else(|| bad("array size overflows"))?;
        let width = match e.kind.as_str() {
            "f64" => 8,
            "u32" => 4,
            other => return Err(bad(format!("array '{}' of unknown type '{other}'", e.name))),
        };
        let end =
            at.checked_add(count * width).filter(|&end| end <= payload.len()).ok_or_else(|| bad("truncated arrays"))?;
        let chunk = &payload[at..end];
        let array = if width == 8 {
            let data: Vec<f64> = chunk
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect();
            Array::F64 { rows: e.rows, cols: e.cols, data: data.into() }
        } else {
            let data: Vec<u32> = chunk.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            Array::U32 { rows: e.rows, cols: e.cols, data }
        };
        arrays.push((e.name.clone(), array));
        at = end;
    }
    if at != payload.len() {
        return Err(bad("bytes after the last array"));
    }
    Ok(Decoded { name: header.name, meta: header.meta, arrays })
}

impl Decoded {
    fn take(&mut self, name: &str) -> Result<Array<'static>, NetworkError> {
        let i = self.arrays.iter().position(|(n, _)| n == name).ok_or_else(|| bad(format!("no array '{name}'")))?;
        Ok(self.arrays.remove(i).1)
    }

    fn f64s(&mut self, name: &str) -> Result<(usize, usize, Vec<f64>), NetworkError> {
        match self.take(name)? {
            Array::F64 { rows, cols, data } => Ok((rows, cols, data.into_owned())),
            Array::U32 { .. } => Err(bad(format!("array '{name}' is not f64"))),
        }
    }

    fn u32s(&mut self, name: &str) -> Result<(usize, usize, Vec<u32>), NetworkError> {
        match self.take(name)? {
            Array::U32 { rows, cols, data } => Ok((rows, cols, data)),
            Array::F64 { .. } => Err(bad(format!("array '{name}' is not u32"))),
        }
    }

    fn mat(&mut self, name: &str) -> Result<Mat<f64>, NetworkError> {
        let (r, c, d) = self.f64s(name)?;
        Ok(Mat::from_fn(r, c, |i, j| d[j * r + i]))
    }
}

fn index_u32(values: &[usize], what: &str) -> Result<Vec<u32>, NetworkError> {
    values
        .iter()
        .map(|&v| u32::try_from(v).map_err(|_| bad(format!("{what}: index {v} does not fit 32 bits"))))
        .collect()
}

/// A member's shape file: its spectral data and its mesh's faces.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeFile {
    /// The member's name.
    pub name: String,
    /// Eigenpairs, mass, positions.
    pub shape: MemberShape,
    /// The mesh's triangles (with the positions, the mesh itself).
    pub faces: Vec<[usize; 3]>,
}

impl ShapeFile {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, NetworkError> {
        let s = &self.shape;
        let pos: Vec<f64> = (0..3).flat_map(|c| s.positions.iter().map(move |p| p[c])).collect();
        let faces: Vec<usize> = (0..3).flat_map(|c| self.faces.iter().map(move |f| f[c])).collect();
        Ok(encode(
            "shape",
            &self.name,
            serde_json::json!({}),
            vec![
                ("evals", Array::F64 { rows: s.evals.len(), cols: 1, data: s.evals.as_slice().into() }),
                ("evecs", Array::F64 { rows: s.evecs.nrows(), cols: s.evecs.ncols(), data: mat_data(&s.evecs).into() }),
                ("mass", Array::F64 { rows: s.mass.len(), cols: 1, data: s.mass.as_slice().into() }),
                ("positions", Array::F64 { rows: s.positions.len(), cols: 3, data: pos.into() }),
                ("faces", Array::U32 { rows: self.faces.len(), cols: 3, data: index_u32(&faces, "faces")? }),
            ],
        ))
    }

    /// Reads the bytes of [`ShapeFile::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, NetworkError> {
        let mut d = decode(bytes, "shape")?;
        let (_, _, evals) = d.f64s("evals")?;
        let evecs = d.mat("evecs")?;
        let (_, _, mass) = d.f64s("mass")?;
        let (n, _, pos) = d.f64s("positions")?;
        let positions = (0..n).map(|v| [pos[v], pos[n + v], pos[2 * n + v]]).collect();
        let (f, _, fs) = d.u32s("faces")?;
        let faces: Vec<[usize; 3]> =
            (0..f).map(|t| [fs[t] as usize, fs[f + t] as usize, fs[2 * f + t] as usize]).collect();
        if faces.iter().flatten().any(|&v| v >= n) {
            return Err(bad("a face beyond the vertices"));
        }
        Ok(Self { name: d.name, shape: MemberShape::new(evecs, evals, mass, positions)?, faces })
    }
}

/// One pairwise map of an edges file.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeRecord {
    /// The member it goes to.
    pub to: String,
    /// One vertex of `to` per vertex of the file's member.
    pub map: Vec<usize>,
    /// Seconds the pairwise map took.
    pub seconds: f64,
    /// The checksum of `to`'s shape file the map was computed on (a map to a
    /// member replaced since is not used).
    pub target_shape: String,
}

/// A member's edges file: its pairwise maps to earlier members.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgesFile {
    /// The member's name (the maps go from it).
    pub name: String,
    /// Its edges.
    pub edges: Vec<EdgeRecord>,
}

impl EdgesFile {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, NetworkError> {
        let targets: Vec<&str> = self.edges.iter().map(|e| e.to.as_str()).collect();
        let seconds: Vec<f64> = self.edges.iter().map(|e| e.seconds).collect();
        let shapes: Vec<&str> = self.edges.iter().map(|e| e.target_shape.as_str()).collect();
        let n = self.edges.first().map_or(0, |e| e.map.len());
        if self.edges.iter().any(|e| e.map.len() != n) {
            return Err(bad("the maps of one member have different lengths"));
        }
        let all: Vec<usize> = self.edges.iter().flat_map(|e| e.map.iter().copied()).collect();
        Ok(encode(
            "edges",
            &self.name,
            serde_json::json!({ "targets": targets, "seconds": seconds, "target_shapes": shapes }),
            vec![("maps", Array::U32 { rows: n, cols: self.edges.len(), data: index_u32(&all, "maps")? })],
        ))
    }

    /// Reads the bytes of [`EdgesFile::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, NetworkError> {
        #[derive(serde::Deserialize)]
        struct Meta {
            targets: Vec<String>,
            seconds: Vec<f64>,
            target_shapes: Vec<String>,
        }
        let mut d = decode(bytes, "edges")?;
        let meta: Meta = serde_json::from_value(d.meta.clone()).map_err(|e| bad(format!("bad edges metadata: {e}")))?;
        let (n, cols, data) = d.u32s("maps")?;
        if cols != meta.targets.len() || meta.seconds.len() != cols || meta.target_shapes.len() != cols {
            return Err(bad("edges metadata and maps disagree"));
        }
        let edges = (0..cols)
            .map(|j| EdgeRecord {
                to: meta.targets[j].clone(),
                map: data[j * n..(j + 1) * n].iter().map(|&v| v as usize).collect(),
                seconds: meta.seconds[j],
                target_shape: meta.target_shapes[j].clone(),
            })
            .collect();
        Ok(Self { name: d.name, edges })
    }
}

/// A member's latent basis.
#[derive(Debug, Clone, PartialEq)]
pub struct BasisFile {
    /// The member's name.
    pub name: String,
    /// The collection generation it was solved in.
    pub generation: u64,
    /// The options it was solved with.
    pub options: NetworkOptions,
    /// The basis (K × m).
    pub basis: Mat<f64>,
    /// Weighted mean residual of its edges in that solve.
    pub residual: f64,
    /// The member's shape-level signature ([`MemberShape::signature`]), read
    /// by every later add to choose its neighbours.
    pub signature: Vec<f64>,
}

impl BasisFile {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        encode(
            "basis",
            &self.name,
            serde_json::json!({ "generation": self.generation, "options": self.options, "residual": self.residual,
                "signature": self.signature }),
            vec![(
                "basis",
                Array::F64 { rows: self.basis.nrows(), cols: self.basis.ncols(), data: mat_data(&self.basis).into() },
            )],
        )
    }

    /// Reads the bytes of [`BasisFile::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, NetworkError> {
        #[derive(serde::Deserialize)]
        struct Meta {
            generation: u64,
            options: NetworkOptions,
            residual: f64,
            signature: Vec<f64>,
        }
        let mut d = decode(bytes, "basis")?;
        let meta: Meta = serde_json::from_value(d.meta.clone()).map_err(|e| bad(format!("bad basis metadata: {e}")))?;
        let basis = d.mat("basis")?;
        Ok(Self {
            name: d.name,
            generation: meta.generation,
            options: meta.options,
            basis,
            residual: meta.residual,
            signature: meta.signature,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_reads_back_bit_for_bit_and_damage_is_named() {
        let shape = MemberShape::new(
            Mat::from_fn(4, 2, |i, j| (i * 3 + j) as f64 * 0.1 - 0.2),
            vec![0.0, 1.5],
            vec![0.25; 4],
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        )
        .unwrap();
        let file = ShapeFile { name: "a".into(), shape, faces: vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]] };
        let bytes = file.to_bytes().unwrap();
        assert_eq!(ShapeFile::from_bytes(&bytes).unwrap(), file);
        let edge = |to: &str, map: Vec<usize>, seconds| EdgeRecord {
            to: to.into(),
            map,
            seconds,
            target_shape: format!("crc32:{to}"),
        };
        let edges = EdgesFile {
            name: "a".into(),
            edges: vec![edge("b", vec![3, 2, 1, 0], 1.25), edge("c", vec![0, 0, 1, 1], 0.5)],
        };
        assert_eq!(EdgesFile::from_bytes(&edges.to_bytes().unwrap()).unwrap(), edges);
        let basis = BasisFile {
            name: "a".into(),
            generation: 3,
            options: NetworkOptions::default(),
            basis: Mat::from_fn(3, 2, |i, j| (i as f64 + 1.0) / (j as f64 + 7.0)),
            residual: 0.125,
            signature: vec![0.1, -0.02],
        };
        assert_eq!(BasisFile::from_bytes(&basis.to_bytes()).unwrap(), basis);
        // One flipped byte, a newer version, another kind.
        let mut damaged = bytes.clone();
        damaged[40] ^= 1;
        assert!(ShapeFile::from_bytes(&damaged).unwrap_err().to_string().contains("checksum"));
        let mut newer = bytes.clone();
        newer[8] = 9;
        assert!(ShapeFile::from_bytes(&newer).unwrap_err().to_string().contains("upgrade modlat"));
        assert!(BasisFile::from_bytes(&bytes).unwrap_err().to_string().contains("not a basis file"));
        assert!(ShapeFile::from_bytes(&bytes[..bytes.len() - 3]).is_err());
    }
}
