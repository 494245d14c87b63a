//! The PCA / MDS / LLE baseline embeddings against independent truths:
//! distance preservation (PCA, classical MDS on Euclidean data), ordering
//! along a curve (LLE), the trait contract (E column i = e(c_i) exactly),
//! finite-difference Jacobians and state round trips.

#![allow(clippy::unwrap_used)] // tests: a panic is the failure report

use faer::Mat;
use modlat_embedding::{
    Embedding, EmbeddingError, LleEmbedding, LleOptions, MdsEmbedding, MdsOptions, PcaEmbedding, PcaOptions,
    embedding_from_state,
};
use proptest::prelude::*;

/// Deterministic, well-spread atoms in R^r (no duplicates).
fn atoms(r: usize, n: usize, seed: u64) -> Mat<f64> {
    Mat::from_fn(r, n, |k, j| {
        let t = (j as f64 + 0.5) / n as f64;
        ((k + 1) as f64 * 2.3 * t + 0.7 * k as f64 + (seed % 89) as f64 * 0.013).sin()
            + 0.07 * ((((j * 31 + k * 17) as u64) ^ seed) % 11) as f64
    })
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

fn col(m: &Mat<f64>, j: usize) -> Vec<f64> {
    m.col(j).iter().copied().collect()
}

fn all(atoms: &Mat<f64>) -> Vec<Box<dyn Embedding>> {
    vec![
        Box::new(PcaEmbedding::fit(atoms.as_ref(), &PcaOptions::default()).unwrap()),
        Box::new(MdsEmbedding::fit(atoms.as_ref(), &MdsOptions { dim: 3, ..Default::default() }).unwrap()),
        Box::new(LleEmbedding::fit(atoms.as_ref(), &LleOptions { dim: 3, k: 5, ..Default::default() }).unwrap()),
    ]
}

#[test]
fn embedding_matrix_columns_are_the_embedded_atoms() {
    let a = atoms(4, 15, 3);
    for emb in all(&a) {
        assert_eq!(emb.matrix().ncols(), 15);
        assert_eq!(emb.matrix().nrows(), emb.embed_dim());
        for j in 0..15 {
            let e = emb.embed(&col(&a, j)).unwrap();
            let m: Vec<f64> = emb.matrix().col(j).iter().copied().collect();
            assert_eq!(e, m, "{} column {j}", emb.kind());
        }
    }
}

#[test]
fn full_rank_pca_preserves_distances_in_the_span() {
    let a = atoms(5, 20, 1);
    let pca = PcaEmbedding::fit(a.as_ref(), &PcaOptions::default()).unwrap();
    assert_eq!(pca.embed_dim(), 5);
    let ea: Vec<Vec<f64>> = (0..20).map(|j| pca.embed(&col(&a, j)).unwrap()).collect();
    for i in 0..20 {
        for j in 0..20 {
            assert!((dist(&ea[i], &ea[j]) - dist(&col(&a, i), &col(&a, j))).abs() < 1e-10);
        }
    }
    // Truncation keeps the leading variance: a capped PCA is a projection (distances shrink).
    let pca2 = PcaEmbedding::fit(a.as_ref(), &PcaOptions { dim: Some(2), ..Default::default() }).unwrap();
    assert_eq!(pca2.embed_dim(), 2);
    let (x, y) = (pca2.embed(&col(&a, 0)).unwrap(), pca2.embed(&col(&a, 7)).unwrap());
    assert!(dist(&x, &y) <= dist(&col(&a, 0), &col(&a, 7)) + 1e-12);
}

#[test]
fn classical_mds_recovers_euclidean_distances_and_extends_out_of_sample_like_pca() {
    let a = atoms(3, 18, 2);
    let mds = MdsEmbedding::fit(a.as_ref(), &MdsOptions { dim: 10, ..Default::default() }).unwrap();
    // Centred points in R^3 have 3 positive Gram eigenvalues.
    assert_eq!(mds.embed_dim(), 3);
    let e: Vec<Vec<f64>> = (0..18).map(|j| mds.embed(&col(&a, j)).unwrap()).collect();
    for i in 0..18 {
        for j in 0..18 {
            assert!((dist(&e[i], &e[j]) - dist(&col(&a, i), &col(&a, j))).abs() < 1e-8);
        }
    }
    // Nyström extension of a new point keeps its distances to the atoms (exact for Euclidean data).
    let q = [0.3, -0.2, 0.45];
    let eq = mds.embed(&q).unwrap();
    for (j, ej) in e.iter().enumerate() {
        assert!((dist(&eq, ej) - dist(&q, &col(&a, j))).abs() < 1e-8);
    }
}

#[test]
fn lle_orders_points_along_a_curve() {
    // Points on a helix arc, parameter increasing with the index.
    let n = 25;
    let a = Mat::from_fn(3, n, |k, j| {
        let t = j as f64 / n as f64 * 2.0;
        [t.cos(), t.sin(), 0.4 * t][k]
    });
    let lle = LleEmbedding::fit(a.as_ref(), &LleOptions { dim: 1, k: 4, ..Default::default() }).unwrap();
    let y: Vec<f64> = (0..n).map(|j| lle.matrix()[(0, j)]).collect();
    let increasing = y.windows(2).all(|w| w[1] > w[0]);
    let decreasing = y.windows(2).all(|w| w[1] < w[0]);
    assert!(increasing || decreasing, "{y:?}");
    // An out-of-sample point between atoms 10 and 11 lands between their embeddings.
    let t = 10.5 / n as f64 * 2.0;
    let e = lle.embed(&[t.cos(), t.sin(), 0.4 * t]).unwrap()[0];
    assert!((e - y[10]) * (e - y[11]) < 0.0, "{e} not between {} and {}", y[10], y[11]);
}

#[test]
fn states_round_trip_exactly() {
    let a = atoms(4, 12, 5);
    let q = [0.1, 0.2, -0.3, 0.05];
    for emb in all(&a) {
        let back = embedding_from_state(&emb.to_state()).unwrap();
        assert_eq!(back.kind(), emb.kind());
        assert_eq!(back.embed(&q).unwrap(), emb.embed(&q).unwrap());
    }
}

#[test]
fn bad_inputs_are_errors() {
    let mut a = atoms(3, 8, 4);
    let dup = {
        let mut d = a.clone();
        for k in 0..3 {
            d[(k, 5)] = d[(k, 2)];
        }
        d
    };
    assert!(matches!(
        PcaEmbedding::fit(dup.as_ref(), &PcaOptions::default()),
        Err(EmbeddingError::DuplicateAtoms { .. })
    ));
    assert!(matches!(
        LleEmbedding::fit(a.subcols(0, 2), &LleOptions::default()),
        Err(EmbeddingError::TooFewAtoms { .. })
    ));
    let mds = MdsEmbedding::fit(a.as_ref(), &MdsOptions::default()).unwrap();
    assert!(matches!(mds.embed(&[0.0, 1.0]), Err(EmbeddingError::ShapeMismatch { .. })));
    assert!(matches!(mds.embed(&[0.0, f64::NAN, 1.0]), Err(EmbeddingError::NonFinite { .. })));
    a[(1, 1)] = f64::INFINITY;
    assert!(matches!(MdsEmbedding::fit(a.as_ref(), &MdsOptions::default()), Err(EmbeddingError::NonFinite { .. })));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn jacobians_match_finite_differences(seed in 0u64..1000, q in proptest::collection::vec(-1.0f64..1.0, 4)) {
        let a = atoms(4, 14, seed);
        // Entries compared per embedding, and LLE's entries skipped at a
        // neighbour-set change: the smooth embeddings skip none, and LLE must
        // still compare most of its entries (a jump is a rare event for a
        // 2e-6 step), or the test would pass having checked nothing.
        let mut counts = Vec::new();
        for emb in all(&a) {
            let (mut checked, mut entries) = (0usize, 0usize);
            let (d, r) = (emb.embed_dim(), emb.coord_dim());
            let mut out = vec![0.0; d];
            let mut jac = Mat::<f64>::zeros(d, r);
            emb.embed_jacobian_into(&q, &mut out, jac.as_mut()).unwrap();
            let h = 1e-6;
            for i in 0..r {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[i] += h;
                qm[i] -= h;
                let (ep, em) = (emb.embed(&qp).unwrap(), emb.embed(&qm).unwrap());
                for k in 0..d {
                    entries += 1;
                    let fd = (ep[k] - em[k]) / (2.0 * h);
                    // LLE is piecewise smooth: skip a step across a neighbour-set change (large jump).
                    if emb.kind() == "lle" && (ep[k] - em[k]).abs() > 1e-3 {
                        continue;
                    }
                    checked += 1;
                    prop_assert!((fd - jac[(k, i)]).abs() < 1e-5 * (1.0 + fd.abs()), "{} d{k}/dc{i}: fd {fd} vs {}", emb.kind(), jac[(k, i)]);
                }
            }
            prop_assert!(entries == d * r && entries > 0, "{}: {} entries for a {} x {} Jacobian", emb.kind(), entries, d, r);
            prop_assert!(checked * 4 >= entries * 3, "{}: only {} of {} entries compared", emb.kind(), checked, entries);
            counts.push((emb.kind(), checked, entries));
        }
        prop_assert!(counts.iter().filter(|c| c.0 != "lle").all(|c| c.1 == c.2), "{:?}", counts);
        prop_assert!(counts.len() >= 3, "{:?}", counts);
    }
}

#[test]
fn overflowing_distances_are_refused_not_turned_into_nan() {
    // Finite coordinates whose squared distances overflow f64: every baseline
    // names the input, none reports a bad option or a numerical failure.
    let mut a = atoms(3, 8, 5);
    for j in 0..8 {
        for k in 0..3 {
            a[(k, j)] *= 1e160;
        }
    }
    let fits: [Result<Box<dyn Embedding>, EmbeddingError>; 3] = [
        PcaEmbedding::fit(a.as_ref(), &PcaOptions::default()).map(|e| Box::new(e) as Box<dyn Embedding>),
        MdsEmbedding::fit(a.as_ref(), &MdsOptions::default()).map(|e| Box::new(e) as Box<dyn Embedding>),
        LleEmbedding::fit(a.as_ref(), &LleOptions::default()).map(|e| Box::new(e) as Box<dyn Embedding>),
    ];
    for fit in fits {
        let Err(err) = fit else { panic!("overflowing distances must be refused") };
        assert!(matches!(err, EmbeddingError::NonFinite { .. }), "{err}");
        assert!(err.to_string().contains("too large"), "{err}");
        assert!(!err.is_numerical(), "{err}");
    }
}

#[test]
fn numerical_failures_are_not_option_errors() {
    let numerical =
        EmbeddingError::Numerical { step: "PCA of the 8 atoms (thin SVD)".into(), why: "no convergence".into() };
    assert!(numerical.is_numerical());
    assert_eq!(numerical.to_string(), "numerical failure in PCA of the 8 atoms (thin SVD): no convergence");
    let Err(option) = LleEmbedding::fit(atoms(3, 8, 4).as_ref(), &LleOptions { reg: -1.0, ..Default::default() })
    else {
        panic!("a negative regularisation is refused")
    };
    assert!(matches!(option, EmbeddingError::InvalidOption { .. }), "{option}");
    assert!(!option.is_numerical());
}
