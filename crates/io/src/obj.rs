//! Wavefront OBJ reading (positions and faces only).
//!
//! Key decision: this is a small own parser, not `tobj`. `tobj` renumbers vertices in the order the
//! faces first use them, drops unused vertices and duplicates the vertices shared between `o`/`g`
//! groups, so vertex `i` of the file would not be vertex `i` of the mesh — and every per-vertex
//! ground truth (`.vts`, `.sym`) refers to file order. Here vertex `i` is the `i`-th `v` line, all
//! groups share one vertex list, and `vt`/`vn`/materials/points/lines are ignored. The tests check
//! the result against `tobj` up to that renumbering.
//!
//! Supported: `v x y z [w]` (divided by `w`), `v x y z r g b` (colours ignored), faces `f` with
//! `i`, `i/t`, `i//n`, `i/t/n` references, negative (relative) indices, polygons fan-triangulated.

use std::path::Path;

use crate::fsutil::read_text;
use crate::off::fan_triangulate;
use crate::{IoError, RawMesh};

/// Parses OBJ text. `path` is only used in error messages.
pub(crate) fn parse_obj(path: &Path, text: &str) -> Result<RawMesh, IoError> {
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut faces = Vec::new();
    let mut polygon = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let values: Vec<&str> = tokens.collect();
                let parsed: Result<Vec<f64>, _> = values.iter().map(|t| t.parse::<f64>()).collect();
                let bad = || {
                    IoError::parse(
                        path,
                        line,
                        format!("expected a vertex `v x y z [w]` or `v x y z r g b`, found {:?}", values.join(" ")),
                    )
                };
                let parsed = parsed.map_err(|_| bad())?;
                let p = match parsed.as_slice() {
                    [x, y, z] | [x, y, z, _, _, _] => [*x, *y, *z],
                    [x, y, z, w] => {
                        if *w == 0.0 {
                            return Err(IoError::parse(path, line, "vertex has homogeneous coordinate w = 0"));
                        }
                        [x / w, y / w, z / w]
                    }
                    _ => return Err(bad()),
                };
                positions.push(p);
            }
            Some("f") => {
                polygon.clear();
                for token in tokens {
                    polygon.push(resolve_index(path, line, token, positions.len())?);
                }
                if polygon.len() < 3 {
                    return Err(IoError::parse(
                        path,
                        line,
                        format!("face {} has {} vertices; a polygon needs at least 3", faces.len(), polygon.len()),
                    ));
                }
                fan_triangulate(&polygon, &mut faces);
            }
            _ => {}
        }
    }
    Ok(RawMesh { positions, faces })
}

/// Resolves a face reference `i[/t[/n]]` to a 0-based vertex index. Positive indices are 1-based;
/// negative ones count back from the last vertex defined so far. A positive index beyond the
/// vertices read is kept (as `i - 1`), so [`crate::read_raw`] can report it and
/// [`crate::read_mesh`] rejects it naming the face.
fn resolve_index(path: &Path, line: usize, token: &str, n_defined: usize) -> Result<usize, IoError> {
    let vertex = token.split('/').next().unwrap_or("");
    let bad = |why: &str| IoError::parse(path, line, format!("bad face vertex reference {token:?}: {why}"));
    let value: i64 = vertex.parse().map_err(|_| bad("expected an integer vertex index"))?;
    if value > 0 {
        usize::try_from(value - 1).map_err(|_| bad("index too large"))
    } else if value < 0 {
        let back = usize::try_from(value.unsigned_abs()).map_err(|_| bad("index too large"))?;
        n_defined.checked_sub(back).ok_or_else(|| {
            bad(&format!("relative index {value} points before the first vertex ({n_defined} defined so far)"))
        })
    } else {
        Err(bad("OBJ indices start at 1"))
    }
}

/// Reads an OBJ file without validating it as a mesh.
pub(crate) fn read_obj(path: &Path) -> Result<RawMesh, IoError> {
    let text = read_text(path)?;
    parse_obj(path, &text)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RawMesh, IoError> {
        parse_obj(Path::new("t.obj"), text)
    }

    #[test]
    fn references_and_relative_indices() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1/1/1 2//2 3/3\nf -3 -1 -2\n").unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
    }

    #[test]
    fn homogeneous_and_coloured_vertices() {
        let m = parse("v 2 4 6 2\nv 1 2 3 0.5 0.5 0.5\n").unwrap();
        assert_eq!(m.positions, vec![[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]);
    }

    #[test]
    fn zero_index_is_an_error_with_line() {
        let e = parse("v 0 0 0\n\nf 0 1 2\n").unwrap_err();
        assert!(matches!(e, IoError::Parse { line: 3, .. }), "{e}");
    }

    #[test]
    fn unused_and_out_of_range_vertices_are_kept_for_reporting() {
        let m = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 9\n").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 8]]);
    }
}
