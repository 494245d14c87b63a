//! PLY reading (ASCII and binary, via `ply-rs-bw`) and writing (own writer, ASCII or binary
//! little endian), with an optional per-vertex scalar stored as `quality` and as colours.
//!
//! `ply-rs-bw` is the maintained fork of `ply-rs`: it replaced the unsound `linked-hash-map`
//! (CVE-2020-25573) with `indexmap`, has `unsafe` forbidden, is fuzzed in CI, caps
//! pre-allocation by header counts, and reports parse errors with line numbers.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::Path;

use modlat_mesh::TriMesh;
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType};

use crate::colormap::Colormap;
use crate::fsutil::write_atomic;
use crate::off::fan_triangulate;
use crate::{IoError, RawMesh};

/// Options of [`write_ply`].
#[derive(Debug, Clone, Copy, Default)]
pub struct PlyOptions<'a> {
    /// Binary little endian instead of ASCII.
    pub binary: bool,
    /// One value per vertex, written as a `float quality` property and as `uchar red green blue`
    /// through [`PlyOptions::colormap`] (MeshLab and Blender show either).
    pub scalar: Option<&'a [f64]>,
    /// Colormap of the scalar.
    pub colormap: Colormap,
    /// Scalar values mapped to the two ends of the colormap; default min..max of the scalar.
    /// Values outside are clamped; a constant scalar maps to the middle colour.
    pub range: Option<(f64, f64)>,
    /// One colour per vertex, written as `uchar red green blue` (without a `quality`);
    /// exclusive with [`PlyOptions::scalar`].
    pub rgb: Option<&'a [[u8; 3]]>,
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

const INDEX_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

#[derive(Debug, Default)]
struct PlyVertex {
    p: [f64; 3],
}

impl PlyVertex {
    fn set(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        let d = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.p[d] = value;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, name: &str, v: i8) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_uchar(&mut self, name: &str, v: u8) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_short(&mut self, name: &str, v: i16) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_ushort(&mut self, name: &str, v: u16) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_int(&mut self, name: &str, v: i32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_uint(&mut self, name: &str, v: u32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        self.set(name, v)
    }
}

#[derive(Debug, Default)]
struct PlyFace {
    indices: Vec<i64>,
}

impl PlyFace {
    fn set<T: Copy + Into<i64>>(&mut self, name: &str, values: &[T]) -> PropertyAccessResult {
        if !INDEX_NAMES.contains(&name) {
            return PropertyAccessResult::Ignored;
        }
        self.indices = values.iter().map(|&v| v.into()).collect();
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_list_char(&mut self, name: &str, v: Vec<i8>) -> PropertyAccessResult {
        self.set(name, &v)
    }
    fn set_list_uchar(&mut self, name: &str, v: Vec<u8>) -> PropertyAccessResult {
        self.set(name, &v)
    }
    fn set_list_short(&mut self, name: &str, v: Vec<i16>) -> PropertyAccessResult {
        self.set(name, &v)
    }
    fn set_list_ushort(&mut self, name: &str, v: Vec<u16>) -> PropertyAccessResult {
        self.set(name, &v)
    }
    fn set_list_int(&mut self, name: &str, v: Vec<i32>) -> PropertyAccessResult {
        self.set(name, &v)
    }
    fn set_list_uint(&mut self, name: &str, v: Vec<u32>) -> PropertyAccessResult {
        self.set(name, &v)
    }
}

/// An element whose data is read and dropped.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn map_parse_error(path: &Path, encoding: Option<Encoding>, e: &ParseError) -> IoError {
    let text = e.to_string();
    let text = match e.line() {
        Some(line) => text.strip_prefix(&format!("Line {line}: ")).unwrap_or(&text).to_string(),
        None => text,
    };
    // ply-rs-bw nests messages as "...\n\tString: '<line>'\n\tError: <cause>"; keep the line and the
    // innermost cause on one line.
    let reason = match (text.find("String: '"), text.rfind("Error: ")) {
        (Some(s), Some(c)) => {
            let quoted = &text[s + "String: '".len()..];
            let data = quoted.split('\'').next().unwrap_or("").trim();
            format!("cannot parse {data:?}: {}", text[c + "Error: ".len()..].trim())
        }
        _ => text.replace("\n\t", "; ").replace('\n', "; "),
    };
    match (e.line(), encoding) {
        (Some(line), None | Some(Encoding::Ascii)) => IoError::parse(path, line, format!("PLY: {reason}")),
        _ => IoError::format(path, format!("PLY: {reason}")),
    }
}

fn is_int(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

/// Checks that the header has what a mesh needs before reading any data.
fn check_header(path: &Path, header: &Header) -> Result<(), IoError> {
    let vertex =
        header.elements.get("vertex").ok_or_else(|| IoError::format(path, "PLY header has no `vertex` element"))?;
    for name in ["x", "y", "z"] {
        match vertex.properties.get(name).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(IoError::format(
                    path,
                    format!("PLY vertex property `{name}` is a list, expected a number"),
                ));
            }
            None => return Err(IoError::format(path, format!("PLY vertex element has no property `{name}`"))),
        }
    }
    // A record without properties occupies no bytes: a binary payload of
    // such records would be read for as long as the declared count, however
    // short the file (found by fuzzing).
    if let Some((name, def)) = header.elements.iter().find(|(_, d)| d.count > 0 && d.properties.is_empty()) {
        return Err(IoError::format(
            path,
            format!("PLY element `{name}` declares {} records but no properties", def.count),
        ));
    }
    if let Some(face) = header.elements.get("face") {
        let list = INDEX_NAMES.iter().find_map(|n| face.properties.get(*n));
        match list.map(|p| &p.data_type) {
            Some(PropertyType::List(_, t)) if is_int(t) => {}
            Some(_) => {
                return Err(IoError::format(path, "PLY face property `vertex_indices` must be a list of integers"));
            }
            None => {
                return Err(IoError::format(
                    path,
                    "PLY face element has no `vertex_indices` (or `vertex_index`) list property",
                ));
            }
        }
    }
    Ok(())
}

/// Reads a PLY file without validating it as a mesh.
pub(crate) fn read_ply(path: &Path) -> Result<RawMesh, IoError> {
    let file = File::open(path).map_err(|source| IoError::Open { path: path.to_path_buf(), source })?;
    parse_ply(path, BufReader::new(file))
}

/// Parses PLY bytes from any reader; `path` is only used in error messages.
pub(crate) fn parse_ply(path: &Path, input: impl std::io::BufRead) -> Result<RawMesh, IoError> {
    let mut reader = Reader::new(input);
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| map_parse_error(path, None, &e))?;
    check_header(path, &header)?;
    let encoding = Some(header.encoding);
    let mut positions = Vec::new();
    let mut polygons = Vec::new();
    let elements: Vec<(String, ElementDef)> = header.elements.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    for (name, def) in &elements {
        let err = |e: ParseError| map_parse_error(path, encoding, &e);
        match name.as_str() {
            "vertex" => {
                let v = Parser::<PlyVertex>::new().read_payload_for_element(&mut reader, def, &header).map_err(err)?;
                positions = v.into_iter().map(|v| v.p).collect();
            }
            "face" => {
                polygons = Parser::<PlyFace>::new().read_payload_for_element(&mut reader, def, &header).map_err(err)?;
            }
            _ => {
                Parser::<Skip>::new().read_payload_for_element(&mut reader, def, &header).map_err(err)?;
            }
        }
    }
    let mut faces = Vec::with_capacity(polygons.len());
    let mut polygon = Vec::new();
    for (f, face) in polygons.iter().enumerate() {
        if face.indices.len() < 3 {
            return Err(IoError::format(
                path,
                format!("PLY face {f} has {} vertices; a polygon needs at least 3", face.indices.len()),
            ));
        }
        polygon.clear();
        for &i in &face.indices {
            let i = usize::try_from(i)
                .map_err(|_| IoError::format(path, format!("PLY face {f} has a negative vertex index {i}")))?;
            polygon.push(i);
        }
        fan_triangulate(&polygon, &mut faces);
    }
    Ok(RawMesh { positions, faces })
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Per-vertex `(quality, colour)`.
type VertexColours = Vec<(f32, [u8; 3])>;

/// Per-vertex scalar checked and mapped to colours.
fn scalar_colours(path: &Path, mesh: &TriMesh, options: &PlyOptions) -> Result<Option<VertexColours>, IoError> {
    let Some(scalar) = options.scalar else {
        return Ok(None);
    };
    if options.rgb.is_some() {
        return Err(IoError::mismatch(path, "give per-vertex colours or a scalar, not both"));
    }
    if scalar.len() != mesh.n_vertices() {
        return Err(IoError::mismatch(
            path,
            format!("scalar has {} values, but the mesh has {} vertices", scalar.len(), mesh.n_vertices()),
        ));
    }
    if let Some(v) = scalar.iter().position(|s| !s.is_finite()) {
        return Err(IoError::mismatch(path, format!("scalar value of vertex {v} is not finite ({})", scalar[v])));
    }
    let (lo, hi) = match options.range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(IoError::mismatch(path, format!("colour range ({lo}, {hi}) must be finite with lo <= hi")));
            }
            (lo, hi)
        }
        None => scalar.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &s| (lo.min(s), hi.max(s))),
    };
    let width = hi - lo;
    Ok(Some(
        scalar
            .iter()
            .map(|&s| {
                let t = if width > 0.0 && width.is_finite() { (s - lo) / width } else { 0.5 };
                (s as f32, options.colormap.rgb(t))
            })
            .collect(),
    ))
}

/// Writes `mesh` as PLY: `double x y z` per vertex (bit-exact round trip), faces as
/// `list uchar int vertex_indices`, and with [`PlyOptions::scalar`] a `float quality` and
/// `uchar red green blue` per vertex, or with [`PlyOptions::rgb`] the given colours. The
/// write is atomic.
///
/// Errors: a scalar whose length differs from |V| or that holds a non-finite value (naming the
/// vertex), a bad range, more than `i32::MAX` vertices, or a failed write.
pub fn write_ply(path: &Path, mesh: &TriMesh, options: &PlyOptions) -> Result<(), IoError> {
    let colours = scalar_colours(path, mesh, options)?;
    if let Some(rgb) = options.rgb
        && rgb.len() != mesh.n_vertices()
    {
        return Err(IoError::mismatch(
            path,
            format!("{} colours given, but the mesh has {} vertices", rgb.len(), mesh.n_vertices()),
        ));
    }
    if i32::try_from(mesh.n_vertices()).is_err() {
        return Err(IoError::mismatch(path, "PLY `int` face indices cannot address more than 2^31 - 1 vertices"));
    }
    write_atomic(path, |w| {
        let format = if options.binary { "binary_little_endian" } else { "ascii" };
        write!(w, "ply\nformat {format} 1.0\ncomment written by modlat\n")?;
        write!(w, "element vertex {}\nproperty double x\nproperty double y\nproperty double z\n", mesh.n_vertices())?;
        if colours.is_some() {
            write!(w, "property float quality\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n")?;
        } else if options.rgb.is_some() {
            write!(w, "property uchar red\nproperty uchar green\nproperty uchar blue\n")?;
        }
        write!(w, "element face {}\nproperty list uchar int vertex_indices\nend_header\n", mesh.n_faces())?;
        for (v, p) in mesh.positions().iter().enumerate() {
            let extra = colours.as_ref().and_then(|c| c.get(v));
            if options.binary {
                for c in p {
                    w.write_all(&c.to_le_bytes())?;
                }
                if let Some((q, rgb)) = extra {
                    w.write_all(&q.to_le_bytes())?;
                    w.write_all(rgb)?;
                } else if let Some(rgb) = options.rgb {
                    w.write_all(&rgb[v])?;
                }
            } else {
                write!(w, "{:?} {:?} {:?}", p[0], p[1], p[2])?;
                if let Some((q, [r, g, b])) = extra {
                    write!(w, " {q:?} {r} {g} {b}")?;
                } else if let Some([r, g, b]) = options.rgb.map(|c| c[v]) {
                    write!(w, " {r} {g} {b}")?;
                }
                writeln!(w)?;
            }
        }
        for f in mesh.faces() {
            // Indices fit in i32: checked above, and TriMesh guarantees index < n_vertices.
            let [a, b, c] = f.map(|i| i as i32);
            if options.binary {
                w.write_all(&[3u8])?;
                for i in [a, b, c] {
                    w.write_all(&i.to_le_bytes())?;
                }
            } else {
                writeln!(w, "3 {a} {b} {c}")?;
            }
        }
        Ok(())
    })
}
