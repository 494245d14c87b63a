//! Tests of the latent crate.
// Tests of modules, transport, storage and collections on synthetic shapes:
//! a grid of points warped smoothly, with Gaussian-bump descriptors at several
//! scales around fixed centres (vertex v of every shape corresponds to vertex v).

use faer::Mat;
use modlat_deembed::{LevenbergMarquardt, SolverOptions, Termination};
use modlat_dictionary::{DictionaryError, min_max_normalize};
use modlat_embedding::{DiffusionOptions, EmbeddingError};
use proptest::prelude::*;

use crate::{
    Collection, LatentError, ModuleOptions, ShapeModule, TransportMode, TransportOptions, Transporter,
    cycle_consistency,
};

const SIDE: usize = 16;
const CENTRES: [[f64; 2]; 3] = [[0.2, 0.3], [0.7, 0.6], [0.45, 0.85]];

fn scales(n: usize) -> Vec<f64> {
    (0..n).map(|i| 2.0 * 1.35f64.powi(i as i32)).collect()
}

/// Warped grid positions of the |V| = SIDE² vertices.
fn points(warp: f64, phase: f64) -> Vec<[f64; 2]> {
    (0..SIDE * SIDE)
        .map(|v| {
            let (x, y) = ((v % SIDE) as f64 / (SIDE - 1) as f64, (v / SIDE) as f64 / (SIDE - 1) as f64);
            [x + warp * (3.0 * y + phase).sin() * 0.05, y + warp * (2.0 * x - phase).cos() * 0.05]
        })
        .collect()
}

/// Columns: every centre at every scale, |V| × (3·len(ts)).
fn bumps(p: &[[f64; 2]], ts: &[f64]) -> Mat<f64> {
    Mat::from_fn(p.len(), CENTRES.len() * ts.len(), |v, j| {
        let (c, t) = (CENTRES[j % CENTRES.len()], ts[j / CENTRES.len()]);
        (-t * ((p[v][0] - c[0]).powi(2) + (p[v][1] - c[1]).powi(2))).exp()
    })
}

fn options() -> ModuleOptions {
    ModuleOptions { embedding: DiffusionOptions { k: 4, ..Default::default() }, ..Default::default() }
}

fn module(name: &str, warp: f64, phase: f64) -> (ShapeModule, Mat<f64>) {
    let f = bumps(&points(warp, phase), &scales(8));
    let (m, _) = ShapeModule::build(name, "bumps:24", vec![], f.as_ref(), &options()).unwrap();
    (m, min_max_normalize(f.as_ref()).unwrap())
}

fn col(m: &Mat<f64>, j: usize) -> Vec<f64> {
    m.col_as_slice(j).to_vec()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

fn lm() -> LevenbergMarquardt {
    LevenbergMarquardt::default()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// L(f_i) = 1_i on every shape.
    #[test]
    fn latent_of_training_descriptor_is_unit_vector(warp in 0.0f64..1.5, phase in 0.0f64..3.0) {
        let (m, f) = module("s", warp, phase);
        for i in 0..m.n_descriptors() {
            let l = m.latent(&col(&f, i)).unwrap();
            for (j, v) in l.iter().enumerate() {
                prop_assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-8, "L(f_{})[{}] = {}", i, j, v);
            }
        }
    }

    /// e(f) is positive, finite and sums to 1 for any function on the shape.
    #[test]
    fn embedding_of_any_function_is_a_probability_vector(seed in 0u64..10_000) {
        let (m, _) = module("s", 0.7, 0.3);
        let f: Vec<f64> = (0..SIDE * SIDE).map(|v| (((v as u64 * 2654435761) ^ seed) % 1000) as f64 / 1000.0).collect();
        let e = m.embed(&f).unwrap();
        prop_assert!(e.iter().all(|x| x.is_finite() && *x >= 0.0));
        prop_assert!((e.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    /// A training descriptor walked along a random walk of ≥ 3 shapes arrives
    /// exactly where the direct transport puts it (its partner's decoding).
    #[test]
    fn cycle_consistency_on_random_walks(walk in proptest::collection::vec(0usize..4, 3..6), i in 0usize..24) {
        let shapes: Vec<(ShapeModule, Mat<f64>)> =
            (0..4).map(|s| module(&format!("s{s}"), 0.4 * s as f64, 0.5 * s as f64)).collect();
        let mods: Vec<&ShapeModule> = shapes.iter().map(|s| &s.0).collect();
        let f = Mat::from_fn(SIDE * SIDE, 1, |v, _| shapes[walk[0]].1[(v, i)]);
        let report = cycle_consistency(&mods, &walk, f.as_ref(), &lm(), &TransportOptions::default()).unwrap();
        prop_assert!(report.max_deviation() < 1e-9, "deviation {}", report.max_deviation());
    }

    /// Held-out functions (bumps at scales between the training scales) walked
    /// along a random walk: a training descriptor is exact at every hop, these
    /// are not. With `E_k⁺ E_k = I`, the target embedding reached at the last
    /// shape is the direct one plus `Σ_k E_last E_k⁺ ρ_k`, ρ_k the
    /// de-embedding residual vector at the k-th intermediate shape (appendix A),
    /// so the two differ by at most `Σ_k σ_max(E_last)/σ_min(E_k) ‖ρ_k‖`, with
    /// the ‖ρ_k‖ the solver reported.
    #[test]
    fn cycle_consistency_of_held_out_functions_within_the_residual_bound(walk in proptest::collection::vec(0usize..4, 3..6)) {
        let warp = |s: usize| (0.4 * s as f64, 0.5 * s as f64);
        let shapes: Vec<ShapeModule> = (0..4).map(|s| module(&format!("s{s}"), warp(s).0, warp(s).1).0).collect();
        let between: Vec<f64> = (0..7).map(|i| 2.0 * 1.35f64.powf(i as f64 + 0.5)).collect();
        let (w0, p0) = warp(walk[0]);
        let f = min_max_normalize(bumps(&points(w0, p0), &between).as_ref()).unwrap();
        let solver = lm();
        let last = &shapes[walk[walk.len() - 1]];
        let s_max = last.operator().singular_values()[0];
        let mut current = f.clone();
        let mut bound = vec![0.0; f.ncols()];
        for (h, pair) in walk.windows(2).enumerate() {
            let t = Transporter::new(&shapes[pair[0]], &shapes[pair[1]], &TransportOptions::default()).unwrap();
            prop_assert!(t.dropped().is_empty());
            if h + 2 == walk.len() {
                // The last hop: compare its target embeddings with the direct ones.
                let direct = Transporter::new(&shapes[walk[0]], last, &TransportOptions::default()).unwrap();
                for (j, &limit) in bound.iter().enumerate() {
                    let zw = t.target_embedding(current.col_as_slice(j)).unwrap();
                    let zd = direct.target_embedding(f.col_as_slice(j)).unwrap();
                    let gap = zw.iter().zip(&zd).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                    prop_assert!(gap <= limit * (1.0 + 1e-6) + 1e-11, "function {}: gap {} > bound {}", j, gap, limit);
                }
                break;
            }
            let (out, reports) = t.transport_batch(current.as_ref(), &solver).unwrap();
            let target = &shapes[pair[1]];
            let s_min = *target.operator().singular_values().last().unwrap();
            for (b, r) in bound.iter_mut().zip(&reports) {
                *b += s_max / s_min * r.residual;
            }
            current = out;
        }
        // The functions are held out: the hops are not all exact, so the bound is not vacuous.
        if walk.len() > 2 {
            prop_assert!(bound.iter().any(|b| *b > 0.0));
        }
    }
}

#[test]
fn training_descriptor_transports_to_its_partner() {
    let (a, fa) = module("a", 0.0, 0.0);
    let (b, fb) = module("b", 1.2, 0.4);
    let t = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    assert!(t.dropped().is_empty());
    for i in [0, 7, 23] {
        let out = t.transport(&col(&fa, i), &lm()).unwrap();
        assert_eq!(out.report.termination, Termination::ExactAtStart);
        assert_eq!(out.report.init_atom, i);
        // Within the target's own dictionary loss (plus rounding).
        let err = rel(&out.values, &col(&fb, i));
        assert!(err <= b.projection_loss()[i] + 1e-9, "descriptor {i}: {err} vs loss {}", b.projection_loss()[i]);
    }
}

#[test]
fn held_out_descriptor_beats_the_identity_map() {
    // Train on every other scale, test on the scales in between.
    let ts = scales(15);
    let train: Vec<f64> = ts.iter().copied().step_by(2).collect();
    let test: Vec<f64> = ts.iter().copied().skip(1).step_by(2).collect();
    let (pa, pb) = (points(0.0, 0.0), points(1.5, 0.9));
    let build = |p: &[[f64; 2]], name: &str| {
        ShapeModule::build(name, "bumps", vec![], bumps(p, &train).as_ref(), &options()).unwrap().0
    };
    let (a, b) = (build(&pa, "a"), build(&pb, "b"));
    let (ga, gb) = (
        min_max_normalize(bumps(&pa, &test).as_ref()).unwrap(),
        min_max_normalize(bumps(&pb, &test).as_ref()).unwrap(),
    );
    let t = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    let (out, reports) = t.transport_batch(ga.as_ref(), &lm()).unwrap();
    let exact = LevenbergMarquardt { options: SolverOptions { proximal: None, ..Default::default() } };
    let (mut ce, mut id) = (0.0, 0.0);
    for (j, report) in reports.iter().enumerate() {
        ce += rel(out.col_as_slice(j), &col(&gb, j)) / ga.ncols() as f64;
        id += rel(&col(&ga, j), &col(&gb, j)) / ga.ncols() as f64;
        // The batch path (one encode / decode product for all columns) is the
        // per-function path up to rounding of the products.
        let single = t.transport(&col(&ga, j), &lm()).unwrap();
        assert!(rel(&single.values, out.col_as_slice(j)) < 1e-9, "column {j}");
        assert_eq!(single.report.termination, report.termination);
        // The reported residual is that of the returned point, and the plain
        // least-squares solve (no proximal term) gets at least as close to z̃
        // as the coordinates of the true answer on the target, `U_bᵀ g_b`.
        let zt = t.target_embedding(&col(&ga, j)).unwrap();
        let dist = |c: &[f64]| {
            let e = b.embedding().embed(c).unwrap();
            e.iter().zip(&zt).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
        };
        assert!((dist(&single.coords) - single.report.residual).abs() <= 1e-12, "column {j}");
        let plain = t.transport(&col(&ga, j), &exact).unwrap();
        let truth = dist(&b.dictionary().encode(&col(&gb, j)).unwrap());
        assert!(
            plain.report.residual <= truth,
            "column {j}: residual {} above the truth's {truth}",
            plain.report.residual
        );
    }
    assert!(ce < 0.75 * id, "cross-error {ce} vs identity {id}");
}

#[test]
fn efficient_transport_agrees_with_plain() {
    let (a, _) = module("a", 0.0, 0.0);
    let (b, _) = module("b", 0.9, 1.0);
    let plain = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    let eff =
        Transporter::new(&a, &b, &TransportOptions { mode: TransportMode::Efficient, ..Default::default() }).unwrap();
    let g: Vec<f64> = points(0.0, 0.0).iter().map(|p| (3.0 * p[0]).sin() * p[1] + 0.5).collect();
    let (zp, ze) = (plain.target_embedding(&g).unwrap(), eff.target_embedding(&g).unwrap());
    assert!(rel(&ze, &zp) < 1e-8, "{}", rel(&ze, &zp));
    // Unit weights change nothing; a zero weight removes that descriptor's share.
    let w = TransportOptions { mode: TransportMode::Efficient, weights: Some(vec![1.0; 24]), ..Default::default() };
    let zw = Transporter::new(&a, &b, &w).unwrap().target_embedding(&g).unwrap();
    assert_eq!(zw, ze);
}

#[test]
fn order_of_training_descriptors_does_not_matter() {
    let ts = scales(8);
    let (pa, pb) = (points(0.0, 0.0), points(1.0, 0.5));
    let (fa, fb) = (bumps(&pa, &ts), bumps(&pb, &ts));
    let perm: Vec<usize> = (0..24).map(|j| (j * 7 + 3) % 24).collect();
    let permute = |f: &Mat<f64>| Mat::from_fn(f.nrows(), 24, |v, j| f[(v, perm[j])]);
    let g: Vec<f64> = pa.iter().map(|p| (-9.0 * ((p[0] - 0.5).powi(2) + (p[1] - 0.5).powi(2))).exp()).collect();
    let run = |fa: &Mat<f64>, fb: &Mat<f64>| {
        let a = ShapeModule::build("a", "s", vec![], fa.as_ref(), &options()).unwrap().0;
        let b = ShapeModule::build("b", "s", vec![], fb.as_ref(), &options()).unwrap().0;
        Transporter::new(&a, &b, &TransportOptions::default()).unwrap().transport(&g, &lm()).unwrap().values
    };
    let (x, y) = (run(&fa, &fb), run(&permute(&fa), &permute(&fb)));
    assert!(rel(&y, &x) < 1e-7, "{}", rel(&y, &x));
}

#[test]
fn duplicate_and_constant_descriptors_are_named_errors() {
    let p = points(0.3, 0.0);
    let mut f = bumps(&p, &scales(6));
    for v in 0..f.nrows() {
        f[(v, 9)] = f[(v, 4)];
    }
    let err = ShapeModule::build("d", "s", vec![], f.as_ref(), &options()).unwrap_err();
    assert!(matches!(err, LatentError::Embedding(EmbeddingError::DuplicateAtoms { first: 4, second: 9, .. })), "{err}");
    for v in 0..f.nrows() {
        f[(v, 2)] = 0.25;
    }
    let err = ShapeModule::build("d", "s", vec![], f.as_ref(), &options()).unwrap_err();
    assert!(matches!(err, LatentError::Dictionary(DictionaryError::ConstantDescriptor { column: 2, .. })), "{err}");
}

#[test]
fn save_load_round_trip_is_bit_exact() {
    let (a, fa) = module("a", 0.5, 0.2);
    let bytes = a.to_bytes();
    let back = ShapeModule::from_bytes(&bytes, Some("bumps:24")).unwrap();
    assert_eq!(back.to_bytes(), bytes);
    assert_eq!(back.name(), "a");
    assert_eq!(back.options(), a.options());
    let f = col(&fa, 5);
    let (l1, l2) = (a.latent(&f).unwrap(), back.latent(&f).unwrap());
    assert!(l1.iter().zip(&l2).all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn damaged_files_are_clear_errors() {
    let (a, _) = module("a", 0.5, 0.2);
    let bytes = a.to_bytes();
    let mut v2 = bytes.clone();
    v2[8] = 2;
    assert!(matches!(
        ShapeModule::from_bytes(&v2, None),
        Err(LatentError::UnsupportedVersion { found: 2, supported: 1 })
    ));
    assert!(matches!(ShapeModule::from_bytes(&bytes[..bytes.len() - 100], None), Err(LatentError::Truncated { .. })));
    assert!(matches!(ShapeModule::from_bytes(&bytes[..5], None), Err(LatentError::Truncated { .. })));
    let mut flipped = bytes.clone();
    let mid = bytes.len() / 2;
    flipped[mid] ^= 0x10;
    assert!(matches!(ShapeModule::from_bytes(&flipped, None), Err(LatentError::Checksum { .. })));
    assert!(matches!(ShapeModule::from_bytes(b"NOTAMODULEFILE..", None), Err(LatentError::BadMagic { .. })));
    assert!(matches!(ShapeModule::from_bytes(&bytes, Some("hks:50")), Err(LatentError::SpecMismatch { .. })));
}

#[test]
fn transport_refuses_modules_of_different_specs() {
    let (a, _) = module("a", 0.0, 0.0);
    let f = bumps(&points(0.2, 0.0), &scales(8));
    let (b, _) = ShapeModule::build("b", "other", vec![], f.as_ref(), &options()).unwrap();
    assert!(matches!(Transporter::new(&a, &b, &TransportOptions::default()), Err(LatentError::SpecMismatch { .. })));
}

#[test]
fn collection_adds_lists_and_loads_members() {
    let mut c = Collection::new("bumps:24", &options());
    let (a, _) = module("a", 0.0, 0.0);
    let (b, _) = module("b", 0.8, 0.1);
    c.add(&a, "synthetic a").unwrap();
    let (member_b, bytes_b) = c.add(&b, "synthetic b").unwrap();
    assert_eq!(member_b.file, "b.mlsm");
    assert!(matches!(c.add(&a, "again"), Err(LatentError::Collection { .. })));
    let reopened = Collection::from_json(&c.to_json()).unwrap();
    assert_eq!(reopened, c);
    let names: Vec<&str> = reopened.members().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["a", "b"]);
    assert_eq!(reopened.module_from_bytes("b", &bytes_b).unwrap().to_bytes(), b.to_bytes());
    assert!(reopened.module_from_bytes("a", &bytes_b).is_err());
    assert!(reopened.member("zz").is_err());
    let f = bumps(&points(0.2, 0.0), &scales(8));
    let (other, _) = ShapeModule::build("o", "other", vec![], f.as_ref(), &options()).unwrap();
    let mut c2 = reopened;
    assert!(matches!(c2.add(&other, "x"), Err(LatentError::SpecMismatch { .. })));
    assert!(Collection::from_json("{}").is_err());
}

/// The pair map of a kept set `K` written out: `Ẽ_K (E_K)⁺ z` (paper eq. 5).
fn pair_map_on(kept: &[usize], src: &ShapeModule, dst: &ShapeModule, z: &[f64]) -> Vec<f64> {
    let (e, et) = (src.embedding().matrix(), dst.embedding().matrix());
    let ek = Mat::from_fn(e.nrows(), kept.len(), |i, k| e[(i, kept[k])]);
    let etk = Mat::from_fn(et.nrows(), kept.len(), |i, k| et[(i, kept[k])]);
    let (p, _, rank) = crate::pseudo_inverse(ek.as_ref(), 1e-12, "test").unwrap();
    assert_eq!(rank, kept.len(), "the kept columns must be independent in E");
    let (_, _, rank_t) = crate::pseudo_inverse(etk.as_ref(), 1e-12, "test").unwrap();
    assert_eq!(rank_t, kept.len(), "the kept columns must be independent in Ẽ");
    let x = &etk * &p;
    (0..x.nrows()).map(|i| (0..x.ncols()).map(|j| x[(i, j)] * z[j]).sum()).collect()
}

fn pca_module(name: &str, warp: f64, phase: f64, dim: usize) -> ShapeModule {
    use modlat_embedding::{Embedding, PcaEmbedding, PcaOptions};
    let f = bumps(&points(warp, phase), &scales(8));
    let fit = move |atoms: faer::MatRef<'_, f64>| -> Result<Box<dyn Embedding>, LatentError> {
        Ok(Box::new(PcaEmbedding::fit(atoms, &PcaOptions { dim: Some(dim), ..Default::default() })?))
    };
    ShapeModule::build_with(name, "bumps:24", vec![], f.as_ref(), &options(), &fit).unwrap().0
}

#[test]
fn efficient_transport_with_rank_deficient_modules_is_the_pair_map_on_its_kept_set() {
    // PCA to 10 dimensions: E is 10 × 24, so each module keeps 10 descriptors of its own.
    let g: Vec<f64> = points(0.0, 0.0).iter().map(|p| (3.0 * p[0]).sin() * p[1] + 0.5).collect();
    let eff = TransportOptions { mode: TransportMode::Efficient, ..Default::default() };
    let (a, b, d) = (pca_module("a", 0.0, 0.0, 10), module("b", 0.9, 1.0).0, pca_module("d", 0.5, 0.3, 8));
    assert_eq!(a.independent_descriptors().len(), 10);
    assert_eq!(b.independent_descriptors().len(), 24, "the diffusion module is well conditioned");
    // Rank-deficient source, full target: the source's own set, its cached A_K⁺.
    let t = Transporter::new(&a, &b, &eff).unwrap();
    assert_eq!(t.kept(), a.independent_descriptors());
    assert_eq!(t.dropped().len(), 14);
    let z = a.embed(&g).unwrap();
    let want = pair_map_on(t.kept(), &a, &b, &z);
    assert!(rel(&t.target_embedding(&g).unwrap(), &want) < 1e-8);
    // Both rank-deficient: the intersection, A_S⁺ formed for the pair.
    let t = Transporter::new(&a, &d, &eff).unwrap();
    let both: Vec<usize> =
        a.independent_descriptors().iter().copied().filter(|j| d.independent_descriptors().contains(j)).collect();
    assert_eq!(t.kept(), both.as_slice());
    assert!(!both.is_empty() && both.len() <= 8);
    let want = pair_map_on(t.kept(), &a, &d, &z);
    assert!(rel(&t.target_embedding(&g).unwrap(), &want) < 1e-8);
    // The plain path's joint completion is the reference: on its own kept set it is the same formula.
    let plain = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    assert_eq!(plain.kept().len(), 10);
    let want = pair_map_on(plain.kept(), &a, &b, &z);
    assert!(rel(&plain.target_embedding(&g).unwrap(), &want) < 1e-8);
    // The cache survives the file round trip.
    let back = ShapeModule::from_bytes(&a.to_bytes(), None).unwrap();
    assert_eq!(back.independent_descriptors(), a.independent_descriptors());
    let t2 = Transporter::new(&back, &b, &eff).unwrap();
    assert!(
        rel(&t2.target_embedding(&g).unwrap(), &Transporter::new(&a, &b, &eff).unwrap().target_embedding(&g).unwrap())
            < 1e-12
    );
}

#[test]
fn fnv1a_matches_the_published_test_vectors_and_ignores_the_split() {
    // FNV-1a 64 of "", "a" and "foobar" (Fowler, Noll, Vo reference values).
    assert_eq!(crate::fnv1a(&[]), 0xcbf2_9ce4_8422_2325);
    assert_eq!(crate::fnv1a(&[b"a"]), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(crate::fnv1a(&[b"foobar"]), 0x8594_4171_f739_67e8);
    assert_eq!(crate::fnv1a(&[b"foo", b"", b"bar"]), crate::fnv1a(&[b"foobar"]));
}
