//! The post-processing of a transferred labelling (paper §4.2), one function
//! per step:
//!
//! 1. [`label_components`]: connected components of the initial labelling on
//!    the target's vertex adjacency;
//! 2. [`unlabel_small`]: components under `small_fraction` (5 %) of the
//!    target's vertices become unlabelled;
//! 3. [`fixed_components`]: components over `large_fraction` (15 %) keep their
//!    label whatever their neighbours;
//! 4. [`unlabel_violations`]: every other component whose label is adjacent to
//!    a label the source's part layout ([`part_adjacency_of_faces`]) never puts
//!    next to it becomes unlabelled;
//! 5. [`propagate`]: iteratively, an unlabelled component next to two or more
//!    labelled components takes the label of the largest of them.
//!
//! [`postprocess`] runs them in that order. What the paper leaves open, and
//! how it is settled here: step 4 visits the components from the smallest up
//! and checks each against its neighbours' labels *at that moment*, so of two
//! middle-sized components in conflict only the smaller one loses its label;
//! after step 5 stops, components with exactly one labelled neighbour (an
//! island inside a part, the tip of a limb) take that neighbour's label
//! (`fill_single_neighbour`), and a component with no labelled neighbour at
//! all (a whole connected piece of the mesh) gets its initial label back.
//! An option outside the paper, [`PostProcessOptions::keep_largest_per_label`],
//! spares the largest component of every label from step 2.

use std::collections::{BTreeSet, VecDeque};

use modlat_mesh::{EdgeMap, TriMesh};

use crate::SegmentError;

/// Parameters of [`postprocess`], with the paper's defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostProcessOptions {
    /// Components with fewer vertices than this fraction of the target's
    /// vertices become unlabelled (paper: 5 %).
    pub small_fraction: f64,
    /// Components with more vertices than this fraction are fixed (paper: 15 %).
    pub large_fraction: f64,
    /// Labelled neighbours an unlabelled component needs to take a label
    /// during propagation (paper: two or more).
    pub min_labelled_neighbours: usize,
    /// After propagation stops, let components with a single labelled
    /// neighbour take its label (not in the paper, which leaves them open).
    pub fill_single_neighbour: bool,
    /// Spare the largest component of every label from step 2, so a part
    /// smaller than `small_fraction` (a finger, a leg) is not erased
    /// outright (not in the paper; off by default).
    pub keep_largest_per_label: bool,
}

impl Default for PostProcessOptions {
    fn default() -> Self {
        Self {
            small_fraction: 0.05,
            large_fraction: 0.15,
            min_labelled_neighbours: 2,
            fill_single_neighbour: true,
            keep_largest_per_label: false,
        }
    }
}

impl PostProcessOptions {
    /// Checks the ranges: `0 ≤ small ≤ large ≤ 1`, at least one neighbour.
    pub fn check(&self) -> Result<(), SegmentError> {
        if !(self.small_fraction.is_finite() && (0.0..=1.0).contains(&self.small_fraction)) {
            return Err(SegmentError::BadParameter {
                name: "small_fraction",
                value: self.small_fraction,
                range: "0 ≤ small_fraction ≤ 1",
            });
        }
        if !(self.large_fraction.is_finite() && (self.small_fraction..=1.0).contains(&self.large_fraction)) {
            return Err(SegmentError::BadParameter {
                name: "large_fraction",
                value: self.large_fraction,
                range: "small_fraction ≤ large_fraction ≤ 1",
            });
        }
        if self.min_labelled_neighbours == 0 {
            return Err(SegmentError::BadParameter {
                name: "min_labelled_neighbours",
                value: 0.0,
                range: "at least 1",
            });
        }
        Ok(())
    }
}

/// The connected components of a per-vertex labelling: maximal sets of
/// vertices of one label joined by mesh edges.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelComponents {
    /// Component of every vertex (|V|), numbered in order of first vertex.
    pub of_vertex: Vec<usize>,
    /// Label of every component.
    pub label: Vec<usize>,
    /// Vertex count of every component.
    pub size: Vec<usize>,
    /// Sorted neighbouring components of every component (sharing an edge).
    pub neighbours: Vec<Vec<usize>>,
}

impl LabelComponents {
    /// Number of components.
    pub fn len(&self) -> usize {
        self.label.len()
    }

    /// Whether there are none (only for a mesh without vertices).
    pub fn is_empty(&self) -> bool {
        self.label.is_empty()
    }
}

/// Components of `vertex_labels` on the vertex graph `neighbors` (entry `v`
/// lists the vertices sharing an edge with `v`, as
/// [`modlat_mesh::vertex_neighbors`] returns).
pub fn label_components(neighbors: &[Vec<usize>], vertex_labels: &[usize]) -> Result<LabelComponents, SegmentError> {
    let n = vertex_labels.len();
    if neighbors.len() != n {
        return Err(SegmentError::ShapeMismatch {
            what: "vertex adjacency (one list per labelled vertex)",
            expected: n,
            found: neighbors.len(),
        });
    }
    if let Some(&bad) = neighbors.iter().flatten().find(|&&u| u >= n) {
        return Err(SegmentError::ShapeMismatch {
            what: "a neighbour index below the vertex count",
            expected: n,
            found: bad,
        });
    }
    let mut of_vertex = vec![usize::MAX; n];
    let (mut label, mut size) = (Vec::new(), Vec::new());
    let mut queue = VecDeque::new();
    for start in 0..n {
        if of_vertex[start] != usize::MAX {
            continue;
        }
        let c = label.len();
        let l = vertex_labels[start];
        of_vertex[start] = c;
        queue.push_back(start);
        let mut count = 0;
        while let Some(v) = queue.pop_front() {
            count += 1;
            for &u in &neighbors[v] {
                if of_vertex[u] == usize::MAX && vertex_labels[u] == l {
                    of_vertex[u] = c;
                    queue.push_back(u);
                }
            }
        }
        label.push(l);
        size.push(count);
    }
    let mut sets = vec![BTreeSet::new(); label.len()];
    for (v, list) in neighbors.iter().enumerate() {
        for &u in list {
            let (a, b) = (of_vertex[v], of_vertex[u]);
            if a != b {
                sets[a].insert(b);
                sets[b].insert(a);
            }
        }
    }
    let neighbours = sets.into_iter().map(|s| s.into_iter().collect()).collect();
    Ok(LabelComponents { of_vertex, label, size, neighbours })
}

/// The part layout of a per-face segmentation: every unordered pair of
/// distinct labels `(a, b)`, `a < b`, carried by two faces that share an edge.
pub fn part_adjacency_of_faces(
    mesh: &TriMesh,
    face_labels: &[usize],
) -> Result<BTreeSet<(usize, usize)>, SegmentError> {
    if face_labels.len() != mesh.n_faces() {
        return Err(SegmentError::ShapeMismatch {
            what: "face labels (one per face)",
            expected: mesh.n_faces(),
            found: face_labels.len(),
        });
    }
    let mut pairs = BTreeSet::new();
    for (_, faces) in EdgeMap::from_faces(mesh.faces()).iter() {
        for (i, &f) in faces.iter().enumerate() {
            for &g in &faces[i + 1..] {
                let (a, b) = (face_labels[f], face_labels[g]);
                if a != b {
                    pairs.insert((a.min(b), a.max(b)));
                }
            }
        }
    }
    Ok(pairs)
}

/// Step 2: the label of every component, `None` for those with fewer than
/// `small_fraction · |V|` vertices.
pub fn unlabel_small(components: &LabelComponents, small_fraction: f64) -> Vec<Option<usize>> {
    let n: usize = components.size.iter().sum();
    let limit = small_fraction * n as f64;
    components.label.iter().zip(&components.size).map(|(&l, &s)| ((s as f64) >= limit).then_some(l)).collect()
}

/// Which components are the largest of their label (ties by smaller index):
/// the ones [`PostProcessOptions::keep_largest_per_label`] spares from step 2.
pub fn largest_of_each_label(components: &LabelComponents) -> Vec<bool> {
    let mut best: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
    for c in 0..components.len() {
        let e = best.entry(components.label[c]).or_insert(c);
        if components.size[c] > components.size[*e] {
            *e = c;
        }
    }
    let mut out = vec![false; components.len()];
    for &c in best.values() {
        out[c] = true;
    }
    out
}

/// Step 3: which components are fixed, those with more than
/// `large_fraction · |V|` vertices.
pub fn fixed_components(components: &LabelComponents, large_fraction: f64) -> Vec<bool> {
    let n: usize = components.size.iter().sum();
    let limit = large_fraction * n as f64;
    components.size.iter().map(|&s| (s as f64) > limit).collect()
}

/// Step 4: unlabels every labelled, non-fixed component next to a labelled
/// component whose label `allowed` never pairs with its own. Components are
/// visited from the smallest up (ties by index) against the labels at that
/// moment. Returns the components unlabelled.
pub fn unlabel_violations(
    components: &LabelComponents,
    labels: &mut [Option<usize>],
    fixed: &[bool],
    allowed: &BTreeSet<(usize, usize)>,
) -> Vec<usize> {
    let mut order: Vec<usize> = (0..components.len()).collect();
    order.sort_by_key(|&c| (components.size[c], c));
    let mut unlabelled = Vec::new();
    for c in order {
        let Some(l) = labels[c] else { continue };
        if fixed[c] {
            continue;
        }
        let violates = components.neighbours[c].iter().any(|&d| match labels[d] {
            Some(m) if m != l => !allowed.contains(&(l.min(m), l.max(m))),
            _ => false,
        });
        if violates {
            labels[c] = None;
            unlabelled.push(c);
        }
    }
    unlabelled
}

/// Step 5: repeatedly, every unlabelled component with at least
/// `min_neighbours` labelled neighbours takes the label of the largest of
/// them (ties by smaller index); all components of one round decide on the
/// labels of the round before. Stops when a round changes nothing. Returns
/// the number of components labelled.
pub fn propagate(components: &LabelComponents, labels: &mut [Option<usize>], min_neighbours: usize) -> usize {
    let mut labelled = 0;
    loop {
        let mut round = Vec::new();
        for c in 0..components.len() {
            if labels[c].is_some() {
                continue;
            }
            let around: Vec<usize> =
                components.neighbours[c].iter().copied().filter(|&d| labels[d].is_some()).collect();
            if around.len() < min_neighbours.max(1) {
                continue;
            }
            let best =
                around.iter().copied().max_by(|&a, &b| components.size[a].cmp(&components.size[b]).then(b.cmp(&a)));
            if let Some(d) = best {
                round.push((c, labels[d]));
            }
        }
        if round.is_empty() {
            return labelled;
        }
        labelled += round.len();
        for (c, l) in round {
            labels[c] = l;
        }
    }
}

/// What [`postprocess`] did, in components.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct PostProcessReport {
    /// Components of the initial labelling.
    pub components: usize,
    /// Unlabelled for being small.
    pub small: usize,
    /// Fixed for being large.
    pub fixed: usize,
    /// Unlabelled for violating the source's part adjacencies.
    pub violations: usize,
    /// Labelled by propagation from two or more neighbours.
    pub propagated: usize,
    /// Labelled from their single labelled neighbour afterwards.
    pub single_neighbour: usize,
    /// Left without labelled neighbours, given their initial label back.
    pub restored: usize,
    /// Vertices whose label differs from the initial one.
    pub changed_vertices: usize,
}

/// The whole post-processing of §4.2 on the target: `initial` is the
/// per-vertex argmax labelling, `neighbors` the target's vertex adjacency and
/// `allowed` the source's part adjacencies. Returns the final per-vertex
/// labels (every vertex labelled) and the report.
pub fn postprocess(
    neighbors: &[Vec<usize>],
    initial: &[usize],
    allowed: &BTreeSet<(usize, usize)>,
    options: &PostProcessOptions,
) -> Result<(Vec<usize>, PostProcessReport), SegmentError> {
    options.check()?;
    let components = label_components(neighbors, initial)?;
    let mut labels = unlabel_small(&components, options.small_fraction);
    if options.keep_largest_per_label {
        for (c, keep) in largest_of_each_label(&components).into_iter().enumerate() {
            if keep {
                labels[c] = Some(components.label[c]);
            }
        }
    }
    let small = labels.iter().filter(|l| l.is_none()).count();
    let fixed = fixed_components(&components, options.large_fraction);
    let violations = unlabel_violations(&components, &mut labels, &fixed, allowed).len();
    let propagated = propagate(&components, &mut labels, options.min_labelled_neighbours);
    let single_neighbour = if options.fill_single_neighbour { propagate(&components, &mut labels, 1) } else { 0 };
    let mut restored = 0;
    let final_of_component: Vec<usize> = labels
        .iter()
        .zip(&components.label)
        .map(|(l, &init)| {
            l.unwrap_or_else(|| {
                restored += 1;
                init
            })
        })
        .collect();
    let out: Vec<usize> = components.of_vertex.iter().map(|&c| final_of_component[c]).collect();
    let changed_vertices = out.iter().zip(initial).filter(|(a, b)| a != b).count();
    let report = PostProcessReport {
        components: components.len(),
        small,
        fixed: fixed.iter().filter(|&&f| f).count(),
        violations,
        propagated,
        single_neighbour,
        restored,
        changed_vertices,
    };
    Ok((out, report))
}

/// A cleanup outside the paper: every label keeps only its largest
/// connected component ([`largest_of_each_label`]); every other component is
/// unlabelled and takes, by [`propagate`] with one labelled neighbour, the
/// label of its largest labelled neighbour. A component with no labelled
/// neighbour at all (a whole connected piece of the mesh) keeps its initial
/// label. No label present in `initial` disappears, and no label is split.
/// Returns the per-vertex labels and the number of vertices relabelled.
pub fn largest_components_only(
    neighbors: &[Vec<usize>],
    initial: &[usize],
) -> Result<(Vec<usize>, usize), SegmentError> {
    let components = label_components(neighbors, initial)?;
    let keep = largest_of_each_label(&components);
    let mut labels: Vec<Option<usize>> = components.label.iter().zip(&keep).map(|(&l, &k)| k.then_some(l)).collect();
    propagate(&components, &mut labels, 1);
    let out: Vec<usize> = components.of_vertex.iter().map(|&c| labels[c].unwrap_or(components.label[c])).collect();
    let changed = out.iter().zip(initial).filter(|(a, b)| a != b).count();
    Ok((out, changed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::banded_cylinder;
    use crate::vertex_to_face_labels;
    use modlat_mesh::vertex_neighbors;

    /// The banded cylinder of 3 bands (496 vertices: 5 % = 24.8, 15 % = 74.4)
    /// with the vertices of rings `rings` and angular steps `0..around` set to `label`.
    fn patched(rings: std::ops::Range<usize>, around: usize, label: usize) -> (TriMesh, Vec<usize>, Vec<usize>) {
        let (mesh, bands) = banded_cylinder(3);
        let mut labels = bands.clone();
        for r in rings {
            for a in 0..around {
                labels[r * 16 + a] = label;
            }
        }
        (mesh, bands, labels)
    }

    fn layout() -> BTreeSet<(usize, usize)> {
        [(0, 1), (1, 2)].into_iter().collect()
    }

    #[test]
    fn the_source_layout_of_bands_is_a_chain() {
        let (mesh, bands) = banded_cylinder(3);
        let faces = vertex_to_face_labels(&mesh, &bands).unwrap();
        assert_eq!(part_adjacency_of_faces(&mesh, &faces).unwrap(), layout());
    }

    #[test]
    fn components_split_a_label_in_two_and_know_their_neighbours() {
        // Label 2 on 8 vertices inside band 0: components band 0 (152), the
        // patch (8), band 1 (160), band 2 (176).
        let (mesh, _, labels) = patched(4..6, 4, 2);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let c = label_components(&nb, &labels).unwrap();
        assert_eq!(c.len(), 4);
        assert_eq!(c.label, vec![0, 2, 1, 2]);
        assert_eq!(c.size, vec![152, 8, 160, 176]);
        assert_eq!(c.neighbours, vec![vec![1, 2], vec![0], vec![0, 3], vec![2]]);
        let patch = c.of_vertex[4 * 16];
        assert_eq!(patch, 1);
    }

    #[test]
    fn small_and_large_follow_the_fractions() {
        let (mesh, _, labels) = patched(4..6, 4, 2);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let c = label_components(&nb, &labels).unwrap();
        // 8 < 24.8: unlabelled; the bands (≥ 152 > 74.4) are fixed.
        assert_eq!(unlabel_small(&c, 0.05), vec![Some(0), None, Some(1), Some(2)]);
        assert_eq!(fixed_components(&c, 0.15), vec![true, false, true, true]);
        // At 34 % only band 2 (176 / 496 = 35.5 %) is large.
        assert_eq!(fixed_components(&c, 0.34), vec![false, false, false, true]);
    }

    #[test]
    fn a_small_island_goes_back_to_the_part_around_it() {
        let (mesh, bands, labels) = patched(4..6, 4, 2);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let (out, report) = postprocess(&nb, &labels, &layout(), &PostProcessOptions::default()).unwrap();
        assert_eq!(out, bands);
        assert_eq!((report.components, report.small, report.fixed), (4, 1, 3));
        // One labelled neighbour: not enough for the paper's rule, filled afterwards.
        assert_eq!((report.propagated, report.single_neighbour, report.changed_vertices), (0, 1, 8));
    }

    #[test]
    fn a_medium_component_breaking_the_layout_takes_the_larger_neighbour() {
        // Label 2 on rings 7..12 (0..8 around) = 40 vertices, medium; it
        // touches band 0 (136 left) and band 1 (144 left). 0–2 never touch on
        // the source: violation, then band 1 (the larger) wins.
        let (mesh, bands, labels) = patched(7..12, 8, 2);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let c = label_components(&nb, &labels).unwrap();
        assert_eq!(c.size, vec![136, 40, 144, 176]);
        let (out, report) = postprocess(&nb, &labels, &layout(), &PostProcessOptions::default()).unwrap();
        assert_eq!((report.violations, report.propagated), (1, 1));
        for v in 0..mesh.n_vertices() {
            let want = if labels[v] == 2 && bands[v] != 2 { 1 } else { bands[v] };
            assert_eq!(out[v], want, "vertex {v}");
        }
        // When the source has 0 next to 2, the component is consistent and stays.
        let anything: BTreeSet<_> = [(0, 1), (1, 2), (0, 2)].into_iter().collect();
        let (kept, report) = postprocess(&nb, &labels, &anything, &PostProcessOptions::default()).unwrap();
        assert_eq!((kept, report.violations), (labels.clone(), 0));
    }

    #[test]
    fn large_components_are_kept_even_against_the_layout() {
        // No pair is allowed at all, yet every band is above 15 %: nothing changes.
        let (mesh, bands) = banded_cylinder(3);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let (out, report) = postprocess(&nb, &bands, &BTreeSet::new(), &PostProcessOptions::default()).unwrap();
        assert_eq!((out, report.violations, report.fixed), (bands, 0, 3));
    }

    #[test]
    fn without_filling_an_enclosed_violator_gets_its_initial_label_back() {
        // 40 vertices of label 2 inside band 0 only: one labelled neighbour.
        let (mesh, bands, labels) = patched(2..7, 8, 2);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let strict = PostProcessOptions { fill_single_neighbour: false, ..PostProcessOptions::default() };
        let (out, report) = postprocess(&nb, &labels, &layout(), &strict).unwrap();
        assert_eq!((report.violations, report.propagated, report.restored), (1, 0, 1));
        assert_eq!(out, labels);
        let (filled, _) = postprocess(&nb, &labels, &layout(), &PostProcessOptions::default()).unwrap();
        assert_eq!(filled, bands);
    }

    #[test]
    fn propagation_needs_the_asked_number_of_labelled_neighbours() {
        // Components 0 (size 5) — 1 (unlabelled) — 2 (size 9): a chain.
        let c = LabelComponents {
            of_vertex: vec![],
            label: vec![0, 1, 2],
            size: vec![5, 1, 9],
            neighbours: vec![vec![1], vec![0, 2], vec![1]],
        };
        let mut labels = vec![Some(0), None, Some(2)];
        assert_eq!(propagate(&c, &mut labels, 3), 0);
        assert_eq!(propagate(&c, &mut labels, 2), 1);
        assert_eq!(labels[1], Some(2));
    }

    #[test]
    fn keeping_the_largest_of_each_label_spares_a_sole_small_part() {
        // Label 2 only as an 8-vertex island: the paper's rule erases label 2,
        // the option keeps it (it breaks no adjacency when 0–2 are allowed).
        let (mesh, _, labels) = patched(4..6, 4, 7);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let c = label_components(&nb, &labels).unwrap();
        assert_eq!(largest_of_each_label(&c), vec![true, true, true, true]);
        let allowed: BTreeSet<_> = [(0, 1), (1, 2), (0, 7)].into_iter().collect();
        let paper = postprocess(&nb, &labels, &allowed, &PostProcessOptions::default()).unwrap().0;
        assert!(!paper.contains(&7));
        let keep = PostProcessOptions { keep_largest_per_label: true, ..PostProcessOptions::default() };
        let (kept, report) = postprocess(&nb, &labels, &allowed, &keep).unwrap();
        assert_eq!((kept, report.small), (labels, 0));
    }

    #[test]
    fn bad_fractions_are_refused() {
        let o = PostProcessOptions { small_fraction: 0.2, large_fraction: 0.1, ..Default::default() };
        assert!(matches!(o.check(), Err(SegmentError::BadParameter { name: "large_fraction", .. })));
        let o = PostProcessOptions { small_fraction: f64::NAN, ..Default::default() };
        assert!(o.check().is_err());
    }

    #[test]
    fn only_the_largest_component_of_each_label_survives() {
        // Two islands of label 2 inside band 0 (8 and 4 vertices) and one of
        // label 0 inside band 2 (6 vertices): every island goes back to the
        // band around it; no label is lost.
        let (mesh, bands) = banded_cylinder(3);
        let mut labels = bands.clone();
        for v in [4 * 16, 4 * 16 + 1, 4 * 16 + 2, 4 * 16 + 3, 5 * 16, 5 * 16 + 1, 5 * 16 + 2, 5 * 16 + 3] {
            labels[v] = 2;
        }
        for v in [7 * 16 + 8, 7 * 16 + 9, 8 * 16 + 8, 8 * 16 + 9] {
            labels[v] = 2;
        }
        for v in [26 * 16 + 4, 26 * 16 + 5, 26 * 16 + 6, 27 * 16 + 4, 27 * 16 + 5, 27 * 16 + 6] {
            labels[v] = 0;
        }
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        assert_eq!(label_components(&nb, &labels).unwrap().len(), 6);
        let (out, changed) = largest_components_only(&nb, &labels).unwrap();
        assert_eq!(out, bands);
        assert_eq!(changed, 18);
        // A label present only as a small island is kept (the paper's rule erases it).
        let (mesh, _, island) = patched(4..6, 4, 7);
        let nb = vertex_neighbors(mesh.n_vertices(), mesh.faces());
        let (out, changed) = largest_components_only(&nb, &island).unwrap();
        assert_eq!((out, changed), (island, 0));
    }
}
