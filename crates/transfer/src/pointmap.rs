//! [`PointMap`], a vertex-to-vertex map with its direction in its type, and
//! [`PullBack`], transfer of functions along it.

use faer::{Mat, MatRef};

use crate::{FunctionReport, Transfer, TransferError, Transferred, ValueRange, check_functions};

/// A point-to-point map from shape `from` to shape `to`: `image(v)` is the
/// vertex of `to` that vertex `v` of `from` goes to (0-based).
///
/// Functions move the *other* way: [`PointMap::pull_back`] turns a function
/// on `to` into one on `from` (`g[v] = f[image(v)]`). To carry functions
/// from A to B, use a map from B to A.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PointMap {
    images: Vec<usize>,
    to_vertices: usize,
}

impl PointMap {
    /// A map with `images[v]` the image of vertex `v`; `to_vertices` is the
    /// vertex count of the shape mapped to. Every image must be below it.
    pub fn new(images: Vec<usize>, to_vertices: usize) -> Result<Self, TransferError> {
        if let Some((vertex, &image)) = images.iter().enumerate().find(|(_, i)| **i >= to_vertices) {
            return Err(TransferError::ImageOutOfRange { vertex, image, len: to_vertices });
        }
        Ok(Self { images, to_vertices })
    }

    /// The identity map of a shape with `n` vertices.
    pub fn identity(n: usize) -> Self {
        Self { images: (0..n).collect(), to_vertices: n }
    }

    /// |V_from|: vertices of the shape the map is from.
    pub fn from_vertices(&self) -> usize {
        self.images.len()
    }

    /// |V_to|: vertices of the shape the map is to.
    pub fn to_vertices(&self) -> usize {
        self.to_vertices
    }

    /// The image of every vertex of `from` (length |V_from|).
    pub fn images(&self) -> &[usize] {
        &self.images
    }

    /// The image of vertex `v` of `from`.
    pub fn image(&self, v: usize) -> Option<usize> {
        self.images.get(v).copied()
    }

    /// Functions on `to` (|V_to| × m) pulled back to `from` (|V_from| × m):
    /// `g[v, :] = f[image(v), :]`.
    pub fn pull_back(&self, functions: MatRef<'_, f64>) -> Result<Mat<f64>, TransferError> {
        check_functions(functions, self.to_vertices, "functions to pull back")?;
        Ok(Mat::from_fn(self.images.len(), functions.ncols(), |v, c| functions[(self.images[v], c)]))
    }

    /// The composition `self ∘ first`: first `first` (X → from), then this
    /// map (from → to), giving X → to.
    pub fn after(&self, first: &PointMap) -> Result<PointMap, TransferError> {
        if first.to_vertices != self.images.len() {
            return Err(TransferError::ShapeMismatch {
                what: "composed point maps (inner map's target vertices = outer map's source vertices)".into(),
                expected: self.images.len(),
                found: first.to_vertices,
            });
        }
        Ok(PointMap { images: first.images.iter().map(|&i| self.images[i]).collect(), to_vertices: self.to_vertices })
    }
}

/// Transfer of functions from A to B along a point map from B to A.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PullBack {
    target_to_source: PointMap,
    method: String,
}

impl PullBack {
    /// Transfer A → B along `target_to_source` (a map from B to A).
    pub fn new(target_to_source: PointMap) -> Self {
        Self { target_to_source, method: "pointmap".into() }
    }

    /// The same with a method name for reports (e.g. `zoomout`).
    pub fn named(target_to_source: PointMap, method: &str) -> Self {
        Self { target_to_source, method: method.to_string() }
    }

    /// The map from B to A.
    pub fn map(&self) -> &PointMap {
        &self.target_to_source
    }
}

impl Transfer for PullBack {
    fn method(&self) -> &str {
        &self.method
    }

    fn source_vertices(&self) -> usize {
        self.target_to_source.to_vertices()
    }

    fn target_vertices(&self) -> usize {
        self.target_to_source.from_vertices()
    }

    fn transfer(&self, functions: MatRef<'_, f64>) -> Result<Transferred, TransferError> {
        let values = self.target_to_source.pull_back(functions)?;
        Ok(Transferred {
            values,
            reports: vec![FunctionReport::direct(); functions.ncols()],
            range: ValueRange::AsInput,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_beyond_the_target_is_refused_with_both_counts() {
        let e = PointMap::new(vec![0, 3], 3).unwrap_err();
        assert!(matches!(e, TransferError::ImageOutOfRange { vertex: 1, image: 3, len: 3 }), "{e}");
    }

    #[test]
    fn pull_back_reads_the_images_and_refuses_the_wrong_direction() {
        // from has 3 vertices, to has 2.
        let map = PointMap::new(vec![1, 1, 0], 2).unwrap();
        let f = Mat::from_fn(2, 2, |i, j| (10 * i + j) as f64);
        let g = map.pull_back(f.as_ref()).unwrap();
        assert_eq!(g.col_as_slice(0), &[10.0, 10.0, 0.0]);
        assert_eq!(g.col_as_slice(1), &[11.0, 11.0, 1.0]);
        // A function on `from` (3 rows) is the wrong side.
        let wrong = Mat::<f64>::zeros(3, 1);
        assert!(matches!(
            map.pull_back(wrong.as_ref()),
            Err(TransferError::ShapeMismatch { expected: 2, found: 3, .. })
        ));
    }

    #[test]
    fn composition_follows_both_maps() {
        let first = PointMap::new(vec![2, 0], 3).unwrap(); // X (2) → Y (3)
        let second = PointMap::new(vec![3, 0, 1], 4).unwrap(); // Y (3) → Z (4)
        let both = second.after(&first).unwrap();
        assert_eq!((both.images(), both.to_vertices()), (&[1, 3][..], 4));
        // Z (4) is not X (2): the other order does not compose.
        assert!(first.after(&second).is_err());
    }

    #[test]
    fn pull_back_transfer_has_the_map_reversed_vertex_counts() {
        let t = PullBack::new(PointMap::new(vec![0, 0, 1, 1], 2).unwrap());
        assert_eq!((t.source_vertices(), t.target_vertices()), (2, 4));
        let f = Mat::from_fn(2, 1, |i, _| i as f64);
        let out = t.transfer(f.as_ref()).unwrap();
        assert_eq!(out.values.col_as_slice(0), &[0.0, 0.0, 1.0, 1.0]);
        assert_eq!(out.range, ValueRange::AsInput);
        let nan = Mat::from_fn(2, 1, |i, _| if i == 1 { f64::NAN } else { 0.0 });
        assert!(matches!(t.transfer(nan.as_ref()), Err(TransferError::NonFinite { row: 1, column: 0 })));
    }
}
