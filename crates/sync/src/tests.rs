//! Analytic cases: consistent permutations (a fixed point), noisy
//! permutations (recovered), partial maps, bad input.

use super::*;

/// A deterministic linear congruential generator.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            p.swap(i, self.below(i + 1));
        }
        p
    }
}

/// Point a of shape i is universe point `perm[i][a]`; the true map i → j.
fn truth(perms: &[Vec<usize>], i: usize, j: usize) -> Vec<Option<usize>> {
    let m = perms[j].len();
    let mut inverse = vec![0; m];
    for (b, &u) in perms[j].iter().enumerate() {
        inverse[u] = b;
    }
    perms[i].iter().map(|&u| Some(inverse[u])).collect()
}

fn wrong_entries(s: &Synchronized, perms: &[Vec<usize>]) -> usize {
    let n = perms.len();
    let mut wrong = 0;
    for i in 0..n {
        for j in 0..n {
            if i != j {
                wrong += s.map(i, j).iter().zip(truth(perms, i, j)).filter(|(a, b)| *a != b).count();
            }
        }
    }
    wrong
}

#[test]
fn consistent_permutations_are_a_fixed_point() {
    let mut rng = Lcg(7);
    let perms: Vec<Vec<usize>> = (0..4).map(|_| rng.permutation(8)).collect();
    let mut p = SyncProblem::new(vec![8; 4]).unwrap();
    for i in 0..4 {
        for j in 0..4 {
            if i != j {
                p.add_map(i, j, &truth(&perms, i, j)).unwrap();
            }
        }
    }
    let s = p.solve(&SyncOptions::default()).unwrap();
    assert!(s.report.converged, "{:?}", s.report);
    assert_eq!(wrong_entries(&s, &perms), 0);
    // Z is the 0/1 matrix Y Yᵀ itself: every block a permutation matrix.
    for i in 0..4 {
        for j in 0..4 {
            let t = truth(&perms, i, j);
            let b = s.block(i, j);
            for a in 0..8 {
                for c in 0..8 {
                    let want = if t[a] == Some(c) { 1.0 } else { 0.0 };
                    assert!((b[(a, c)] - want).abs() < 1e-3, "block ({i},{j}) entry ({a},{c}) = {}", b[(a, c)]);
                }
            }
        }
    }
}

#[test]
fn noisy_permutations_are_recovered() {
    // 6 shapes of 10 points, every ordered pair given, 20% of each map's rows
    // sent to a random point: the consistent family wins the vote.
    let (n, m) = (6, 10);
    let mut rng = Lcg(42);
    let perms: Vec<Vec<usize>> = (0..n).map(|_| rng.permutation(m)).collect();
    let mut p = SyncProblem::new(vec![m; n]).unwrap();
    let mut corrupted = 0;
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let mut map = truth(&perms, i, j);
            for _ in 0..m / 5 {
                let a = rng.below(m);
                let b = rng.below(m);
                if map[a] != Some(b) {
                    corrupted += 1;
                }
                map[a] = Some(b);
            }
            p.add_map(i, j, &map).unwrap();
        }
    }
    assert!(corrupted > 40, "the input must be noisy ({corrupted} wrong entries)");
    let s = p.solve(&SyncOptions::default()).unwrap();
    assert_eq!(wrong_entries(&s, &perms), 0, "{:?}", s.report);
    // λ = ½ (the plain ℓ1 distance) ties a point's two votes when the two
    // directions of a pair disagree; the relaxation then leaves a few wrong.
    let half = p.solve(&SyncOptions { lambda: 0.5, ..Default::default() }).unwrap();
    assert!(wrong_entries(&half, &perms) <= 6, "{:?}", half.report);
}

#[test]
fn maps_of_a_spanning_tree_fill_in_the_missing_pairs() {
    // Only the chain 0 → 1 → 2 → 3 is given (no noise); the relaxation's
    // consistent solution composes the chain for the pairs never given.
    let mut rng = Lcg(3);
    let perms: Vec<Vec<usize>> = (0..4).map(|_| rng.permutation(6)).collect();
    let mut p = SyncProblem::new(vec![6; 4]).unwrap();
    for i in 0..3 {
        p.add_map(i, i + 1, &truth(&perms, i, i + 1)).unwrap();
    }
    let s = p.solve(&SyncOptions { lambda: 0.1, ..Default::default() }).unwrap();
    assert_eq!(s.map(0, 3), truth(&perms, 0, 3), "{:?}", s.report);
    assert_eq!(s.map(3, 1), truth(&perms, 3, 1));
}

#[test]
fn partial_maps_leave_unshared_points_unmatched() {
    // Shape 1 has 4 points, shapes 0 and 2 have 6; point k of every shape is
    // universe point k, so points 4 and 5 of shapes 0 and 2 have no image on 1.
    let mut p = SyncProblem::new(vec![6, 4, 6]).unwrap();
    let id =
        |m_from: usize, m_to: usize| -> Vec<Option<usize>> { (0..m_from).map(|a| (a < m_to).then_some(a)).collect() };
    p.add_map(0, 1, &id(6, 4)).unwrap();
    p.add_map(1, 2, &id(4, 6)).unwrap();
    p.add_map(0, 2, &id(6, 6)).unwrap();
    let s = p.solve(&SyncOptions { min_weight: 0.5, ..Default::default() }).unwrap();
    assert_eq!(s.map(0, 1), id(6, 4));
    assert_eq!(s.map(2, 1), id(6, 4));
    assert_eq!(s.map(0, 2), id(6, 6));
    assert_eq!(s.map(1, 0), id(4, 6));
}

#[test]
fn bad_input_is_an_error() {
    assert!(matches!(SyncProblem::new(vec![3]), Err(SyncError::Empty { .. })));
    assert!(matches!(SyncProblem::new(vec![3, 0]), Err(SyncError::Empty { .. })));
    assert!(matches!(SyncProblem::new(vec![5000, 5000]), Err(SyncError::TooLarge { .. })));
    let mut p = SyncProblem::new(vec![3, 2]).unwrap();
    assert!(matches!(p.add_map(0, 0, &[None; 3]), Err(SyncError::SelfMap { shape: 0 })));
    assert!(matches!(p.add_map(0, 2, &[None; 3]), Err(SyncError::ShapeOutOfRange { shape: 2, .. })));
    assert!(matches!(p.add_map(0, 1, &[None; 2]), Err(SyncError::MapLength { expected: 3, found: 2, .. })));
    assert!(matches!(
        p.add_map(0, 1, &[Some(0), Some(2), None]),
        Err(SyncError::ImageOutOfRange { point: 1, image: 2, .. })
    ));
    for o in [
        SyncOptions { lambda: 1.0, ..Default::default() },
        SyncOptions { rho: 0.0, ..Default::default() },
        SyncOptions { tolerance: f64::NAN, ..Default::default() },
        SyncOptions { max_iterations: 0, ..Default::default() },
        SyncOptions { min_weight: 1.0, ..Default::default() },
        SyncOptions { threads: 0, ..Default::default() },
    ] {
        assert!(matches!(p.solve(&o), Err(SyncError::BadOption { .. })), "{o:?}");
    }
}
