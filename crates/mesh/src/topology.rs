//! Adjacency, connected components and boundary loops.

use std::collections::HashMap;

use crate::TriMesh;

/// For every undirected edge `(a, b)` with `a < b`, the faces that use it.
///
/// An edge with one face is a boundary edge, two faces is interior and
/// manifold, three or more is non-manifold.
#[derive(Debug, Clone, Default)]
pub struct EdgeMap {
    faces: HashMap<(usize, usize), Vec<usize>>,
}

impl EdgeMap {
    /// Builds the map from a face list (indices need not be valid for a mesh).
    pub fn from_faces(faces: &[[usize; 3]]) -> Self {
        let mut map: HashMap<(usize, usize), Vec<usize>> = HashMap::with_capacity(faces.len() * 3 / 2);
        for (f, face) in faces.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (face[e], face[(e + 1) % 3]);
                if a != b {
                    map.entry((a.min(b), a.max(b))).or_default().push(f);
                }
            }
        }
        Self { faces: map }
    }

    /// Faces using edge `(a, b)` (in either order).
    pub fn faces_of(&self, a: usize, b: usize) -> &[usize] {
        self.faces.get(&(a.min(b), a.max(b))).map_or(&[], Vec::as_slice)
    }

    /// Every edge with its faces, in no particular order.
    pub fn iter(&self) -> impl Iterator<Item = ((usize, usize), &[usize])> {
        self.faces.iter().map(|(&e, f)| (e, f.as_slice()))
    }

    /// Number of distinct edges.
    pub fn len(&self) -> usize {
        self.faces.len()
    }

    /// Whether there are no edges.
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }
}

/// Sorted neighbour lists: entry `i` holds the vertices sharing an edge with `i`.
pub fn vertex_neighbors(n_vertices: usize, faces: &[[usize; 3]]) -> Vec<Vec<usize>> {
    let mut nb = vec![Vec::new(); n_vertices];
    for f in faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            if a < n_vertices && b < n_vertices && a != b {
                nb[a].push(b);
                nb[b].push(a);
            }
        }
    }
    for l in &mut nb {
        l.sort_unstable();
        l.dedup();
    }
    nb
}

/// Connected components of the vertex graph (vertices joined by face edges).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Components {
    /// Component of every vertex, |V| entries, numbered `0..count` by
    /// decreasing size (ties by smallest vertex). Unreferenced vertices form
    /// their own singleton components.
    pub labels: Vec<usize>,
    /// Number of vertices in each component, decreasing.
    pub sizes: Vec<usize>,
}

impl Components {
    /// Number of components.
    pub fn count(&self) -> usize {
        self.sizes.len()
    }
}

/// Connected components of the vertex graph of `faces` on `n_vertices` vertices.
pub fn connected_components(n_vertices: usize, faces: &[[usize; 3]]) -> Components {
    // Union-find with path halving.
    let mut parent: Vec<usize> = (0..n_vertices).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for f in faces {
        if f.iter().any(|&i| i >= n_vertices) {
            continue;
        }
        for e in 0..3 {
            let (a, b) = (find(&mut parent, f[e]), find(&mut parent, f[(e + 1) % 3]));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let roots: Vec<usize> = (0..n_vertices).map(|v| find(&mut parent, v)).collect();
    let mut size_of_root = vec![0usize; n_vertices];
    for &r in &roots {
        size_of_root[r] += 1;
    }
    // Roots are the smallest vertex of their component; order by size desc, then root.
    let mut order: Vec<usize> = (0..n_vertices).filter(|&v| roots[v] == v).collect();
    order.sort_by(|&a, &b| size_of_root[b].cmp(&size_of_root[a]).then(a.cmp(&b)));
    let mut label_of_root = vec![usize::MAX; n_vertices];
    for (label, &root) in order.iter().enumerate() {
        label_of_root[root] = label;
    }
    Components {
        labels: roots.iter().map(|&r| label_of_root[r]).collect(),
        sizes: order.iter().map(|&r| size_of_root[r]).collect(),
    }
}

/// Closed boundary loops of a mesh, each as an ordered vertex list that
/// follows the boundary edges in face orientation.
///
/// Only edges used by exactly one face are boundary edges. At a non-manifold
/// boundary vertex (several outgoing boundary edges) a loop takes the first
/// unused one; every boundary edge ends up in exactly one loop.
pub fn boundary_loops(mesh: &TriMesh) -> Vec<Vec<usize>> {
    let edges = EdgeMap::from_faces(mesh.faces());
    // Directed boundary half-edges a -> b, as oriented in their face.
    let mut next: HashMap<usize, Vec<usize>> = HashMap::new();
    for f in mesh.faces() {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            if edges.faces_of(a, b).len() == 1 {
                next.entry(a).or_default().push(b);
            }
        }
    }
    let mut starts: Vec<usize> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut loops = Vec::new();
    for s in starts {
        while next.get(&s).is_some_and(|v| !v.is_empty()) {
            let mut lp = vec![s];
            let mut cur = s;
            while let Some(b) = next.get_mut(&cur).and_then(Vec::pop) {
                if b == s {
                    break;
                }
                lp.push(b);
                cur = b;
            }
            loops.push(lp);
        }
    }
    loops
}
