//! [`Descriptors`]: a |V| × n matrix of descriptor functions with named
//! columns, concatenation, min-max normalisation, column selection and
//! train/test splits.

use std::collections::BTreeMap;

use faer::Mat;

use crate::DescriptorError;

/// Name and parameters of one descriptor column.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Column {
    /// The family, e.g. `hks`, `wks`, `curv`.
    pub family: String,
    /// A readable unique-ish name, e.g. `hks[t=154.5]`.
    pub name: String,
    /// The parameters that define the column, e.g. `{"t": 154.49…}` (full precision).
    pub params: BTreeMap<String, f64>,
}

impl Column {
    /// A column of `family` with parameters `params`; the name lists them
    /// with four significant digits, e.g. `hks[t=154.5]`.
    pub fn new(family: &str, params: &[(&str, f64)]) -> Self {
        let inner: Vec<String> = params.iter().map(|(k, v)| format!("{k}={}", short(*v))).collect();
        Self {
            family: family.to_string(),
            name: format!("{family}[{}]", inner.join(",")),
            params: params.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        }
    }

    /// A column with a given name and no numeric parameters.
    pub fn named(family: &str, name: impl Into<String>) -> Self {
        Self { family: family.to_string(), name: name.into(), params: BTreeMap::new() }
    }
}

/// A number with four significant digits, plain when it is of moderate size.
pub(crate) fn short(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 {
        "0".to_string()
    } else if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.digits$}");
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
    } else {
        format!("{x:.3e}")
    }
}

/// Descriptor functions on one shape: `values` is |V| × n (rows are
/// vertices, one column per descriptor, f64), `columns` names each column.
#[derive(Debug, Clone)]
pub struct Descriptors {
    /// |V| × n values.
    pub values: Mat<f64>,
    /// n column descriptions, in the order of `values`' columns.
    pub columns: Vec<Column>,
}

/// Relative range below which a column counts as constant in
/// [`Descriptors::normalized_min_max`]: `max − min ≤ 1e-12 · max(|min|, |max|)`.
pub const CONSTANT_RELATIVE_RANGE: f64 = 1e-12;

impl Descriptors {
    /// Checks that `values` has one column per entry of `columns`.
    pub fn new(values: Mat<f64>, columns: Vec<Column>) -> Result<Self, DescriptorError> {
        if values.ncols() != columns.len() {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("{} value columns but {} column names", values.ncols(), columns.len()),
            });
        }
        Ok(Self { values, columns })
    }

    /// No columns over `n_vertices` rows.
    pub fn empty(n_vertices: usize) -> Self {
        Self { values: Mat::zeros(n_vertices, 0), columns: Vec::new() }
    }

    /// Number of vertices (rows).
    pub fn n_vertices(&self) -> usize {
        self.values.nrows()
    }

    /// Number of columns n.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Whether there are no columns.
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// The column names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// The columns of all `parts` side by side (all must have the same |V|).
    pub fn concat(parts: &[Descriptors]) -> Result<Self, DescriptorError> {
        let Some(first) = parts.first() else {
            return Err(DescriptorError::ShapeMismatch { what: "nothing to concatenate".into() });
        };
        let n = first.n_vertices();
        if let Some(bad) = parts.iter().find(|p| p.n_vertices() != n) {
            return Err(DescriptorError::ShapeMismatch {
                what: format!("concatenating descriptors of {n} and {} vertices", bad.n_vertices()),
            });
        }
        let total: usize = parts.iter().map(Descriptors::len).sum();
        let mut values = Mat::zeros(n, total);
        let mut columns = Vec::with_capacity(total);
        let mut at = 0;
        for part in parts {
            values.as_mut().subcols_mut(at, part.len()).copy_from(part.values.as_ref());
            at += part.len();
            columns.extend(part.columns.iter().cloned());
        }
        Ok(Self { values, columns })
    }

    /// The columns `indices` (in that order; repeats allowed).
    pub fn select(&self, indices: &[usize]) -> Result<Self, DescriptorError> {
        let n_columns = self.len();
        if let Some(&index) = indices.iter().find(|&&i| i >= n_columns) {
            return Err(DescriptorError::ColumnOutOfRange { index, n_columns });
        }
        let values = Mat::from_fn(self.n_vertices(), indices.len(), |i, j| self.values[(i, indices[j])]);
        let columns = indices.iter().map(|&i| self.columns[i].clone()).collect();
        Ok(Self { values, columns })
    }

    /// The first non-finite entry as an error, if any.
    pub fn check_finite(&self) -> Result<(), DescriptorError> {
        for j in 0..self.len() {
            if let Some(vertex) = self.values.col(j).iter().position(|v| !v.is_finite()) {
                return Err(DescriptorError::NonFinite { index: j, column: self.columns[j].name.clone(), vertex });
            }
        }
        Ok(())
    }

    /// Every column mapped affinely onto [0, 1] (`(f − min) / (max − min)`),
    /// as the paper does before building a dictionary.
    ///
    /// A non-finite entry is [`DescriptorError::NonFinite`]; a constant column
    /// (relative range ≤ [`CONSTANT_RELATIVE_RANGE`]) is
    /// [`DescriptorError::ConstantColumn`] naming it.
    pub fn normalized_min_max(&self) -> Result<Self, DescriptorError> {
        self.check_finite()?;
        let mut values = self.values.clone();
        for j in 0..self.len() {
            let col = self.values.col(j);
            let (lo, hi) = col.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            let range = hi - lo;
            if range.is_nan() || range <= CONSTANT_RELATIVE_RANGE * lo.abs().max(hi.abs()) {
                return Err(DescriptorError::ConstantColumn {
                    index: j,
                    column: self.columns[j].name.clone(),
                    value: if lo.is_finite() { lo } else { 0.0 },
                });
            }
            for v in values.col_mut(j).iter_mut() {
                *v = (*v - lo) / range;
            }
        }
        Ok(Self { values, columns: self.columns.clone() })
    }
}

/// A split of column indices into training and test (held-out) columns.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Split {
    /// Indices of the training columns, ascending.
    pub train: Vec<usize>,
    /// Indices of the held-out columns, ascending.
    pub test: Vec<usize>,
}

/// Withholds every `n_th` column of each family: within each run of
/// consecutive columns of the same family, the columns at positions
/// `offset, offset + n_th, offset + 2 n_th, …` go to `test`, the rest to `train`.
///
/// `n_th` must be at least 2 (1 would leave nothing to train on) and
/// `offset < n_th`.
pub fn holdout_every(columns: &[Column], n_th: usize, offset: usize) -> Result<Split, DescriptorError> {
    if n_th < 2 || offset >= n_th {
        return Err(DescriptorError::BadParameter {
            family: "holdout".into(),
            reason: format!("every n-th column needs n >= 2 and offset < n (got n = {n_th}, offset = {offset})"),
        });
    }
    let mut split = Split { train: Vec::new(), test: Vec::new() };
    let mut position = 0;
    for (i, column) in columns.iter().enumerate() {
        if i > 0 && columns[i - 1].family != column.family {
            position = 0;
        }
        if position % n_th == offset {
            split.test.push(i);
        } else {
            split.train.push(i);
        }
        position += 1;
    }
    Ok(split)
}
