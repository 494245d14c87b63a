//! OFF reading and writing.
//!
//! Reading accepts the common dialects: `OFF`, `COFF`, `NOFF`, `CNOFF`, `STOFF` headers; the counts
//! on the header line or on the next line(s); `#` comments anywhere; blank lines; per-vertex colours,
//! normals or texture coordinates after `x y z` (ignored); per-face colours after the indices
//! (ignored); polygons with more than 3 vertices (fan-triangulated from their first vertex).
//!
//! Records are line based: each vertex and each face starts on a new line, and a record whose
//! numbers do not fit on its line continues on the next lines; whatever follows the record on its
//! last line is an ignored extra. Every error names the line.

use std::io::Write;
use std::path::Path;

use modlat_mesh::TriMesh;

use crate::fsutil::{read_text, write_atomic};
use crate::{IoError, RawMesh};

/// The non-empty, comment-stripped lines of a text, with 1-based line numbers.
struct ContentLines<'a> {
    lines: std::str::Lines<'a>,
    line: usize,
}

impl<'a> ContentLines<'a> {
    fn new(text: &'a str) -> Self {
        Self { lines: text.lines(), line: 0 }
    }

    fn next_content(&mut self) -> Option<(usize, &'a str)> {
        loop {
            let raw = self.lines.next()?;
            self.line += 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if !content.is_empty() {
                return Some((self.line, content));
            }
        }
    }

    /// Line number to report for "the file ended here".
    fn end_line(&self) -> usize {
        self.line.max(1)
    }
}

/// The tokens of one record, each with the line it came from.
#[derive(Default)]
struct Tokens<'a> {
    words: Vec<&'a str>,
    lines: Vec<usize>,
}

impl<'a> Tokens<'a> {
    fn clear(&mut self) {
        self.words.clear();
        self.lines.clear();
    }

    fn push_line(&mut self, line: usize, content: &'a str) {
        for word in content.split_whitespace() {
            self.words.push(word);
            self.lines.push(line);
        }
    }

    fn len(&self) -> usize {
        self.words.len()
    }

    /// Starts a record on the next content line; false at end of file.
    fn start(&mut self, lines: &mut ContentLines<'a>) -> bool {
        self.clear();
        match lines.next_content() {
            Some((line, content)) => {
                self.push_line(line, content);
                true
            }
            None => false,
        }
    }

    /// Pulls tokens from following lines until there are `need`; false if the file ends first.
    fn fill(&mut self, lines: &mut ContentLines<'a>, need: usize) -> bool {
        while self.len() < need {
            match lines.next_content() {
                Some((line, content)) => self.push_line(line, content),
                None => return false,
            }
        }
        true
    }

    fn line(&self, i: usize) -> usize {
        self.lines.get(i).or(self.lines.last()).copied().unwrap_or(1)
    }

    fn join(&self, range: std::ops::Range<usize>) -> String {
        self.words.get(range).unwrap_or(&[]).join(" ")
    }

    /// The record's tokens up to the end of the line holding token `i` (what an error shows).
    fn through_line_of(&self, i: usize) -> String {
        let line = self.line(i);
        let end = self.lines.iter().take_while(|&&l| l <= line).count();
        self.join(0..end)
    }
}

/// Parses OFF text. `path` is only used in error messages.
pub(crate) fn parse_off(path: &Path, text: &str) -> Result<RawMesh, IoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = ContentLines::new(text);
    let mut tokens = Tokens::default();
    if !tokens.start(&mut lines) {
        return Err(IoError::parse(path, 1, "empty file: expected an OFF header"));
    }
    let header_line = tokens.line(0);
    check_magic(path, header_line, tokens.words[0])?;
    if tokens.words.get(1).is_some_and(|t| t.eq_ignore_ascii_case("binary")) {
        return Err(IoError::parse(path, header_line, "binary OFF is not supported; save the mesh as ASCII OFF"));
    }
    tokens.words.remove(0);
    tokens.lines.remove(0);

    // Counts: nv nf [ne], on the header line or the next line(s); `ne` only on the line of `nf`.
    let ends_early =
        |lines: &ContentLines| IoError::parse(path, lines.end_line(), "file ends before the vertex and face counts");
    if tokens.len() == 0 && !tokens.start(&mut lines) {
        return Err(ends_early(&lines));
    }
    if !tokens.fill(&mut lines, 2) {
        return Err(ends_early(&lines));
    }
    let count = |i: usize, what: &str| {
        let token = tokens.words[i];
        token.parse::<usize>().map_err(|_| {
            IoError::parse(
                path,
                tokens.line(i),
                format!("expected the {what} count (a non-negative integer), found {token:?}"),
            )
        })
    };
    let n_vertices = count(0, "vertex")?;
    let n_faces = count(1, "face")?;
    if tokens.len() > 2 {
        count(2, "edge")?;
    }
    if tokens.len() > 3 {
        return Err(IoError::parse(
            path,
            tokens.line(3),
            format!("expected only the counts `nv nf ne`, found {:?}", tokens.join(0..tokens.len())),
        ));
    }

    // Never trust the header for allocation sizes: a vertex needs at least 6 bytes.
    let mut positions = Vec::with_capacity(n_vertices.min(text.len() / 6));
    for v in 0..n_vertices {
        if !tokens.start(&mut lines) {
            return Err(IoError::parse(
                path,
                lines.end_line(),
                format!("file ends early: the header declares {n_vertices} vertices, found {v}"),
            ));
        }
        if !tokens.fill(&mut lines, 3) {
            return Err(IoError::parse(
                path,
                lines.end_line(),
                format!("file ends inside vertex {v} (the header declares {n_vertices} vertices)"),
            ));
        }
        let mut p = [0.0; 3];
        for (d, slot) in p.iter_mut().enumerate() {
            *slot = tokens.words[d].parse::<f64>().map_err(|_| {
                IoError::parse(
                    path,
                    tokens.line(d),
                    format!("expected 3 vertex coordinates, found {:?}", tokens.through_line_of(d)),
                )
            })?;
        }
        positions.push(p);
    }

    let mut faces = Vec::with_capacity(n_faces.min(text.len() / 8));
    let mut polygon = Vec::new();
    for f in 0..n_faces {
        if !tokens.start(&mut lines) {
            return Err(IoError::parse(
                path,
                lines.end_line(),
                format!("file ends early: the header declares {n_faces} faces, found {f}"),
            ));
        }
        let n = tokens.words[0].parse::<usize>().map_err(|_| {
            IoError::parse(
                path,
                tokens.line(0),
                format!("expected the vertex count of face {f}, found {:?}", tokens.words[0]),
            )
        })?;
        if n < 3 {
            return Err(IoError::parse(
                path,
                tokens.line(0),
                format!("face {f} has {n} vertices; a polygon needs at least 3"),
            ));
        }
        if !tokens.fill(&mut lines, n.saturating_add(1)) {
            return Err(IoError::parse(
                path,
                lines.end_line(),
                format!("file ends inside face {f}, which declares {n} vertices"),
            ));
        }
        polygon.clear();
        for k in 1..=n {
            let index = tokens.words[k].parse::<usize>().map_err(|_| {
                IoError::parse(
                    path,
                    tokens.line(k),
                    format!("expected {n} vertex indices for face {f}, found {:?}", tokens.through_line_of(k)),
                )
            })?;
            polygon.push(index);
        }
        fan_triangulate(&polygon, &mut faces);
    }

    if let Some((line, content)) = lines.next_content() {
        return Err(IoError::parse(
            path,
            line,
            format!(
                "unexpected data after the {n_vertices} vertices and {n_faces} faces declared in the header: {content:?}"
            ),
        ));
    }
    Ok(RawMesh { positions, faces })
}

/// Checks the OFF keyword: `[ST][C][N]OFF`; 4D and `nOFF` are named as unsupported.
fn check_magic(path: &Path, line: usize, magic: &str) -> Result<(), IoError> {
    let bad = || {
        IoError::parse(path, line, format!("expected an OFF header (OFF, COFF, NOFF, CNOFF, STOFF), found {magic:?}"))
    };
    let Some(prefix) = magic.strip_suffix("OFF") else {
        return Err(bad());
    };
    let rest = prefix.strip_prefix("ST").unwrap_or(prefix);
    let rest = rest.strip_prefix('C').unwrap_or(rest);
    let rest = rest.strip_prefix('N').unwrap_or(rest);
    match rest {
        "" => Ok(()),
        "4" | "n" | "4n" => Err(IoError::parse(path, line, format!("{magic}: only 3D OFF files are supported"))),
        _ => Err(bad()),
    }
}

/// Appends the fan triangulation `(p0, p_i, p_{i+1})` of a polygon.
pub(crate) fn fan_triangulate(polygon: &[usize], faces: &mut Vec<[usize; 3]>) {
    if let Some((&first, rest)) = polygon.split_first() {
        for pair in rest.windows(2) {
            faces.push([first, pair[0], pair[1]]);
        }
    }
}

/// Reads an OFF file without validating it as a mesh.
pub(crate) fn read_off(path: &Path) -> Result<RawMesh, IoError> {
    let text = read_text(path)?;
    parse_off(path, &text)
}

/// Writes `mesh` as ASCII OFF (`OFF`, `nv nf 0`, `x y z` lines, `3 i j k` lines).
///
/// Coordinates use Rust's shortest round-trip formatting, so reading the file back gives
/// bit-identical positions. The write is atomic: an existing file is replaced only on success.
pub fn write_off(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    write_atomic(path, |w| {
        writeln!(w, "OFF")?;
        writeln!(w, "{} {} 0", mesh.n_vertices(), mesh.n_faces())?;
        for [x, y, z] in mesh.positions() {
            writeln!(w, "{x:?} {y:?} {z:?}")?;
        }
        for [a, b, c] in mesh.faces() {
            writeln!(w, "3 {a} {b} {c}")?;
        }
        Ok(())
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RawMesh, IoError> {
        parse_off(Path::new("t.off"), text)
    }

    #[test]
    fn counts_on_header_line() {
        let m = parse("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(m.positions.len(), 3);
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn counts_without_edge_count_do_not_eat_a_coordinate() {
        let m = parse("OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(m.positions[0], [0.0, 0.0, 0.0]);
    }

    #[test]
    fn tokens_spread_over_lines() {
        let m = parse("OFF\n3\n1\n0 0\n0\n1 0 0\n0 1 0\n3 0\n1 2\n").unwrap();
        assert_eq!(m.positions[2], [0.0, 1.0, 0.0]);
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn error_names_the_line_of_the_bad_token_in_a_spread_record() {
        let e = parse("OFF\n3 1 0\n0 0\nx\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap_err();
        assert!(matches!(e, IoError::Parse { line: 4, .. }), "{e}");
        assert!(e.to_string().contains(r#"found "0 0 x""#), "{e}");
    }

    #[test]
    fn pentagon_is_fanned() {
        let mut faces = Vec::new();
        fan_triangulate(&[4, 5, 6, 7, 8], &mut faces);
        assert_eq!(faces, vec![[4, 5, 6], [4, 6, 7], [4, 7, 8]]);
    }

    #[test]
    fn magic_variants() {
        for ok in ["OFF", "COFF", "NOFF", "CNOFF", "STOFF", "STCNOFF"] {
            assert!(check_magic(Path::new("x"), 1, ok).is_ok(), "{ok}");
        }
        for bad in ["OF", "PLY", "XOFF", "4OFF", "nOFF", "off"] {
            assert!(check_magic(Path::new("x"), 1, bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn trailing_data_is_an_error_with_its_line() {
        let e = parse("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n").unwrap_err();
        assert!(matches!(e, IoError::Parse { line: 7, .. }), "{e}");
    }
}
