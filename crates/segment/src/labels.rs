//! Labels per face and per vertex, the set of label ids, indicator functions
//! (|V| × n_labels) and hard labels from soft ones (argmax).

use faer::{Mat, MatRef};
use modlat_mesh::TriMesh;

use crate::SegmentError;

/// The distinct label ids of a labelling, ascending; column `j` of every
/// indicator matrix belongs to `ids()[j]`.
///
/// Ids are whatever the labelling uses (PSB `.seg` ids are arbitrary per
/// file); the set only fixes their order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LabelSet {
    ids: Vec<usize>,
}

impl LabelSet {
    /// The distinct ids of `labels`, ascending. Fails on an empty list.
    pub fn of(labels: &[usize]) -> Result<Self, SegmentError> {
        if labels.is_empty() {
            return Err(SegmentError::NoLabels { what: "an empty label list" });
        }
        let mut ids = labels.to_vec();
        ids.sort_unstable();
        ids.dedup();
        Ok(Self { ids })
    }

    /// The ids, ascending.
    pub fn ids(&self) -> &[usize] {
        &self.ids
    }

    /// Number of labels.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether there are no labels (never true for a set built by [`LabelSet::of`]).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The column of label `id`.
    pub fn column(&self, id: usize) -> Result<usize, SegmentError> {
        self.ids.binary_search(&id).map_err(|_| SegmentError::UnknownLabel { label: id, n_labels: self.ids.len() })
    }

    /// The id of column `j`.
    pub fn id(&self, j: usize) -> Option<usize> {
        self.ids.get(j).copied()
    }
}

fn check_face_labels(mesh: &TriMesh, face_labels: &[usize]) -> Result<(), SegmentError> {
    if face_labels.len() != mesh.n_faces() {
        return Err(SegmentError::ShapeMismatch {
            what: "face labels (one per face)",
            expected: mesh.n_faces(),
            found: face_labels.len(),
        });
    }
    Ok(())
}

/// For every vertex and label column, the share of the vertex's incident face
/// area that carries the label: an |V| × n_labels matrix in [0, 1] whose rows
/// sum to 1. Labels not in `set` are an error; a vertex used by no face too.
pub fn face_label_shares(mesh: &TriMesh, face_labels: &[usize], set: &LabelSet) -> Result<Mat<f64>, SegmentError> {
    check_face_labels(mesh, face_labels)?;
    let n = mesh.n_vertices();
    let mut shares = Mat::zeros(n, set.len());
    let mut total = vec![0.0; n];
    for (f, face) in mesh.faces().iter().enumerate() {
        let col = set.column(face_labels[f])?;
        let area = mesh.face_area(f);
        for &v in face {
            shares[(v, col)] += area;
            total[v] += area;
        }
    }
    for (v, &t) in total.iter().enumerate() {
        if t.is_nan() || t <= 0.0 {
            // Zero-area faces only: fall back to counting faces.
            let mut count = vec![0.0; set.len()];
            let mut any = false;
            for (f, face) in mesh.faces().iter().enumerate() {
                if face.contains(&v) {
                    count[set.column(face_labels[f])?] += 1.0;
                    any = true;
                }
            }
            if !any {
                return Err(SegmentError::UnreferencedVertex { vertex: v });
            }
            let sum: f64 = count.iter().sum();
            for (j, c) in count.iter().enumerate() {
                shares[(v, j)] = c / sum;
            }
            continue;
        }
        for j in 0..set.len() {
            shares[(v, j)] /= t;
        }
    }
    Ok(shares)
}

/// Per-vertex labels from per-face labels: the label covering the largest
/// share of the vertex's incident face area (ties go to the smaller id).
pub fn face_to_vertex_labels(mesh: &TriMesh, face_labels: &[usize]) -> Result<Vec<usize>, SegmentError> {
    let set = LabelSet::of(face_labels)?;
    let shares = face_label_shares(mesh, face_labels, &set)?;
    let columns = argmax(shares.as_ref())?;
    Ok(columns.into_iter().map(|j| set.ids[j]).collect())
}

/// Per-face labels from per-vertex labels: the label of at least two of the
/// three corners; when all three differ, the label of the first corner.
pub fn vertex_to_face_labels(mesh: &TriMesh, vertex_labels: &[usize]) -> Result<Vec<usize>, SegmentError> {
    if vertex_labels.len() != mesh.n_vertices() {
        return Err(SegmentError::ShapeMismatch {
            what: "vertex labels (one per vertex)",
            expected: mesh.n_vertices(),
            found: vertex_labels.len(),
        });
    }
    Ok(mesh
        .faces()
        .iter()
        .map(|&[a, b, c]| {
            let (la, lb, lc) = (vertex_labels[a], vertex_labels[b], vertex_labels[c]);
            if lb == lc { lb } else { la }
        })
        .collect())
}

/// The hard indicator functions of per-vertex labels: |V| × n_labels, entry
/// `(v, j)` is 1 when vertex `v` has label `set.ids()[j]`, else 0.
pub fn indicators(vertex_labels: &[usize], set: &LabelSet) -> Result<Mat<f64>, SegmentError> {
    let mut m = Mat::zeros(vertex_labels.len(), set.len());
    for (v, &l) in vertex_labels.iter().enumerate() {
        m[(v, set.column(l)?)] = 1.0;
    }
    Ok(m)
}

/// Hard labels from soft ones: for every row (vertex) of `soft`
/// (|V| × n_labels) the column with the largest value; ties go to the
/// smaller column. Non-finite values and an empty matrix are errors.
pub fn argmax(soft: MatRef<'_, f64>) -> Result<Vec<usize>, SegmentError> {
    if soft.ncols() == 0 {
        return Err(SegmentError::NoLabels { what: "a soft-label matrix without columns" });
    }
    (0..soft.nrows())
        .map(|v| {
            let mut best = (f64::NEG_INFINITY, 0);
            for j in 0..soft.ncols() {
                let x = soft[(v, j)];
                if !x.is_finite() {
                    return Err(SegmentError::NonFinite { row: v, column: j });
                }
                if x > best.0 {
                    best = (x, j);
                }
            }
            Ok(best.1)
        })
        .collect()
}

/// Columns to label ids: `ids()[columns[v]]` for every vertex.
pub fn columns_to_ids(columns: &[usize], set: &LabelSet) -> Result<Vec<usize>, SegmentError> {
    columns.iter().map(|&j| set.id(j).ok_or(SegmentError::UnknownLabel { label: j, n_labels: set.len() })).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{band_of_height, banded_cylinder};

    #[test]
    fn a_label_set_is_sorted_and_finds_columns() {
        let set = LabelSet::of(&[7, 3, 7, 11]).unwrap();
        assert_eq!(set.ids(), &[3, 7, 11]);
        assert_eq!(set.column(11).unwrap(), 2);
        assert!(matches!(set.column(4), Err(SegmentError::UnknownLabel { label: 4, n_labels: 3 })));
        assert!(LabelSet::of(&[]).is_err());
    }

    #[test]
    fn vertex_bands_survive_the_round_trip_through_faces() {
        // Bands by vertex height: a face between two bands has two corners in
        // one of them, so face labels are well defined, and every vertex has
        // most of its incident area in its own band.
        let (mesh, vertex_labels) = banded_cylinder(3);
        let faces = vertex_to_face_labels(&mesh, &vertex_labels).unwrap();
        let back = face_to_vertex_labels(&mesh, &faces).unwrap();
        // (A vertex on the last ring of a band sees 5 of its 6 congruent
        // faces in its band, one on the first ring 4 of 6.)
        assert_eq!(back, vertex_labels);
        // A face label is the label of one of its corners.
        for (f, face) in mesh.faces().iter().enumerate() {
            let z: f64 = face.iter().map(|&v| mesh.positions()[v][2]).sum::<f64>() / 3.0;
            let lo = face.iter().map(|&v| vertex_labels[v]).min().unwrap();
            let hi = face.iter().map(|&v| vertex_labels[v]).max().unwrap();
            assert!(faces[f] == lo || faces[f] == hi, "face {f} at z = {z}");
        }
    }

    #[test]
    fn shares_are_a_partition_of_unity_and_count_area() {
        let (mesh, vertex_labels) = banded_cylinder(3);
        let faces = vertex_to_face_labels(&mesh, &vertex_labels).unwrap();
        let set = LabelSet::of(&faces).unwrap();
        let s = face_label_shares(&mesh, &faces, &set).unwrap();
        for v in 0..mesh.n_vertices() {
            let sum: f64 = (0..set.len()).map(|j| s[(v, j)]).sum();
            assert!((sum - 1.0).abs() < 1e-12);
        }
        // A vertex deep inside band 1 sees only band 1.
        let deep = (0..mesh.n_vertices())
            .find(|&v| band_of_height(mesh.positions()[v][2]) == 1 && (mesh.positions()[v][2] - 1.5).abs() < 0.05)
            .unwrap();
        assert_eq!(s[(deep, 1)], 1.0);
        // A wrong length is refused.
        assert!(matches!(face_label_shares(&mesh, &faces[1..], &set), Err(SegmentError::ShapeMismatch { .. })));
    }

    #[test]
    fn argmax_takes_the_largest_and_the_first_of_ties() {
        let m = Mat::from_fn(3, 3, |i, j| [[0.1, 0.7, 0.2], [0.5, 0.5, 0.0], [-1.0, -3.0, -2.0]][i][j]);
        assert_eq!(argmax(m.as_ref()).unwrap(), vec![1, 0, 0]);
        let nan = Mat::from_fn(2, 2, |i, j| if (i, j) == (1, 1) { f64::NAN } else { 0.0 });
        assert!(matches!(argmax(nan.as_ref()), Err(SegmentError::NonFinite { row: 1, column: 1 })));
        assert!(argmax(Mat::<f64>::zeros(2, 0).as_ref()).is_err());
    }

    #[test]
    fn indicators_are_one_hot_and_argmax_inverts_them() {
        let labels = vec![5, 2, 2, 9, 5];
        let set = LabelSet::of(&labels).unwrap();
        let m = indicators(&labels, &set).unwrap();
        assert_eq!((m.nrows(), m.ncols()), (5, 3));
        for v in 0..5 {
            let row: Vec<f64> = (0..3).map(|j| m[(v, j)]).collect();
            assert_eq!(row.iter().sum::<f64>(), 1.0);
        }
        let back = columns_to_ids(&argmax(m.as_ref()).unwrap(), &set).unwrap();
        assert_eq!(back, labels);
    }
}
