//! Repairs that happen only when asked, and report the vertex map they applied.

use std::collections::HashSet;

use serde::Serialize;

use crate::validate::ZERO_AREA_RELATIVE;
use crate::{MeshError, TriMesh, connected_components, dot, sub};

/// Which repairs [`repair`] applies. All are off by default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RepairOptions {
    /// Drop faces with (numerically) zero area.
    pub drop_degenerate_faces: bool,
    /// Drop faces with the same vertex set as an earlier face.
    pub drop_duplicate_faces: bool,
    /// Keep only the connected component with the most vertices.
    pub keep_largest_component: bool,
    /// Drop vertices that no (remaining) face uses.
    pub drop_unreferenced_vertices: bool,
}

impl RepairOptions {
    /// Every repair switched on.
    pub fn all() -> Self {
        Self {
            drop_degenerate_faces: true,
            drop_duplicate_faces: true,
            keep_largest_component: true,
            drop_unreferenced_vertices: true,
        }
    }
}

/// How vertices of the original mesh relate to vertices of the repaired one.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct VertexMap {
    /// For each original vertex, its index in the repaired mesh, if kept.
    pub old_to_new: Vec<Option<usize>>,
    /// For each repaired vertex, its index in the original mesh.
    pub new_to_old: Vec<usize>,
}

impl VertexMap {
    /// The identity map on `n` vertices.
    pub fn identity(n: usize) -> Self {
        Self { old_to_new: (0..n).map(Some).collect(), new_to_old: (0..n).collect() }
    }

    /// Carries per-vertex data of the original mesh over to the repaired one.
    ///
    /// Returns `None` if `data` does not have one entry per original vertex.
    pub fn restrict<T: Clone>(&self, data: &[T]) -> Option<Vec<T>> {
        (data.len() == self.old_to_new.len()).then(|| self.new_to_old.iter().map(|&o| data[o].clone()).collect())
    }

    /// Carries per-vertex data of the repaired mesh back to the original
    /// vertices, writing `fill` where a vertex was dropped.
    ///
    /// Returns `None` if `data` does not have one entry per repaired vertex.
    pub fn extend<T: Clone>(&self, data: &[T], fill: T) -> Option<Vec<T>> {
        (data.len() == self.new_to_old.len())
            .then(|| self.old_to_new.iter().map(|n| n.map_or_else(|| fill.clone(), |i| data[i].clone())).collect())
    }

    /// Number of dropped vertices.
    pub fn n_dropped(&self) -> usize {
        self.old_to_new.len() - self.new_to_old.len()
    }
}

/// What [`repair`] did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RepairReport {
    /// The vertex map applied.
    pub vertex_map: VertexMap,
    /// Original indices of the faces that were dropped, increasing.
    pub dropped_faces: Vec<usize>,
}

/// Applies the repairs selected in `options` and reports what changed.
///
/// Order: degenerate faces, then duplicate faces, then the largest component,
/// then unreferenced vertices. Face order and vertex order are otherwise kept.
pub fn repair(mesh: &TriMesh, options: RepairOptions) -> Result<(TriMesh, RepairReport), MeshError> {
    let positions = mesh.positions();
    let mut keep_face = vec![true; mesh.n_faces()];
    if options.drop_degenerate_faces {
        for (f, face) in mesh.faces().iter().enumerate() {
            let [a, b, c] = face.map(|i| positions[i]);
            let longest = [sub(b, a), sub(c, b), sub(a, c)].map(|e| dot(e, e)).into_iter().fold(0.0, f64::max);
            if mesh.face_area(f) <= ZERO_AREA_RELATIVE * longest || longest == 0.0 {
                keep_face[f] = false;
            }
        }
    }
    if options.drop_duplicate_faces {
        let mut seen = HashSet::new();
        for (f, face) in mesh.faces().iter().enumerate() {
            let mut key = *face;
            key.sort_unstable();
            if keep_face[f] && !seen.insert(key) {
                keep_face[f] = false;
            }
        }
    }
    if options.keep_largest_component {
        let kept: Vec<[usize; 3]> = mesh.faces().iter().zip(&keep_face).filter(|(_, k)| **k).map(|(f, _)| *f).collect();
        let comps = connected_components(mesh.n_vertices(), &kept);
        // Component 0 is the largest; unreferenced singletons never beat a face's component.
        for (f, face) in mesh.faces().iter().enumerate() {
            if comps.labels[face[0]] != 0 {
                keep_face[f] = false;
            }
        }
    }
    let faces: Vec<[usize; 3]> = mesh.faces().iter().zip(&keep_face).filter(|(_, k)| **k).map(|(f, _)| *f).collect();
    if faces.is_empty() {
        return Err(MeshError::NothingLeft);
    }
    let mut keep_vertex = vec![!options.drop_unreferenced_vertices && !options.keep_largest_component; positions.len()];
    for f in &faces {
        for &v in f {
            keep_vertex[v] = true;
        }
    }
    let mut old_to_new = vec![None; positions.len()];
    let mut new_to_old = Vec::new();
    for (old, &k) in keep_vertex.iter().enumerate() {
        if k {
            old_to_new[old] = Some(new_to_old.len());
            new_to_old.push(old);
        }
    }
    let new_positions = new_to_old.iter().map(|&o| positions[o]).collect();
    let new_faces = faces.iter().map(|f| f.map(|i| old_to_new[i].unwrap_or(usize::MAX))).collect();
    let repaired = TriMesh::new(new_positions, new_faces)?;
    let dropped_faces = keep_face.iter().enumerate().filter(|(_, k)| !**k).map(|(f, _)| f).collect();
    Ok((repaired, RepairReport { vertex_map: VertexMap { old_to_new, new_to_old }, dropped_faces }))
}
