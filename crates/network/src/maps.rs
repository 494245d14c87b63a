//! Maps between two members through their latent bases: the point map by
//! nearest neighbours between the embeddings `Φ_i Y_i` and `Φ_j Y_j`, its
//! cycle consistency and a confidence, and the transfer of functions.

use faer::{Mat, MatRef};
use modlat_transfer::{FunctionReport, PointMap, Transfer, TransferError, Transferred, ValueRange, check_functions};

use crate::{MemberShape, NetworkError};

/// A member ready for maps: its shape and its latent embedding `Φ Y` (|V| × m).
#[derive(Debug, Clone)]
pub struct Embedded<'a> {
    /// Its spectral data and positions.
    pub shape: &'a MemberShape,
    /// `Φ[:, :K] Y` (|V| × m).
    pub embedding: Mat<f64>,
    /// The member's fit: the weighted mean residual of its edges when its
    /// basis was solved (0 for the first member).
    pub residual: f64,
}

impl<'a> Embedded<'a> {
    /// The embedding of `shape` with latent basis `basis` (K × m).
    pub fn new(shape: &'a MemberShape, basis: MatRef<'_, f64>, residual: f64) -> Result<Self, NetworkError> {
        if basis.nrows() > shape.n_eigen() {
            return Err(NetworkError::Shape {
                what: format!("a basis of {} rows on a member with {} eigenpairs", basis.nrows(), shape.n_eigen()),
            });
        }
        Ok(Self { shape, embedding: crate::sync::embedding(shape, basis), residual })
    }
}

/// A map between two members with its consistency.
#[derive(Debug, Clone)]
pub struct CollectionMap {
    /// For every source vertex, its image on the target.
    pub map: PointMap,
    /// Round trip through the reverse map: the mean over source vertices of
    /// `‖x_v − x_{π'(π(v))}‖ / √area` (0 for a bijection).
    pub cycle_error: f64,
    /// Mean distance, over source vertices, between a vertex's embedding
    /// and its image's, relative to the root-mean-square embedding norm.
    pub embedding_gap: f64,
    /// The two members' fit residuals (source, target).
    pub member_residuals: [f64; 2],
    /// A number in (0, 1] to threshold on: `exp(−(cycle_error/0.02 + residual sum/0.5))`
    /// (docs/method.md §12; its rank correlation with the true error is in
    /// docs/experiments/collection.md).
    pub confidence: f64,
}

/// The point map `src → dst` by nearest neighbours of the embeddings.
pub fn point_map(src: &Embedded<'_>, dst: &Embedded<'_>) -> Result<PointMap, NetworkError> {
    let images = modlat_fmap::nearest_rows(src.embedding.as_ref(), dst.embedding.as_ref())?;
    Ok(PointMap::new(images, dst.shape.n_vertices())?)
}

/// The map `src → dst` with its cycle consistency and confidence; also
/// computes the reverse map (returned beside it).
pub fn collection_map(src: &Embedded<'_>, dst: &Embedded<'_>) -> Result<(CollectionMap, PointMap), NetworkError> {
    let forward = point_map(src, dst)?;
    let backward = point_map(dst, src)?;
    let pos = &src.shape.positions;
    let scale = src.shape.area().sqrt().max(f64::MIN_POSITIVE);
    let n = pos.len() as f64;
    let cycle_error = forward
        .images()
        .iter()
        .enumerate()
        .map(|(v, &w)| {
            let u = backward.images()[w];
            let (p, q) = (pos[v], pos[u]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / n
        / scale;
    let (es, ed) = (&src.embedding, &dst.embedding);
    let m = es.ncols();
    let rms = ((0..es.nrows()).map(|v| (0..m).map(|c| es[(v, c)].powi(2)).sum::<f64>()).sum::<f64>() / n).sqrt();
    let embedding_gap = forward
        .images()
        .iter()
        .enumerate()
        .map(|(v, &w)| (0..m).map(|c| (es[(v, c)] - ed[(w, c)]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n
        / rms.max(f64::MIN_POSITIVE);
    let member_residuals = [src.residual, dst.residual];
    let confidence = (-(cycle_error / 0.02 + (src.residual + dst.residual) / 0.5)).exp();
    Ok((CollectionMap { map: forward, cycle_error, embedding_gap, member_residuals, confidence }, backward))
}

/// Functions carried from one member to another along the collection's map
/// of the target to the source: `f ↦ f ∘ π_{dst → src}` (a [`Transfer`]).
#[derive(Debug, Clone)]
pub struct CollectionTransfer {
    target_to_source: PointMap,
}

impl CollectionTransfer {
    /// The transfer `src → dst` (computes the map `dst → src`).
    pub fn new(src: &Embedded<'_>, dst: &Embedded<'_>) -> Result<Self, NetworkError> {
        Ok(Self { target_to_source: point_map(dst, src)? })
    }

    /// The map it carries functions along (target → source).
    pub fn map(&self) -> &PointMap {
        &self.target_to_source
    }
}

impl Transfer for CollectionTransfer {
    fn method(&self) -> &str {
        "collection"
    }

    fn source_vertices(&self) -> usize {
        self.target_to_source.to_vertices()
    }

    fn target_vertices(&self) -> usize {
        self.target_to_source.from_vertices()
    }

    fn transfer(&self, functions: MatRef<'_, f64>) -> Result<Transferred, TransferError> {
        check_functions(functions, self.source_vertices(), "functions")?;
        let values = self.target_to_source.pull_back(functions)?;
        let reports = vec![FunctionReport::direct(); functions.ncols()];
        Ok(Transferred { values, reports, range: ValueRange::AsInput })
    }
}
