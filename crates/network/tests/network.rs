//! The latent bases against exact answers: members that are vertex
//! permutations (with eigenvector sign flips) of one path graph, whose true
//! maps are known; a failed map is the path's reflection (an isometry, the
//! left-right flip of a real pair).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use faer::Mat;
use modlat_network::{
    AddEdge, Edge, Embedded, Fixed, MemberShape, NetworkError, NetworkOptions, add, canonicalize, collection_map,
    edge_residuals, fmap_of_point_map, latent_basis, sync,
};

const N: usize = 60;
const K: usize = 14;

/// A 64-bit LCG for the test's permutations and signs.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

/// Member i: base vertex `perm[v]` sits at vertex v; eigenvector j multiplied by `signs[j]`.
struct Member {
    shape: MemberShape,
    /// For every vertex of the member, its base vertex.
    base_of: Vec<usize>,
}

fn member(seed: u64) -> Member {
    let mut rng = Lcg(seed);
    let mut base_of: Vec<usize> = (0..N).collect();
    for i in (1..N).rev() {
        let j = (rng.next() as usize) % (i + 1);
        base_of.swap(i, j);
    }
    let signs: Vec<f64> = (0..K).map(|j| if j > 0 && rng.next() % 2 == 1 { -1.0 } else { 1.0 }).collect();
    let evecs = Mat::from_fn(N, K, |v, j| {
        let x = std::f64::consts::PI * (base_of[v] as f64 + 0.5) / N as f64;
        let phi = if j == 0 { 1.0 } else { 2f64.sqrt() * (j as f64 * x).cos() };
        signs[j] * phi / (N as f64).sqrt()
    });
    let evals = (0..K).map(|j| (j * j) as f64).collect();
    // Positions along the path (so farthest-point samples and round trips are meaningful).
    let positions = (0..N).map(|v| [base_of[v] as f64, 0.0, 0.0]).collect();
    Member { shape: MemberShape::new(evecs, evals, vec![1.0; N], positions).unwrap(), base_of }
}

/// The true map a → b (vertex of a to the vertex of b at the same base vertex), or its reflection.
fn truth(a: &Member, b: &Member, flipped: bool) -> Vec<usize> {
    let mut vertex_of = vec![0; N];
    for (v, &base) in b.base_of.iter().enumerate() {
        vertex_of[base] = v;
    }
    a.base_of.iter().map(|&base| vertex_of[if flipped { N - 1 - base } else { base }]).collect()
}

fn options() -> NetworkOptions {
    NetworkOptions { k_start: 8, k_end: K, step: 3, samples: N, reweight: 2, ..Default::default() }
}

#[test]
fn exact_maps_give_a_consistent_basis_and_exact_collection_maps() {
    let members: Vec<Member> = (0..5).map(|i| member(100 + i)).collect();
    let shapes: Vec<&MemberShape> = members.iter().map(|m| &m.shape).collect();
    let edges: Vec<Edge> = [(1, 0), (2, 0), (2, 1), (3, 1), (3, 2), (4, 3), (4, 0)]
        .iter()
        .map(|&(a, b)| Edge { from: a, to: b, map: truth(&members[a], &members[b], false) })
        .collect();
    let synced = sync(&shapes, &edges, &options()).unwrap();
    assert!(synced.residuals.iter().all(|&r| r < 1e-8), "{:?}", synced.residuals);
    for a in 0..5 {
        for b in 0..5 {
            if a == b {
                continue;
            }
            let ea = Embedded::new(&members[a].shape, synced.bases[a].as_ref(), 0.0).unwrap();
            let eb = Embedded::new(&members[b].shape, synced.bases[b].as_ref(), 0.0).unwrap();
            let (m, _) = collection_map(&ea, &eb).unwrap();
            assert_eq!(m.map.images(), truth(&members[a], &members[b], false), "{a} -> {b}");
            assert!(m.cycle_error < 1e-12);
        }
    }
}

#[test]
fn a_flipped_map_is_outvoted_by_the_rest_of_the_graph() {
    let members: Vec<Member> = (0..6).map(|i| member(200 + i)).collect();
    let shapes: Vec<&MemberShape> = members.iter().map(|m| &m.shape).collect();
    let mut edges = Vec::new();
    for a in 0..6 {
        for b in 0..a {
            // The map 3 -> 1 is the reflection.
            let flipped = (a, b) == (3, 1);
            edges.push(Edge { from: a, to: b, map: truth(&members[a], &members[b], flipped) });
        }
    }
    let synced = sync(&shapes, &edges, &options()).unwrap();
    let bad = edges.iter().position(|e| (e.from, e.to) == (3, 1)).unwrap();
    assert!(synced.input_weights[bad] < 0.5, "{:?}", synced.input_weights);
    assert!(synced.input_weights.iter().enumerate().all(|(e, &w)| e == bad || w > synced.input_weights[bad]));
    let ea = Embedded::new(&members[3].shape, synced.bases[3].as_ref(), 0.0).unwrap();
    let eb = Embedded::new(&members[1].shape, synced.bases[1].as_ref(), 0.0).unwrap();
    let (m, _) = collection_map(&ea, &eb).unwrap();
    assert_eq!(m.map.images(), truth(&members[3], &members[1], false), "the flipped pair is corrected");
}

#[test]
fn an_added_member_outvotes_its_flipped_edge_and_maps_exactly() {
    let members: Vec<Member> = (0..6).map(|i| member(300 + i)).collect();
    let shapes: Vec<&MemberShape> = members[..5].iter().map(|m| &m.shape).collect();
    let mut edges = Vec::new();
    for a in 0..5 {
        for b in 0..a {
            edges.push(Edge { from: a, to: b, map: truth(&members[a], &members[b], false) });
        }
    }
    let synced = sync(&shapes, &edges, &options()).unwrap();
    let fixed: Vec<Fixed<'_>> =
        (0..5).map(|j| Fixed { shape: &members[j].shape, basis: synced.bases[j].as_ref() }).collect();
    // Member 5 with maps to 0, 2, 4; the one to 2 flipped.
    let new_edges: Vec<AddEdge> =
        [0, 2, 4].iter().map(|&b| AddEdge { to: b, map: truth(&members[5], &members[b], b == 2) }).collect();
    let added = add(&members[5].shape, &fixed, &new_edges, &options()).unwrap();
    assert_eq!(added.agreeing, 2);
    assert!(added.input_weights[1] < 0.1 && added.input_weights[0] > 0.5 && added.input_weights[2] > 0.5);
    let e5 = Embedded::new(&members[5].shape, added.basis.as_ref(), 0.0).unwrap();
    for b in 0..5 {
        let eb = Embedded::new(&members[b].shape, synced.bases[b].as_ref(), 0.0).unwrap();
        let (m, _) = collection_map(&e5, &eb).unwrap();
        assert_eq!(m.map.images(), truth(&members[5], &members[b], false), "5 -> {b}");
    }
}

#[test]
fn the_canonical_basis_does_not_depend_on_the_rotation_of_the_latent_space() {
    let members: Vec<Member> = (0..4).map(|i| member(400 + i)).collect();
    let pairs = [(1, 0), (2, 1), (3, 2), (3, 0)];
    let k = 10;
    let fmaps: Vec<Mat<f64>> = pairs
        .iter()
        .map(|&(a, b)| {
            fmap_of_point_map(&members[a].shape, &members[b].shape, &truth(&members[a], &members[b], false), k).unwrap()
        })
        .collect();
    let weights = vec![1.0; pairs.len()];
    // m = k: the whole consistent space (a smaller m would pick an arbitrary subspace of it).
    let y = latent_basis(4, k, k, &pairs, &fmaps, &weights).unwrap();
    assert!(edge_residuals(&pairs, &fmaps, &y).iter().all(|&r| r < 1e-8));
    // A rotation of the latent space (Givens rotations of column pairs).
    let mut rotated = y.clone();
    for yi in &mut rotated {
        for (p, q, t) in [(0usize, 3usize, 0.7f64), (2, 5, -1.1), (1, 7, 0.3)] {
            let (c, s) = (t.cos(), t.sin());
            for r in 0..k {
                let (u, v) = (yi[(r, p)], yi[(r, q)]);
                yi[(r, p)] = c * u - s * v;
                yi[(r, q)] = s * u + c * v;
            }
        }
    }
    let evals: Vec<Vec<f64>> = members.iter().map(|m| m.shape.evals.clone()).collect();
    let refs: Vec<&[f64]> = evals.iter().map(Vec::as_slice).collect();
    let (mut a, mut b) = (y, rotated);
    let la = canonicalize(&mut a, &refs).unwrap();
    let lb = canonicalize(&mut b, &refs).unwrap();
    for (x, z) in la.iter().zip(&lb) {
        assert!((x - z).abs() < 1e-8 * (1.0 + x.abs()));
    }
    // The limit shape of identical shapes has their eigenvalues (0, 1, 4, 9, …).
    for (j, l) in la.iter().enumerate() {
        assert!((l - (j * j) as f64).abs() < 1e-6, "{la:?}");
    }
    for (ya, yb) in a.iter().zip(&b) {
        for c in 0..k {
            for r in 0..k {
                assert!((ya[(r, c)] - yb[(r, c)]).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn a_graph_in_two_pieces_is_refused_naming_them() {
    let members: Vec<Member> = (0..4).map(|i| member(500 + i)).collect();
    let shapes: Vec<&MemberShape> = members.iter().map(|m| &m.shape).collect();
    let edges = vec![
        Edge { from: 1, to: 0, map: truth(&members[1], &members[0], false) },
        Edge { from: 3, to: 2, map: truth(&members[3], &members[2], false) },
    ];
    match sync(&shapes, &edges, &options()) {
        Err(NetworkError::Disconnected { components, example }) => {
            assert_eq!(components, 2);
            assert_eq!(example, vec![2, 3]);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_group_tied_to_the_rest_only_by_outvoted_maps_stays_in_one_latent_space() {
    // Two groups of four, every map within a group exact; between them three
    // maps (in no 3-cycle), one of them flipped. The first solve compromises,
    // so every map across the cut has a residual far above the exact ones and
    // the vote weighs all three far below the maps inside the groups; the two
    // good maps across the cut must still decide how the groups are aligned.
    // (The weighting rule of `weights::attach` is tested on its own there;
    // this graph is solved correctly with or without it.)
    let members: Vec<Member> = (0..8).map(|i| member(500 + i)).collect();
    let shapes: Vec<&MemberShape> = members.iter().map(|m| &m.shape).collect();
    let mut edges = Vec::new();
    for group in [0..4, 4..8] {
        for a in group.clone() {
            for b in group.start..a {
                edges.push(Edge { from: a, to: b, map: truth(&members[a], &members[b], false) });
            }
        }
    }
    for (a, b, flipped) in [(4, 0, false), (5, 1, false), (6, 2, true)] {
        edges.push(Edge { from: a, to: b, map: truth(&members[a], &members[b], flipped) });
    }
    let synced = sync(&shapes, &edges, &options()).unwrap();
    for (a, b) in [(7, 3), (6, 2), (0, 5), (2, 1), (4, 7)] {
        let ea = Embedded::new(&members[a].shape, synced.bases[a].as_ref(), 0.0).unwrap();
        let eb = Embedded::new(&members[b].shape, synced.bases[b].as_ref(), 0.0).unwrap();
        let (m, _) = collection_map(&ea, &eb).unwrap();
        assert_eq!(m.map.images(), truth(&members[a], &members[b], false), "{a} -> {b}");
    }
}
