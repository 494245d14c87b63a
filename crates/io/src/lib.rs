//! File input and output for modlat — the only library crate that touches files: meshes (OFF,
//! OBJ, PLY), NumPy arrays (`.npy`, `.npz`), the ground-truth files of the shared data sets, and
//! where that data directory is ([`shared_data_dir`], [`require_shared_data`]).
//!
//! Key decisions:
//! - Reading is two-stage. [`read_raw`] parses a file into a [`RawMesh`] *without* mesh
//!   validation, so `modlat info` can report NaN coordinates or out-of-range indices with their
//!   indices; [`read_mesh`] adds [`TriMesh::new`] and names the file in any error.
//! - Vertex `i` of the mesh is always the `i`-th vertex record of the file (all formats), because
//!   every ground-truth map refers to file order. Polygons are fan-triangulated from their first
//!   vertex, so face indices in errors count triangles.
//! - Floats are written with Rust's shortest round-trip formatting (`{:?}`) or as raw bytes, so
//!   write → read is bit-identical; every write is atomic (`<path>.tmp`, then rename).
//! - Every error is an [`IoError`] naming the path, and the line for text formats. No input,
//!   however malformed, panics.
//!
//! ```no_run
//! use std::path::Path;
//! use modlat_io::{NpyArray, PlyOptions, read_mesh, write_npz, write_ply};
//!
//! let mesh = read_mesh(Path::new("fixtures/wolf0.off"))?;
//! let height: Vec<f64> = mesh.positions().iter().map(|p| p[2]).collect();
//! write_ply(Path::new("wolf0.ply"), &mesh, &PlyOptions { scalar: Some(&height), ..Default::default() })?;
//! write_npz(Path::new("wolf0.npz"), &[("height", &NpyArray::vector(height))])?;
//! # Ok::<(), modlat_io::IoError>(())
//! ```

mod colormap;
mod data;
mod error;
mod fsutil;
mod gt;
mod npy;
mod npz;
mod obj;
mod off;
mod ply;

use std::path::Path;

use modlat_mesh::TriMesh;

pub use colormap::Colormap;
pub use data::{
    DATA_ENV, REQUIRE_DATA_ENV, SKIP_LOG_ENV, check_data_dir, data_for_test, data_required, record_skip,
    require_shared_data, shared_data_dir,
};
pub use error::IoError;
pub use fsutil::write_bytes_atomic;
pub use gt::{read_barycentric_gt, read_index_map, read_segmentation, write_segmentation};
pub use npy::{NpyArray, decode_npy, read_npy, write_npy, write_npy_columns, write_npy_i64};
pub use npz::{NpzArray, RowSink, crc32, decode_npz, read_npz, read_npz_streamed, write_npz, write_npz_arrays};
pub use off::write_off;
pub use ply::{PlyOptions, write_ply};

/// Mesh data as parsed, before any validation: positions may be NaN and face indices may be out
/// of range or repeated. Polygons are already fan-triangulated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RawMesh {
    /// Vertex positions, one row per vertex in file order.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as 0-based vertex index triples, in file order.
    pub faces: Vec<[usize; 3]>,
}

/// The mesh formats, chosen by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Off,
    Obj,
    Ply,
}

fn format_of(path: &Path) -> Result<Format, IoError> {
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match extension.as_str() {
        "off" => Ok(Format::Off),
        "obj" => Ok(Format::Obj),
        "ply" => Ok(Format::Ply),
        _ => Err(IoError::UnknownExtension { path: path.to_path_buf(), extension }),
    }
}

/// Parses a mesh file (`.off`, `.obj`, `.ply`, case-insensitive) without validating it.
///
/// Errors: unknown extension, unreadable file, or a syntax error (with line for OFF/OBJ and
/// ASCII PLY). NaN coordinates and out-of-range indices are *not* errors here.
pub fn read_raw(path: &Path) -> Result<RawMesh, IoError> {
    match format_of(path)? {
        Format::Off => off::read_off(path),
        Format::Obj => obj::read_obj(path),
        Format::Ply => ply::read_ply(path),
    }
}

/// Parses the bytes of a mesh file without validating it, the format chosen by the extension of
/// `path` as in [`read_raw`]; `path` is only used for the format and in error messages (for
/// fuzzing and for data that is not in a file). OFF and OBJ must be UTF-8 text.
pub fn parse_raw(path: &Path, bytes: &[u8]) -> Result<RawMesh, IoError> {
    let text = || {
        std::str::from_utf8(bytes).map_err(|e| {
            let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
            IoError::Parse { path: path.to_path_buf(), line, reason: "the file is not valid UTF-8 text".into() }
        })
    };
    match format_of(path)? {
        Format::Off => off::parse_off(path, text()?),
        Format::Obj => {
            let text = text()?;
            obj::parse_obj(path, text.strip_prefix('\u{feff}').unwrap_or(text))
        }
        Format::Ply => ply::parse_ply(path, bytes),
    }
}

/// Reads a mesh file and validates it into a [`TriMesh`] (finite coordinates, in-range and
/// distinct face indices, at least one face). A validation failure is [`IoError::Mesh`], naming
/// the path and the offending vertex or (triangulated) face.
pub fn read_mesh(path: &Path) -> Result<TriMesh, IoError> {
    let raw = read_raw(path)?;
    TriMesh::new(raw.positions, raw.faces).map_err(|source| IoError::Mesh { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extension_is_case_insensitive() {
        assert_eq!(format_of(Path::new("a/B.OFF")).ok(), Some(Format::Off));
        assert_eq!(format_of(Path::new("x.Ply")).ok(), Some(Format::Ply));
        assert!(matches!(format_of(Path::new("x.stl")), Err(IoError::UnknownExtension { .. })));
        assert!(matches!(format_of(Path::new("noext")), Err(IoError::UnknownExtension { .. })));
    }
}
