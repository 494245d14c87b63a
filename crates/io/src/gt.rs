//! Ground-truth files of the shared data sets: 1-based index maps (`.vts`, `.sym`), PSB face
//! segmentations (`.seg`) and SHREC'16 barycentric correspondences (`.baryc_gt`).
//!
//! Every line holds one record; blank lines are allowed only at the end of the file, so that line
//! `k` of the file is always record `k` (files are matched line by line across shapes).

use std::path::Path;

use crate::IoError;
use crate::fsutil::{read_text, write_atomic};

/// The records of a line-per-record file: `(line number, trimmed content)`; trailing blank lines
/// are dropped, inner blank lines are an error.
fn records<'a>(path: &Path, text: &'a str) -> Result<Vec<(usize, &'a str)>, IoError> {
    let mut lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).collect();
    while lines.last().is_some_and(|(_, l)| l.is_empty()) {
        lines.pop();
    }
    if let Some(&(line, _)) = lines.iter().find(|(_, l)| l.is_empty()) {
        return Err(IoError::parse(path, line, "blank line inside the file: every line must hold one record"));
    }
    Ok(lines)
}

/// Parses a token as a non-negative integer; also accepts integral floats like `147.0` or
/// `1.4700000e+02` (MATLAB writes indices that way).
fn integer(token: &str) -> Option<u64> {
    if let Ok(v) = token.parse::<u64>() {
        return Some(v);
    }
    let v = token.parse::<f64>().ok()?;
    (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < 9.0e15).then_some(v as u64)
}

/// Parses one 1-based index into a 0-based one.
fn one_based(path: &Path, line: usize, token: &str, what: &str) -> Result<usize, IoError> {
    match integer(token) {
        Some(0) => Err(IoError::parse(path, line, format!("{what} 0: indices in this file are 1-based"))),
        Some(v) => usize::try_from(v - 1).map_err(|_| IoError::parse(path, line, format!("{what} {v} is too large"))),
        None => {
            Err(IoError::parse(path, line, format!("expected a 1-based {what} (a positive integer), found {token:?}")))
        }
    }
}

/// Reads a 1-based index map (`.vts`, `.sym`, or a ground-truth map file): one index per line,
/// returned 0-based. Entry `k` is the vertex that line `k + 1` names.
///
/// Errors name the line: 0, negative or non-integer values, more than one value on a line, blank
/// lines inside the file.
pub fn read_index_map(path: &Path) -> Result<Vec<usize>, IoError> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (line, content) in records(path, &text)? {
        let mut tokens = content.split_whitespace();
        let token = tokens.next().unwrap_or("");
        if tokens.next().is_some() {
            return Err(IoError::parse(path, line, format!("expected one index per line, found {content:?}")));
        }
        out.push(one_based(path, line, token, "vertex index")?);
    }
    Ok(out)
}

/// Reads a PSB `.seg` segmentation: one 0-based segment id per face, in face order.
pub fn read_segmentation(path: &Path) -> Result<Vec<usize>, IoError> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (line, content) in records(path, &text)? {
        let label = integer(content).and_then(|v| usize::try_from(v).ok()).ok_or_else(|| {
            IoError::parse(path, line, format!("expected a segment id (a non-negative integer), found {content:?}"))
        })?;
        out.push(label);
    }
    Ok(out)
}

/// Writes a PSB `.seg` segmentation: one segment id per line, in face order (atomically).
pub fn write_segmentation(path: &Path, labels: &[usize]) -> Result<(), IoError> {
    use std::io::Write;
    write_atomic(path, |w| {
        for l in labels {
            writeln!(w, "{l}")?;
        }
        Ok(())
    })
}

/// Reads a SHREC'16 `.baryc_gt` file: one row `t w1 w2 w3` per partial-shape vertex, `t` a 1-based
/// triangle index into the full shape. Returns `(t - 1, [w1, w2, w3])` per row.
///
/// The weights are returned as stored (finite; they should sum to 1 — not enforced).
pub fn read_barycentric_gt(path: &Path) -> Result<Vec<(usize, [f64; 3])>, IoError> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (line, content) in records(path, &text)? {
        let tokens: Vec<&str> = content.split_whitespace().collect();
        let [t, w @ ..] = tokens.as_slice() else {
            return Err(IoError::parse(path, line, "empty line"));
        };
        if w.len() != 3 {
            return Err(IoError::parse(path, line, format!("expected `t w1 w2 w3`, found {content:?}")));
        }
        let triangle = one_based(path, line, t, "triangle index")?;
        let mut weights = [0.0; 3];
        for (slot, token) in weights.iter_mut().zip(w) {
            *slot = token.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                IoError::parse(path, line, format!("expected a finite barycentric weight, found {token:?}"))
            })?;
        }
        out.push((triangle, weights));
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn integer_forms() {
        assert_eq!(integer("147"), Some(147));
        assert_eq!(integer("1.4700000e+02"), Some(147));
        assert_eq!(integer("1.5"), None);
        assert_eq!(integer("-2"), None);
        assert_eq!(integer("abc"), None);
    }

    #[test]
    fn inner_blank_lines_are_errors_trailing_are_not() {
        let p = Path::new("x.vts");
        assert_eq!(records(p, "1\n2\n\n\n").unwrap().len(), 2);
        assert!(matches!(records(p, "1\n\n2\n"), Err(IoError::Parse { line: 2, .. })));
    }

    #[test]
    fn a_written_segmentation_reads_back() {
        let p = std::env::temp_dir().join(format!("modlat-io-seg-{}.seg", std::process::id()));
        write_segmentation(&p, &[3, 0, 12, 3]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "3\n0\n12\n3\n");
        assert_eq!(read_segmentation(&p).unwrap(), vec![3, 0, 12, 3]);
        std::fs::remove_file(&p).unwrap();
    }
}
