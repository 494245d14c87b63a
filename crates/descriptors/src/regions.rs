//! Indicator and soft-region functions (for segmentation transfer) and user
//! functions given as a matrix.

use std::collections::BTreeMap;

use faer::Mat;

use crate::{Column, Descriptor, DescriptorError, DescriptorInput, Descriptors};

/// Optionally diffuses every column of `d` at time `t` (needs operators).
fn smooth(
    d: Descriptors,
    t: Option<f64>,
    family: &str,
    input: &DescriptorInput<'_>,
) -> Result<Descriptors, DescriptorError> {
    let Some(t) = t else { return Ok(d) };
    let ops = input.operators_for(family)?;
    let values = ops.heat.diffuse(d.values.as_ref(), t)?;
    Descriptors::new(values, d.columns)
}

/// The indicator of a vertex set: 1 on `vertices`, 0 elsewhere, optionally
/// heat-smoothed by `(M + tL) u = M 1_S`.
#[derive(Debug, Clone, PartialEq)]
pub struct Indicator {
    /// Name of the set (used in the column name `indicator[name]`).
    pub name: String,
    /// Vertex indices in the set.
    pub vertices: Vec<usize>,
    /// Optional smoothing time.
    pub smooth: Option<f64>,
}

impl Descriptor for Indicator {
    fn name(&self) -> &str {
        "indicator"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let n = input.n_vertices()?;
        let mut values = Mat::zeros(n, 1);
        for &v in &self.vertices {
            if v >= n {
                return Err(DescriptorError::IndexOutOfRange { what: "vertex", index: v, len: n });
            }
            values[(v, 0)] = 1.0;
        }
        let d = Descriptors::new(values, vec![Column::named("indicator", format!("indicator[{}]", self.name))])?;
        smooth(d, self.smooth, "indicator", input)
    }
}

/// Soft per-vertex indicators of per-face labels: for each distinct label
/// (ascending), the share of a vertex's incident face area carrying that
/// label, in [0, 1]; the columns sum to 1 at every vertex. Optionally
/// heat-smoothed (which keeps the partition of unity, `(M + tL)⁻¹ M 1 = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct FaceLabels {
    /// One label per face.
    pub labels: Vec<usize>,
    /// Optional smoothing time.
    pub smooth: Option<f64>,
}

impl Descriptor for FaceLabels {
    fn name(&self) -> &str {
        "region"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        let mesh = input.mesh_for("region")?;
        if self.labels.len() != mesh.n_faces() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("{} face labels for a mesh of {} faces", self.labels.len(), mesh.n_faces()),
            });
        }
        let ids: BTreeMap<usize, usize> =
            self.labels.iter().copied().collect::<std::collections::BTreeSet<_>>().into_iter().zip(0..).collect();
        let n = mesh.n_vertices();
        let mut values = Mat::zeros(n, ids.len());
        let mut total = vec![0.0; n];
        for (f, face) in mesh.faces().iter().enumerate() {
            let area = mesh.face_area(f);
            let col = ids[&self.labels[f]];
            for &v in face {
                values[(v, col)] += area;
                total[v] += area;
            }
        }
        for (v, &t) in total.iter().enumerate() {
            if t.is_nan() || t <= 0.0 {
                return Err(DescriptorError::BadParameter {
                    family: "region".into(),
                    reason: format!("vertex {v} has no incident face area"),
                });
            }
            for j in 0..ids.len() {
                values[(v, j)] /= t;
            }
        }
        let columns = ids.keys().map(|&l| Column::new("region", &[("label", l as f64)])).collect();
        smooth(Descriptors::new(values, columns)?, self.smooth, "region", input)
    }
}

/// Functions given by the user (e.g. read from `.npy`): |V| × n values.
#[derive(Debug, Clone)]
pub struct UserFunctions {
    /// |V| × n values.
    pub values: Mat<f64>,
    /// n names (column `j` is named `user[names[j]]`).
    pub names: Vec<String>,
}

impl UserFunctions {
    /// Columns named `user[0]`, `user[1]`, ….
    pub fn unnamed(values: Mat<f64>) -> Self {
        let names = (0..values.ncols()).map(|j| j.to_string()).collect();
        Self { values, names }
    }
}

impl Descriptor for UserFunctions {
    fn name(&self) -> &str {
        "user"
    }

    fn compute(&self, input: &DescriptorInput<'_>) -> Result<Descriptors, DescriptorError> {
        match input.n_vertices() {
            Ok(n) if n != self.values.nrows() => {
                return Err(DescriptorError::ShapeMismatch {
                    what: format!("user functions have {} rows for a shape of {n} vertices", self.values.nrows()),
                });
            }
            _ => {}
        }
        let columns = self.names.iter().map(|s| Column::named("user", format!("user[{s}]"))).collect();
        let d = Descriptors::new(self.values.clone(), columns)?;
        d.check_finite()?;
        Ok(d)
    }
}
