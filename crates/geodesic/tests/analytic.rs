//! Geodesic distances against analytic truth: the flat grid (Euclidean
//! distance, and the exact edge-path length of its triangulation) and the
//! unit sphere (great-circle arcs).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use modlat_geodesic::{EdgeGraph, GeodesicError, HeatOptions, HeatSolver, dijkstra, heat_distances};
use modlat_mesh::primitives::{grid, icosphere};

fn arc(p: [f64; 3], q: [f64; 3]) -> f64 {
    (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]).clamp(-1.0, 1.0).acos()
}

#[test]
fn grid_edge_paths_have_the_hand_computed_length() {
    // Squares of side h cut along (i, j)–(i+1, j+1): from the corner, a
    // vertex (i, j) is reached by min(i, j) diagonals and |i − j| axis steps.
    let (n, h) = (12, 0.5);
    let mesh = grid(n, n, n as f64 * h, n as f64 * h);
    let d = EdgeGraph::new(&mesh).distances(0).unwrap();
    for j in 0..=n {
        for i in 0..=n {
            let (lo, hi) = (i.min(j) as f64, i.max(j) as f64);
            let want = h * (lo * 2f64.sqrt() + (hi - lo));
            let got = d[i + j * (n + 1)];
            assert!((got - want).abs() < 1e-12, "({i}, {j}): {got} vs {want}");
            // An edge path is never shorter than the straight line.
            let euclid = h * ((i * i + j * j) as f64).sqrt();
            assert!(got >= euclid - 1e-12);
        }
    }
}

#[test]
fn heat_method_on_a_grid_is_euclidean_within_tolerance() {
    let n = 40;
    let mesh = grid(n, n, 1.0, 1.0);
    let centre = n / 2 + (n / 2) * (n + 1);
    let d = heat_distances(&mesh, &[centre], &HeatOptions::default()).unwrap();
    assert_eq!(d[centre], 0.0);
    let c = mesh.positions()[centre];
    let (mut sum, mut count, mut worst) = (0.0, 0, 0.0f64);
    for (v, p) in mesh.positions().iter().enumerate() {
        let euclid = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt();
        // Away from the source's one-ring, where relative errors are defined.
        if euclid > 0.1 {
            let rel = (d[v] - euclid).abs() / euclid;
            sum += rel;
            count += 1;
            worst = worst.max(rel);
        }
    }
    let mean = sum / count as f64;
    assert!(mean < 0.03, "mean relative error {mean}");
    assert!(worst < 0.10, "worst relative error {worst}");
}

#[test]
fn heat_method_on_the_sphere_follows_great_circles() {
    for (level, tol) in [(3usize, 0.02), (4, 0.01)] {
        let mesh = icosphere(level);
        let solver = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
        let source = 0;
        let d = solver.distances(&[source]).unwrap();
        assert_eq!(d[source], 0.0);
        let p0 = mesh.positions()[source];
        let err: f64 = mesh.positions().iter().zip(&d).map(|(p, &g)| (g - arc(p0, *p)).abs()).sum::<f64>()
            / mesh.n_vertices() as f64;
        // Mean absolute error relative to the largest distance, π.
        assert!(err / std::f64::consts::PI < tol, "level {level}: mean error {err}");
    }
}

#[test]
fn dijkstra_on_the_sphere_bounds_great_circles_within_the_metrication_error() {
    let mut excess = Vec::new();
    for level in [2usize, 3, 4] {
        let mesh = icosphere(level);
        let d = dijkstra(&mesh, &[0]).unwrap();
        let p0 = mesh.positions()[0];
        // Edges are chords: 2 sin(θ/2) ≥ θ (1 − θ²/24), θ the longest edge's angle.
        let graph_theta = mesh
            .faces()
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| arc(mesh.positions()[a], mesh.positions()[b]))
            .fold(0.0f64, f64::max);
        let factor = 1.0 - graph_theta * graph_theta / 24.0;
        let mut rel = 0.0;
        for (v, p) in mesh.positions().iter().enumerate().skip(1) {
            let truth = arc(p0, *p);
            assert!(d[v] >= factor * truth - 1e-12, "level {level} vertex {v}: {} < {truth}", d[v]);
            rel += (d[v] - truth) / truth;
        }
        excess.push(rel / (mesh.n_vertices() - 1) as f64);
    }
    // On a regular triangulation edge paths zig-zag at every scale: the
    // relative excess (metrication error) does not vanish under refinement,
    // it settles at a few percent.
    for e in &excess {
        assert!(*e > 0.0 && *e < 0.1, "{excess:?}");
    }
    assert!((excess[2] - excess[1]).abs() < 0.01, "{excess:?}");
}

#[test]
fn distances_are_symmetric_and_zero_at_the_source() {
    let mesh = icosphere(3);
    let graph = EdgeGraph::new(&mesh);
    let heat = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
    let sources = [0usize, 17, 200, 555];
    let graph_each = graph.distances_from_each(&sources).unwrap();
    let heat_each = heat.distances_from_each(&sources).unwrap();
    for (a, &sa) in sources.iter().enumerate() {
        assert_eq!(graph_each[(sa, a)], 0.0);
        assert_eq!(heat_each[(sa, a)], 0.0);
        for (b, &sb) in sources.iter().enumerate() {
            // The same path summed in the other order: equal up to rounding.
            assert!((graph_each[(sb, a)] - graph_each[(sa, b)]).abs() < 1e-12, "Dijkstra is symmetric");
            let asym = (heat_each[(sb, a)] - heat_each[(sa, b)]).abs();
            assert!(asym < 0.02 * std::f64::consts::PI, "heat asymmetry {asym} between {sa} and {sb}");
        }
        // A column of the batch equals the single-source answer.
        let single = heat.distances(&[sa]).unwrap();
        for v in 0..mesh.n_vertices() {
            assert!((single[v] - heat_each[(v, a)]).abs() < 1e-9);
        }
    }
}

#[test]
fn a_set_of_sources_gives_the_nearest_one_and_early_stops_agree() {
    let mesh = icosphere(3);
    let graph = EdgeGraph::new(&mesh);
    let sources = [3usize, 90, 400];
    let set = graph.distances_from_set(&sources).unwrap();
    let each = graph.distances_from_each(&sources).unwrap();
    for v in 0..mesh.n_vertices() {
        let min = (0..sources.len()).map(|l| each[(v, l)]).fold(f64::INFINITY, f64::min);
        assert_eq!(set[v], min);
    }
    let full = graph.distances(90).unwrap();
    let targets = [91usize, 5, 90, 300];
    let some = graph.distances_to(90, &targets).unwrap();
    for (t, d) in targets.iter().zip(&some) {
        assert_eq!(*d, full[*t]);
    }
    // The heat method's set distance is close to the minimum of its singles.
    let heat = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
    let hset = heat.distances(&sources).unwrap();
    let worst = (0..mesh.n_vertices()).map(|v| (hset[v] - set[v].min(10.0)).abs()).fold(0.0f64, f64::max);
    assert!(worst < 0.25, "{worst}");
}

#[test]
fn bad_input_is_named() {
    let mesh = icosphere(1);
    let graph = EdgeGraph::new(&mesh);
    let n = mesh.n_vertices();
    assert!(matches!(
        graph.distances(n),
        Err(GeodesicError::VertexOutOfRange { vertex, n_vertices, .. }) if vertex == n && n_vertices == n
    ));
    assert!(matches!(graph.distances_from_set(&[]), Err(GeodesicError::NoSources)));
    assert!(matches!(graph.distances_to(0, &[n + 3]), Err(GeodesicError::VertexOutOfRange { .. })));
    let heat = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
    assert!(matches!(heat.distances(&[]), Err(GeodesicError::NoSources)));
    let bad = HeatOptions { time_factor: -1.0, ..HeatOptions::default() };
    assert!(matches!(HeatSolver::new(&mesh, &bad), Err(GeodesicError::BadParameter { .. })));
}

#[test]
fn many_sources_in_parallel_blocks_equal_one_at_a_time() {
    // More sources than one block: every column equals the one-source solve.
    let mesh = icosphere(2);
    let heat = HeatSolver::new(&mesh, &HeatOptions::default()).unwrap();
    let sources: Vec<usize> = (0..2 * HeatSolver::BLOCK + 3).map(|i| (i * 37) % mesh.n_vertices()).collect();
    let each = heat.distances_from_each(&sources).unwrap();
    assert_eq!((each.nrows(), each.ncols()), (mesh.n_vertices(), sources.len()));
    for (a, &s) in sources.iter().enumerate() {
        let single = heat.distances(&[s]).unwrap();
        for v in 0..mesh.n_vertices() {
            assert!((single[v] - each[(v, a)]).abs() < 1e-9, "source {s}, vertex {v}");
        }
    }
    assert!(heat.distances_from_each(&[]).is_err());
    assert!(heat.distances_from_each(&[mesh.n_vertices()]).is_err());
}
