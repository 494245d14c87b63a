//! Real-data checks of the method on TOSCA meshes (shared connectivity, so
//! the identity map is the ground truth and the baseline).
//!
//! `fixture_wolves_beat_the_identity_map` runs on `fixtures/wolf{0,1}.off`.
//! `tosca_categories_pin_the_documented_errors` loops over the five categories
//! of `../shared/data/tosca_hires` (or `$MODLAT_DATA/tosca_hires`) and pins
//! the held-out cross-errors of docs/experiments.md; without the data it skips,
//! or fails when `MODLAT_REQUIRE_DATA` is set. See the numbers with
//! `cargo test --release -p modlat-latent --test tosca -- --nocapture`.

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use faer::Mat;
use modlat_deembed::{Deembedder, Lbfgs, LevenbergMarquardt};
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Operators, holdout_every};
use modlat_dictionary::min_max_normalize;
use modlat_eval::{Correspondence, ErrorSummary, map_baseline_errors_percent, relative_errors_percent};
use modlat_laplace::{Spectrum, SpectrumOptions};
use modlat_latent::{ModuleOptions, ShapeModule, TransportOptions, Transporter};

struct Errors {
    in_pool_se: f64,
    held_out_se: f64,
    held_out_ce: f64,
    held_out_ce_lbfgs: f64,
    identity: f64,
}

fn cols(m: &Mat<f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), idx.len(), |i, j| m[(i, idx[j])])
}

fn mean_error(t: &Transporter<'_>, f: &Mat<f64>, truth: &Mat<f64>, solver: &dyn Deembedder) -> f64 {
    let (out, _) = t.transport_batch(f.as_ref(), solver).unwrap();
    let e = relative_errors_percent(out.as_ref(), truth.as_ref(), f.as_ref(), &Correspondence::identity(f.nrows()))
        .unwrap();
    ErrorSummary::of(&e).unwrap().mean
}

/// Builds both modules from `hks:50,wks:50,curv:50` minus every 5th column and measures.
fn run_pair(a_path: &Path, b_path: &Path) -> (Errors, ShapeModule, Mat<f64>) {
    let ma = modlat_io::read_mesh(a_path).unwrap();
    let mb = modlat_io::read_mesh(b_path).unwrap();
    let (sa, sb) = (
        Spectrum::compute(&ma, 200, &SpectrumOptions::default()).unwrap(),
        Spectrum::compute(&mb, 200, &SpectrumOptions::default()).unwrap(),
    );
    let (oa, ob) =
        (Operators::with_mass(&ma, sa.mass.clone()).unwrap(), Operators::with_mass(&mb, sb.mass.clone()).unwrap());
    let ia = DescriptorInput::new().with_mesh(&ma).with_spectrum(&sa).with_operators(&oa);
    let ib = DescriptorInput::new().with_mesh(&mb).with_spectrum(&sb).with_operators(&ob);
    let spec: DescriptorSpec = "hks:50,wks:50,curv:50".parse().unwrap();
    let (da, resolved) = spec.compute(&ia).unwrap();
    let db = resolved.compute(&ib).unwrap();
    let split = holdout_every(&da.columns, 5, 2).unwrap();
    let opts = ModuleOptions::default();
    let (ta, tb) = (cols(&da.values, &split.train), cols(&db.values, &split.train));
    let (a, _) = ShapeModule::build("a", "tosca", vec![], ta.as_ref(), &opts).unwrap();
    let (b, _) = ShapeModule::build("b", "tosca", vec![], tb.as_ref(), &opts).unwrap();
    let pa = min_max_normalize(ta.as_ref()).unwrap();
    let ga = min_max_normalize(cols(&da.values, &split.test).as_ref()).unwrap();
    let gb = min_max_normalize(cols(&db.values, &split.test).as_ref()).unwrap();
    let ab = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    let aa = Transporter::new(&a, &a, &TransportOptions::default()).unwrap();
    let lm = LevenbergMarquardt::default();
    let id = map_baseline_errors_percent(ga.as_ref(), gb.as_ref(), &Correspondence::identity(ga.nrows())).unwrap();
    let errors = Errors {
        in_pool_se: mean_error(&aa, &pa, &pa, &lm),
        held_out_se: mean_error(&aa, &ga, &ga, &lm),
        held_out_ce: mean_error(&ab, &ga, &gb, &lm),
        held_out_ce_lbfgs: mean_error(&ab, &ga, &gb, &Lbfgs::default()),
        identity: ErrorSummary::of(&id).unwrap().mean,
    };
    (errors, a, pa)
}

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn fixture_wolves_beat_the_identity_map() {
    let dir = workspace().join("fixtures");
    // The fixtures are part of the repository: no skip.
    let (a, b) = (dir.join("wolf0.off"), dir.join("wolf1.off"));
    let (e, module, train) = run_pair(&a, &b);
    eprintln!(
        "wolf0 -> wolf1: in-pool SE {:.5} %, held-out SE {:.4} %, CE {:.4} % (L-BFGS {:.4} %), identity {:.4} %",
        e.in_pool_se, e.held_out_se, e.held_out_ce, e.held_out_ce_lbfgs, e.identity
    );
    // The accuracy target, reached with the L-BFGS de-embedding.
    assert!(e.held_out_ce_lbfgs < e.identity / 5.0, "L-BFGS CE {} vs identity {}", e.held_out_ce_lbfgs, e.identity);
    assert!(e.in_pool_se < 0.01, "in-pool SE {}", e.in_pool_se);
    // The default proximal term holds a de-embedding near its start: it costs
    // held-out self-error (0.08 % without it, 0.21 % with it) and halves the
    // cross-error (docs/experiments.md, "Held-out transport on TOSCA hi-res").
    assert!(e.held_out_se < 0.3, "held-out SE {}", e.held_out_se);
    assert!(e.held_out_ce < e.identity / 3.0, "held-out CE {} vs identity {}", e.held_out_ce, e.identity);
    // L(f_i) = 1_i on the real module (up to cond(E) · rounding).
    for i in [0, 41, 80, 119] {
        let l = module.latent(train.col_as_slice(i)).unwrap();
        for (j, v) in l.iter().enumerate() {
            assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-8, "L(f_{i})[{j}] = {v}");
        }
    }
    let bytes = module.to_bytes();
    assert_eq!(ShapeModule::from_bytes(&bytes, Some("tosca")).unwrap().to_bytes(), bytes);
}

/// `$MODLAT_DATA/tosca_hires` or `<workspace>/../shared/data/tosca_hires`;
/// `None` (after saying so) when it is missing, a panic if
/// `MODLAT_REQUIRE_DATA` is set.
fn tosca_hires() -> Option<PathBuf> {
    // MODLAT_REQUIRE_DATA is set: a missing data directory fails the test.
    modlat_io::data_for_test().unwrap_or_else(|e| panic!("{e}")).map(|data| data.join("tosca_hires"))
}

/// The first two poses of every TOSCA hi-res category, with the held-out
/// cross-errors (%) of docs/experiments.md ("Held-out transport on TOSCA
/// hi-res"): L-BFGS (the default solver), Levenberg–Marquardt, and the
/// identity map. 200 eigenpairs, `hks:50,wks:50,curv:50`, every 5th column
/// (offset 2) held out: the protocol of `modlat eval-transfer` with its
/// defaults. Runs in about half a minute in release on two cores.
const PAIRS: [(&str, &str, f64, f64, f64); 5] = [
    ("wolf0", "wolf1", 0.242, 0.242, 2.02),
    ("centaur0", "centaur1", 0.349, 0.349, 5.22),
    ("horse0", "horse7", 0.525, 0.525, 5.79),
    ("dog0", "dog1", 0.608, 0.608, 11.04),
    ("cat0", "cat1", 0.382, 0.382, 7.43),
];

/// Pins the documented held-out cross-errors of all five categories (within
/// 5 % of each value) and checks the in-pool self-error vanishes.
#[test]
fn tosca_categories_pin_the_documented_errors() {
    let Some(dir) = tosca_hires() else { return };
    let close = |x: f64, pinned: f64| (x - pinned).abs() <= 0.05 * pinned + 0.005;
    let mut failures = Vec::new();
    for (a, b, ce_lbfgs, ce_lm, identity) in PAIRS {
        let (e, _, _) = run_pair(&dir.join(format!("{a}.off")), &dir.join(format!("{b}.off")));
        eprintln!(
            "{a} -> {b}: in-pool SE {:.5} %, held-out SE {:.4} %, CE {:.4} % (L-BFGS {:.4} %), identity {:.4} %",
            e.in_pool_se, e.held_out_se, e.held_out_ce, e.held_out_ce_lbfgs, e.identity
        );
        assert!(e.in_pool_se < 0.01, "{a}: in-pool SE {}", e.in_pool_se);
        for (what, x, pinned) in [
            ("L-BFGS CE", e.held_out_ce_lbfgs, ce_lbfgs),
            ("LM CE", e.held_out_ce, ce_lm),
            ("identity", e.identity, identity),
        ] {
            if !close(x, pinned) {
                failures.push(format!("{a} -> {b}: {what} {x:.4} % vs documented {pinned} %"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
