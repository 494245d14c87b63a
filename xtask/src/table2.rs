//! Table 2 (paper §4.1, "Training/Testing on different feature types") with
//! the pictures of Figs 4 and 6: latent spaces built on contextual features
//! on the Princeton Segmentation Benchmark, HKS and WKS transported between
//! the shapes of each category.
//!
//! Protocol, per category of `psb/` (3 meshes, each scaled to unit area so
//! that the descriptor scales resolved on the first mesh mean the same on
//! all three): one module per mesh trained on the contextual features
//! (`train`, optionally clipped at quantiles, min-max normalised per mesh by
//! the module, paper §4; cached per mesh and family under
//! `target/table2-cache/`); the test functions (`test`, 10 HKS + 10 WKS,
//! min-max normalised by their families) are not in the training set.
//! Per test function `f` on mesh `S` and its counterpart `f̃`
//! on mesh `S̃` (the same descriptor computed there):
//! * SE (paper §4.1): `‖d(e(f)) − f‖ / ‖f‖` on `S`, averaged over the three
//!   meshes;
//! * CE: `‖T(f) − f̃‖ / ‖f̃‖` on the vertices of `S̃`, `T` the latent
//!   transport of Eq. 8, averaged over the six ordered pairs. PSB has no
//!   vertex correspondence between meshes; the paper's CE compares the
//!   transported function with the corresponding descriptor of the target,
//!   which lives on the target's vertices, so none is needed. The
//!   normalisation is by the target's own descriptor (the paper writes
//!   `‖f_k‖`, the source's, which with plain vector norms depends on the
//!   vertex counts; it is reported too, in area-weighted norms).
//!
//! For reference the same CE through the classical functional map fitted on
//! the same training features (`fmap`), through least-squares coefficients
//! on the training features (`linear`), through the rigid point map
//! (`rigid`), and the "constant" baseline (CE of predicting the mean of `f`
//! everywhere, the error of a transfer that keeps nothing of the function's
//! shape); the nearest-atom error; and a sweep of training sets and method
//! options on a few categories (`[full.sweep]`).
//!
//! Fig 6: the first human segmentation of the first mesh as part indicators
//! (area shares) carried around the cycle `0 → 1 → 2 → 0`, latent and
//! functional-map routes; deviation `‖f_cycle − f‖ / ‖f‖` and the share of
//! faces whose argmax label comes back. Fig 4: per category one picture of an
//! HKS and a WKS function on mesh 0, its latent transport to mesh 1 and the
//! descriptor computed on mesh 1.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use faer::{Mat, MatRef};
use modlat::{MethodConfig, Transfer};
use modlat_descriptors::DescriptorSpec;
use modlat_eval::column_errors_percent;
use modlat_fmap::{FmapOptions, FmapTransfer, FunctionalMap};
use modlat_latent::ShapeModule;
use modlat_segment::{LabelSet, argmax, face_label_shares};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, mean};
use crate::fig8::{Member, categories_of, load_member, mesh_ids};
use crate::method::{build_module, check};
use crate::render;

mod cache;
use cache::cached_descriptors;

/// Parameters (`xtask/config/table2.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Categories (directories of `psb/`); empty = all.
    categories: Vec<String>,
    /// Eigenpairs per shape (HKS / WKS and the functional map use them).
    k_spectrum: usize,
    /// Training features of the latent spaces (contextual).
    train: String,
    /// Test functions transported (not in the training set).
    test: String,
    /// Method options.
    method: MethodConfig,
    /// Functional map of the reference row, fitted on the training features.
    fmap: FmapOptions,
    /// Pixel size of one picture panel (0 = no pictures).
    picture_size: usize,
    /// Also score the rigid point map (principal axes + ICP) as a reference.
    #[serde(default)]
    rigid_reference: bool,
    /// Variants of the training set and method, each run on a few
    /// categories and summarised in the note (what the error depends on).
    #[serde(default)]
    sweep: Option<Sweep>,
}

/// The variants of [`Config::sweep`].
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Sweep {
    /// Categories every variant runs on.
    categories: Vec<String>,
    /// The variants.
    variants: Vec<Variant>,
}

/// One variant: a training set and method options (defaults: the main run's).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Variant {
    /// What it changes, in words.
    name: String,
    /// Training set (default: the main run's).
    #[serde(default)]
    train: Option<String>,
    /// Method options (default: the main run's).
    #[serde(default)]
    method: Option<MethodConfig>,
    /// Quantile clipping of the training columns (`method.module.clip_quantile`;
    /// default: the main run's, also when the variant gives its own `method`).
    #[serde(default)]
    clip_quantile: Option<f64>,
}

/// Means of one variant over the sweep's categories.
#[derive(Debug, Clone, Serialize)]
struct VariantResult {
    name: String,
    train: String,
    method: MethodConfig,
    n_train: usize,
    se: f64,
    ce: f64,
    dictionary_loss: f64,
    nearest_atom: f64,
    per_category: Vec<(String, f64, f64)>,
    failures: Vec<String>,
    seconds: f64,
}

fn run_sweep(exp: &Experiment, config: &Config, sweep: &Sweep) -> Vec<VariantResult> {
    sweep
        .variants
        .iter()
        .map(|v| {
            let t0 = std::time::Instant::now();
            let c = Config {
                train: v.train.clone().unwrap_or_else(|| config.train.clone()),
                method: {
                    let mut m = v.method.clone().unwrap_or_else(|| config.method.clone());
                    m.module.clip_quantile = v.clip_quantile.unwrap_or(config.method.module.clip_quantile);
                    m
                },
                picture_size: 0,
                rigid_reference: false,
                sweep: None,
                ..config.clone()
            };
            let (mut ok, mut failures) = (Vec::new(), Vec::new());
            for category in &sweep.categories {
                match run_category(exp, &c, category) {
                    Ok(r) => ok.push(r),
                    Err(e) => failures.push(format!("{category}: {e:#}")),
                }
            }
            let m = |f: fn(&CategoryResult) -> f64| mean(&ok.iter().map(f).collect::<Vec<_>>());
            let r = VariantResult {
                name: v.name.clone(),
                train: c.train.clone(),
                method: c.method.clone(),
                n_train: ok.first().map_or(0, |r| r.n_train),
                se: m(|r| r.se),
                ce: m(|r| r.ce),
                dictionary_loss: m(|r| r.dictionary_loss),
                nearest_atom: m(|r| r.nearest_atom),
                per_category: ok.iter().map(|r| (r.category.clone(), r.se, r.ce)).collect(),
                failures,
                seconds: t0.elapsed().as_secs_f64(),
            };
            exp.progress(&format!("sweep '{}': SE {:.2}% CE {:.2}%", r.name, r.se, r.ce));
            r
        })
        .collect()
}

/// The training features of the paper's Table 2 (the contextual features of Kalogerakis et al. 2010).
const PAPER_TRAINING_FEATURES: usize = 628;

/// The paper's Table 2 (CE, SE in %), by our category names.
const PAPER: [(&str, f64, f64); 19] = [
    ("Human", 16.44, 15.87),
    ("Octopus", 15.51, 14.92),
    ("Glasses", 18.26, 15.26),
    ("Airplane", 16.41, 16.22),
    ("Ant", 15.43, 15.01),
    ("Cup", 17.04, 15.30),
    ("Chair", 18.97, 16.79),
    ("Fish", 16.12, 15.80),
    ("Table", 15.71, 13.78),
    ("Teddy", 17.12, 16.88),
    ("Hand", 16.38, 16.14),
    ("Armadillo", 16.86, 16.69),
    ("Vase", 16.97, 15.17),
    ("Plier", 15.63, 15.26),
    ("Bearing", 16.21, 12.15),
    ("Bird", 17.69, 16.11),
    ("Fourleg", 16.46, 16.19),
    ("Bust", 18.95, 17.90),
    ("Mech", 14.96, 13.68),
];

fn paper(category: &str) -> Option<(f64, f64)> {
    PAPER.iter().find(|(c, _, _)| c.eq_ignore_ascii_case(category)).map(|&(_, ce, se)| (ce, se))
}

/// One category's errors (in %).
#[derive(Debug, Clone, Default, Serialize)]
struct CategoryResult {
    category: String,
    meshes: Vec<String>,
    vertices: Vec<usize>,
    /// Training columns.
    n_train: usize,
    /// Test columns.
    n_test: usize,
    /// Mean SE over the meshes.
    se: f64,
    /// Mean dictionary loss `‖f − U Uᵀ f‖ / ‖f‖` of the test functions (a floor of SE).
    dictionary_loss: f64,
    /// Mean `min_j ‖f − g_j‖ / ‖f‖` over the test functions, `g_j` the
    /// min-max normalised training columns: the error of answering with the
    /// nearest single atom.
    nearest_atom: f64,
    /// CE of pulling `f` back through the rigid point map `S̃ → S`
    /// (principal axes + ICP, `modlat::align::rigid_point_map`): how
    /// far apart the category's test functions are under a geometric
    /// correspondence that never looks at them.
    rigid_ce: f64,
    /// CE of the linear feature transfer: `f ≈ G a` by least squares on the
    /// source (`G` the normalised training columns and a constant), then
    /// `G̃ a` on the target; what the training features determine of the
    /// test functions, linearly.
    linear_ce: f64,
    /// CE with the paper's normaliser: `‖T(f) − f̃‖_M / ‖f‖_M`, area-weighted
    /// norms (so that meshes with different vertex counts compare).
    ce_source_norm: f64,
    /// Mean CE over the ordered pairs.
    ce: f64,
    /// CE of the HKS and WKS halves.
    ce_by_family: BTreeMap<String, f64>,
    /// CE of the functional map on the same pairs.
    fmap_ce: f64,
    /// CE of predicting the function's mean everywhere.
    constant_ce: f64,
    /// SE of every mesh.
    se_per_mesh: Vec<f64>,
    /// CE of every ordered pair `(i, j, ce)`.
    ce_per_pair: Vec<(usize, usize, f64)>,
    /// Dictionary ranks of the modules.
    ranks: Vec<usize>,
    /// Cycle 0 → 1 → 2 → 0 of the part indicators: deviation (%), share of
    /// faces with their label back, per route.
    cycle: BTreeMap<String, (f64, f64)>,
    failures: Vec<String>,
    seconds: f64,
}

/// Scalar per vertex → colour per face (mean of the corners, in `[lo, hi]`).
fn face_colours(member: &Member, values: &[f64], lo: f64, hi: f64) -> Vec<[u8; 3]> {
    let span = (hi - lo).max(1e-12);
    member
        .shape
        .mesh()
        .faces()
        .iter()
        .map(|f| {
            let v = f.iter().map(|&i| values[i]).sum::<f64>() / 3.0;
            modlat_io::Colormap::Viridis.rgb(((v - lo) / span).clamp(0.0, 1.0))
        })
        .collect()
}

fn column(m: MatRef<'_, f64>, j: usize) -> Vec<f64> {
    m.col(j).iter().copied().collect()
}

/// Carries `f` through `routes` in turn.
fn around(routes: &[&dyn Transfer], f: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let mut g = f.to_owned();
    for r in routes {
        g = r.transfer(g.as_ref())?.values;
    }
    Ok(g)
}

/// Cycle deviation (%) and the share of faces whose argmax label is back.
fn cycle_scores(member: &Member, start: MatRef<'_, f64>, back: MatRef<'_, f64>, seg: &[usize]) -> Result<(f64, f64)> {
    let dev = mean(&column_errors_percent(back, start, start)?);
    let labels = LabelSet::of(seg)?;
    let v = argmax(back)?;
    let faces = member.shape.mesh().faces();
    let mut same = 0usize;
    for (f, tri) in faces.iter().enumerate() {
        // The corners' majority (first corner when all differ).
        let [a, b, c] = tri.map(|i| v[i]);
        let col = if b == c { b } else { a };
        if labels.id(col) == Some(seg[f]) {
            same += 1;
        }
    }
    Ok((dev, same as f64 / faces.len().max(1) as f64))
}

/// Barycentric vertex areas (a third of every incident face).
fn vertex_areas(member: &Member) -> Vec<f64> {
    let mut w = vec![0.0; member.shape.mesh().n_vertices()];
    for (tri, a) in member.shape.mesh().faces().iter().zip(&member.areas) {
        for &v in tri {
            w[v] += a / 3.0;
        }
    }
    w
}

/// Min-max normalised copy of every column (constant columns become 0).
fn min_max(m: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = m.to_owned();
    for j in 0..m.ncols() {
        let (lo, hi) = m.col(j).iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let span = hi - lo;
        for v in out.col_mut(j).iter_mut() {
            *v = if span > 0.0 { (*v - lo) / span } else { 0.0 };
        }
    }
    out
}

/// Mean over the columns of `test` of `min_j ‖f − g_j‖ / ‖f‖` (%), `g_j`
/// the min-max normalised columns of `train`.
fn nearest_atom_error(test: MatRef<'_, f64>, train: MatRef<'_, f64>) -> f64 {
    let g = min_max(train);
    let errs: Vec<f64> = (0..test.ncols())
        .map(|c| {
            let f = test.col(c);
            let nf = f.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
            (0..g.ncols())
                .map(|j| f.iter().zip(g.col(j).iter()).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt())
                .fold(f64::INFINITY, f64::min)
                * 100.0
                / nf
        })
        .collect();
    mean(&errs)
}

/// A category loaded: its members, the training descriptors (raw for the
/// modules, which clip and normalise them, and clipped and normalised for the
/// references) and the test descriptors.
struct Loaded {
    ids: Vec<String>,
    members: Vec<Member>,
    raw: Vec<Mat<f64>>,
    train: Vec<Mat<f64>>,
    test: Vec<modlat::Descriptors>,
    families: Vec<String>,
}

fn load(exp: &Experiment, config: &Config, category: &str) -> Result<Loaded> {
    let dir = exp.data.join("psb").join(category);
    let ids = mesh_ids(&dir)?;
    let members: Vec<Member> =
        ids.par_iter().map(|id| load_member(&dir, id, config.k_spectrum)).collect::<Result<_>>()?;
    let input = members[0].shape.input();
    let train_spec = DescriptorSpec::parse(&config.train)?.resolve(&input).context("resolving the training set")?;
    let test_spec = DescriptorSpec::parse(&config.test)?.resolve(&input).context("resolving the test set")?;
    let raw: Vec<Mat<f64>> = members
        .par_iter()
        .zip(&ids)
        .map(|(m, id)| cached_descriptors(config, &exp.data, category, id, m, &train_spec))
        .collect::<Result<_>>()?;
    // The modules clip their training columns themselves (`method.module.clip_quantile`); the
    // references (linear, nearest atom, functional map) see the same clipped columns.
    let train: Vec<Mat<f64>> = raw
        .iter()
        .map(|d| Ok(modlat::dictionary::clip_quantiles(d.as_ref(), config.method.module.clip_quantile)?))
        .collect::<Result<_>>()?;
    let test = members
        .iter()
        .map(|m| Ok(m.shape.descriptors(&test_spec)?.normalized_min_max()?))
        .collect::<Result<Vec<_>>>()?;
    let families: Vec<String> = test[0].columns.iter().map(|c| c.family.clone()).collect();
    exp.progress(&format!(
        "{category}: {} meshes, {} training and {} test columns",
        members.len(),
        train[0].ncols(),
        test[0].len()
    ));
    Ok(Loaded { ids, members, raw, train, test, families })
}

/// SE (`d(e(f))` on every mesh) and the dictionary loss, per mesh.
fn self_errors(
    exp: &Experiment,
    category: &str,
    l: &Loaded,
    modules: &[ShapeModule],
    method: &modlat::Method,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let solver = method.solve.solver();
    let (mut se_all, mut losses) = (Vec::new(), Vec::new());
    for (m, (module, t)) in modules.iter().zip(&l.test).enumerate() {
        let f = &t.values;
        let back: Vec<Vec<f64>> = (0..f.ncols())
            .into_par_iter()
            .map(|j| -> Result<Vec<f64>> {
                let z = module.embed(&column(f.as_ref(), j))?;
                Ok(module.deembed_decode(&z, solver.as_ref())?.0)
            })
            .collect::<Result<_>>()?;
        let back = Mat::from_fn(f.nrows(), f.ncols(), |i, j| back[j][i]);
        let se = mean(&column_errors_percent(back.as_ref(), f.as_ref(), f.as_ref())?);
        se_all.push(se);
        let dict = module.dictionary();
        let projected: Vec<Vec<f64>> = (0..f.ncols())
            .map(|j| -> Result<Vec<f64>> { Ok(dict.decode(&dict.encode(&column(f.as_ref(), j))?)?) })
            .collect::<Result<_>>()?;
        let projected = Mat::from_fn(f.nrows(), f.ncols(), |i, j| projected[j][i]);
        losses.push(mean(&column_errors_percent(projected.as_ref(), f.as_ref(), f.as_ref())?));
        exp.progress(&format!("{category}: SE on {} {se:.2}%", l.ids[m]));
    }
    Ok((se_all, losses))
}

/// The cross-errors of every ordered pair: latent, functional map, linear,
/// rigid and constant, and the Fig 4 picture of the pair 0 → 1.
fn cross_errors(
    exp: &Experiment,
    config: &Config,
    category: &str,
    l: &Loaded,
    modules: &[ShapeModule],
    method: &modlat::Method,
    r: &mut CategoryResult,
) -> Result<()> {
    let (members, ids, train, test, families) = (&l.members, &l.ids, &l.train, &l.test, &l.families);
    // Normalised training columns with a constant, and their pseudo-inverses (linear reference).
    let with_one = |g: &Mat<f64>| {
        let g = min_max(g.as_ref());
        Mat::from_fn(g.nrows(), g.ncols() + 1, |i, j| if j < g.ncols() { g[(i, j)] } else { 1.0 })
    };
    let features: Vec<Mat<f64>> = train.iter().map(with_one).collect();
    let pinvs: Vec<Mat<f64>> = features
        .par_iter()
        .map(|g| Ok(modlat_latent::pseudo_inverse(g.as_ref(), 1e-2, "training features")?.0))
        .collect::<Result<_>>()?;
    let (mut linear_all, mut rigid_all) = (Vec::new(), Vec::new());
    let (mut ce_all, mut fmap_all, mut const_all, mut ce_src) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut by_family: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut picture: Vec<Vec<[u8; 3]>> = Vec::new();
    for i in 0..members.len() {
        for j in 0..members.len() {
            if i == j {
                continue;
            }
            let (f, want) = (&test[i].values, &test[j].values);
            let latent = modlat::transfer(&modules[i], &modules[j], method)?;
            let moved = latent.transfer(f.as_ref())?.values;
            let cols = column_errors_percent(moved.as_ref(), want.as_ref(), want.as_ref())?;
            for (c, fam) in cols.iter().zip(families) {
                by_family.entry(fam.clone()).or_default().push(*c);
            }
            let ce = mean(&cols);
            let (wi, wj) = (vertex_areas(&members[i]), vertex_areas(&members[j]));
            let norm = |w: &[f64], m: MatRef<'_, f64>, c: usize| {
                m.col(c).iter().zip(w).map(|(v, a)| a * v * v).sum::<f64>().sqrt()
            };
            let diff = &moved - want;
            ce_src.push(mean(
                &(0..f.ncols())
                    .map(|c| 100.0 * norm(&wj, diff.as_ref(), c) / norm(&wi, f.as_ref(), c).max(1e-300))
                    .collect::<Vec<_>>(),
            ));
            r.ce_per_pair.push((i, j, ce));
            ce_all.push(ce);
            let (src, tgt) = (members[i].shape.spectrum(), members[j].shape.spectrum());
            match FunctionalMap::fit(src, tgt, train[i].as_ref(), train[j].as_ref(), &config.fmap) {
                Ok((c, _)) => {
                    let moved_f = FmapTransfer::new(&c, src, tgt).transfer(f.as_ref())?.values;
                    fmap_all.push(mean(&column_errors_percent(moved_f.as_ref(), want.as_ref(), want.as_ref())?));
                }
                Err(e) => r.failures.push(format!("fmap {} -> {}: {e}", ids[i], ids[j])),
            }
            let linear = &features[j] * (&pinvs[i] * f);
            linear_all.push(mean(&column_errors_percent(linear.as_ref(), want.as_ref(), want.as_ref())?));
            if config.rigid_reference {
                let (a, b) = (members[i].shape.mesh(), members[j].shape.mesh());
                match modlat::align::rigid_point_map(a, b, &Default::default()) {
                    Ok(aligned) => {
                        let pulled = aligned.map.pull_back(f.as_ref())?;
                        rigid_all.push(mean(&column_errors_percent(pulled.as_ref(), want.as_ref(), want.as_ref())?));
                    }
                    Err(e) => r.failures.push(format!("rigid {} -> {}: {e}", ids[i], ids[j])),
                }
            }
            // The mean of every column once (not once per entry: that was quadratic in |V|).
            let means: Vec<f64> = (0..f.ncols()).map(|c| f.col(c).iter().sum::<f64>() / f.nrows() as f64).collect();
            let constant = Mat::from_fn(want.nrows(), f.ncols(), |_, c| means[c]);
            const_all.push(mean(&column_errors_percent(constant.as_ref(), want.as_ref(), want.as_ref())?));
            exp.progress(&format!("{category}: CE {} -> {} {ce:.2}%", ids[i], ids[j]));
            if i == 0 && j == 1 && config.picture_size > 0 {
                picture = fig4_panels(config, l, f.as_ref(), moved.as_ref(), want.as_ref());
            }
        }
    }
    r.ce = mean(&ce_all);
    r.ce_source_norm = mean(&ce_src);
    r.linear_ce = mean(&linear_all);
    r.rigid_ce = if rigid_all.is_empty() { f64::NAN } else { mean(&rigid_all) };
    r.fmap_ce = mean(&fmap_all);
    r.constant_ce = mean(&const_all);
    r.ce_by_family = by_family.into_iter().map(|(k, v)| (k, mean(&v))).collect();
    if !picture.is_empty() {
        let p = exp.out.join(format!("table2_{}.png", category.to_lowercase()));
        render::write_panels(&p, &picture, config.picture_size)?;
    }
    Ok(())
}

/// Fig 4 of one category: the fifth HKS and WKS of mesh 0, their transport to mesh 1, and mesh 1's own.
fn fig4_panels(
    config: &Config,
    l: &Loaded,
    f: MatRef<'_, f64>,
    moved: MatRef<'_, f64>,
    want: MatRef<'_, f64>,
) -> Vec<Vec<[u8; 3]>> {
    let mut picture = Vec::new();
    let size = config.picture_size;
    for fam in ["hks", "wks"] {
        let Some(c) = l.families.iter().enumerate().filter(|(_, f)| *f == fam).map(|(c, _)| c).nth(4) else {
            continue;
        };
        let col = face_colours(&l.members[0], &column(f, c), 0.0, 1.0);
        picture.push(render::panel(l.members[0].shape.mesh(), &|k| col[k], size));
        for v in [column(moved, c), column(want, c)] {
            let col = face_colours(&l.members[1], &v, 0.0, 1.0);
            picture.push(render::panel(l.members[1].shape.mesh(), &|k| col[k], size));
        }
    }
    picture
}

/// Fig 6: the part indicators of mesh 0 around 0 → 1 → 2 → 0, latent and functional-map routes.
fn cycles(
    config: &Config,
    l: &Loaded,
    modules: &[ShapeModule],
    method: &modlat::Method,
    r: &mut CategoryResult,
) -> Result<()> {
    let (members, train) = (&l.members, &l.train);
    if members.len() < 3 {
        return Ok(());
    }
    let seg = &members[0].segs[0];
    let labels = LabelSet::of(seg)?;
    let start = face_label_shares(members[0].shape.mesh(), seg, &labels)?;
    let order = [0usize, 1, 2, 0];
    let latent: Vec<_> =
        order.windows(2).map(|w| modlat::transfer(&modules[w[0]], &modules[w[1]], method)).collect::<Result<_, _>>()?;
    let refs: Vec<&dyn Transfer> = latent.iter().map(|t| t as &dyn Transfer).collect();
    let back = around(&refs, start.as_ref())?;
    r.cycle.insert("latent".into(), cycle_scores(&members[0], start.as_ref(), back.as_ref(), seg)?);
    let fmaps: Vec<FunctionalMap> = order
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let (sa, sb) = (members[a].shape.spectrum(), members[b].shape.spectrum());
            FunctionalMap::fit(sa, sb, train[a].as_ref(), train[b].as_ref(), &config.fmap).map(|x| x.0)
        })
        .collect::<Result<_, _>>()?;
    let seams: Vec<FmapTransfer<'_>> = order
        .windows(2)
        .zip(&fmaps)
        .map(|(w, c)| FmapTransfer::new(c, members[w[0]].shape.spectrum(), members[w[1]].shape.spectrum()))
        .collect();
    let refs: Vec<&dyn Transfer> = seams.iter().map(|t| t as &dyn Transfer).collect();
    let back = around(&refs, start.as_ref())?;
    r.cycle.insert("fmap".into(), cycle_scores(&members[0], start.as_ref(), back.as_ref(), seg)?);
    Ok(())
}

fn run_category(exp: &Experiment, config: &Config, category: &str) -> Result<CategoryResult> {
    let t0 = std::time::Instant::now();
    let l = load(exp, config, category)?;
    let t_desc = t0.elapsed().as_secs_f64();
    let method = check(&config.method)?;
    let modules: Vec<ShapeModule> = l
        .members
        .par_iter()
        .zip(&l.raw)
        .map(|(m, d)| Ok(build_module(&method, m.shape.name(), &config.train, d.as_ref())?.0))
        .collect::<Result<_>>()?;
    let t_modules = t0.elapsed().as_secs_f64();
    let mut r = CategoryResult {
        category: category.into(),
        meshes: l.ids.clone(),
        vertices: l.members.iter().map(|m| m.shape.mesh().n_vertices()).collect(),
        n_train: l.train[0].ncols(),
        n_test: l.test[0].len(),
        ranks: modules.iter().map(|m| m.dictionary().rank()).collect(),
        ..Default::default()
    };
    let (se, losses) = self_errors(exp, category, &l, &modules, &method)?;
    r.se_per_mesh = se;
    r.se = mean(&r.se_per_mesh);
    r.dictionary_loss = mean(&losses);
    r.nearest_atom = mean(
        &l.test
            .iter()
            .zip(&l.train)
            .map(|(t, g)| nearest_atom_error(t.values.as_ref(), g.as_ref()))
            .collect::<Vec<_>>(),
    );
    let t_se = t0.elapsed().as_secs_f64();
    cross_errors(exp, config, category, &l, &modules, &method, &mut r)?;
    let t_ce = t0.elapsed().as_secs_f64();
    cycles(config, &l, &modules, &method, &mut r)?;
    r.seconds = t0.elapsed().as_secs_f64();
    exp.progress(&format!(
        "{category}: seconds: meshes and descriptors {t_desc:.1}, modules {:.1}, SE {:.1}, CE {:.1}, cycle {:.1}",
        t_modules - t_desc,
        t_se - t_modules,
        t_ce - t_se,
        r.seconds - t_ce
    ));
    Ok(r)
}

/// Runs the experiment.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("table2", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
    check(&config.method)?;
    let categories = categories_of(&exp.data.join("psb"), &config.categories)?;
    let mut results = Vec::new();
    for category in &categories {
        match run_category(&exp, &config, category) {
            Ok(r) => {
                exp.progress(&format!(
                    "{category}: SE {:.2}% (dictionary {:.2}%) CE {:.2}% (fmap {:.2}%, constant {:.2}%) in {:.0} s",
                    r.se, r.dictionary_loss, r.ce, r.fmap_ce, r.constant_ce, r.seconds
                ));
                results.push(r);
            }
            Err(e) => {
                exp.progress(&format!("{category}: failed: {e:#}"));
                results.push(CategoryResult {
                    category: category.clone(),
                    failures: vec![format!("{e:#}")],
                    ..Default::default()
                });
            }
        }
    }
    let sweep = config.sweep.as_ref().map(|s| run_sweep(&exp, &config, s)).unwrap_or_default();
    let seconds = exp.elapsed();
    let markdown = markdown(&config, &results, &sweep, seconds);
    let ok: Vec<&CategoryResult> = results.iter().filter(|r| r.failures.is_empty() || r.n_test > 0).collect();
    let json = json!({
        "config": config, "categories": results, "means": means_of(&ok), "sweep": sweep, "paper": PAPER,
        "paper_training_features": PAPER_TRAINING_FEATURES,
        "clip_quantiles": [config.method.module.clip_quantile, 1.0 - config.method.module.clip_quantile],
        "seconds": seconds,
    });
    exp.write(&markdown, &json)
}

/// The means the page's prose quotes (also in the JSON).
#[derive(Debug, Clone, Default, Serialize)]
struct Means {
    se: f64,
    ce: f64,
    dictionary_loss: f64,
    nearest_atom: f64,
    linear_ce: f64,
    fmap_ce: f64,
    constant_ce: f64,
    ce_source_norm: f64,
    /// Over the categories where it ran.
    rigid_ce: Option<f64>,
    /// Categories where the rigid point map's CE is below the latent route's.
    rigid_better: Vec<String>,
    /// CE at or below the paper's, of the categories the paper lists.
    ce_at_or_below_paper: (usize, usize),
    /// The paper's mean SE and CE over the same categories.
    paper_se: f64,
    /// See `paper_se`.
    paper_ce: f64,
}

fn means_of(ok: &[&CategoryResult]) -> Means {
    let m = |f: &dyn Fn(&CategoryResult) -> f64| mean(&ok.iter().map(|r| f(r)).collect::<Vec<_>>());
    let rigid: Vec<f64> = ok.iter().map(|r| r.rigid_ce).filter(|v| v.is_finite()).collect();
    let papered: Vec<(f64, f64)> = ok.iter().filter_map(|r| paper(&r.category).map(|(pce, _)| (r.ce, pce))).collect();
    Means {
        se: m(&|r| r.se),
        ce: m(&|r| r.ce),
        dictionary_loss: m(&|r| r.dictionary_loss),
        nearest_atom: m(&|r| r.nearest_atom),
        linear_ce: m(&|r| r.linear_ce),
        fmap_ce: m(&|r| r.fmap_ce),
        constant_ce: m(&|r| r.constant_ce),
        ce_source_norm: m(&|r| r.ce_source_norm),
        rigid_ce: (!rigid.is_empty()).then(|| mean(&rigid)),
        rigid_better: ok
            .iter()
            .filter(|r| r.rigid_ce.is_finite() && r.rigid_ce < r.ce)
            .map(|r| r.category.clone())
            .collect(),
        ce_at_or_below_paper: (papered.iter().filter(|(ce, p)| ce <= p).count(), papered.len()),
        paper_se: mean(&ok.iter().filter_map(|r| paper(&r.category)).map(|x| x.1).collect::<Vec<_>>()),
        paper_ce: mean(&ok.iter().filter_map(|r| paper(&r.category)).map(|x| x.0).collect::<Vec<_>>()),
    }
}

/// What the means say, each statement computed from the numbers it quotes.
fn why(ok: &[&CategoryResult], sweep: &[VariantResult]) -> String {
    let m = means_of(ok);
    let mut s = String::from("\n## What the numbers say\n\n");
    let between = m.dictionary_loss <= m.se && m.se <= m.nearest_atom;
    s.push_str(&format!(
        "* Mean SE {:.2} % {} the dictionary loss, {:.2} % (what the span of the training features loses of \
         the test functions: a floor of SE), and the nearest-atom error, {:.2} % (answering with the single \
         closest training column).\n",
        m.se,
        if between { "lies between" } else { "does not lie between" },
        m.dictionary_loss,
        m.nearest_atom
    ));
    let variant = |name: &str| sweep.iter().find(|v| v.name == name);
    if let (Some(main), Some(free)) = (variant("main run"), variant("no proximal term")) {
        s.push_str(&format!(
            "* On the sweep's categories, without the de-embedding's proximal term SE is {:.2} % and CE {:.2} %, \
             against {:.2} % and {:.2} % with it: the proximal term {} SE and {} CE.\n",
            free.se,
            free.ce,
            main.se,
            main.ce,
            if main.se > free.se { "raises" } else { "lowers" },
            if main.ce < free.ce { "lowers" } else { "raises" }
        ));
    }
    s.push_str(&format!(
        "* Mean CE {:.2} %; linear transfer through the training features {:.2} %, the functional map {:.2} %, \
         predicting the mean {:.2} %",
        m.ce, m.linear_ce, m.fmap_ce, m.constant_ce
    ));
    if let Some(rigid) = m.rigid_ce {
        s.push_str(&format!(
            "; the rigid point map (a geometric correspondence that never looks at the test functions) {rigid:.2} %, \
             below the latent route in {} of {} categories{}",
            m.rigid_better.len(),
            ok.len(),
            if m.rigid_better.is_empty() { String::new() } else { format!(" ({})", m.rigid_better.join(", ")) }
        ));
    }
    s.push_str(".\n");
    s.push_str(&format!(
        "* With the paper's normaliser (the source function, area-weighted norms) the mean CE is {:.2} % instead \
         of {:.2} %.\n",
        m.ce_source_norm, m.ce
    ));
    s
}

fn markdown(config: &Config, results: &[CategoryResult], sweep: &[VariantResult], seconds: f64) -> String {
    let ok: Vec<&CategoryResult> = results.iter().filter(|r| r.failures.is_empty() || r.n_test > 0).collect();
    let mut s = String::new();
    s.push_str("# Table 2: HKS / WKS transported on latent spaces of contextual features (PSB)\n\n");
    s.push_str(&format!(
        "Generated by `cargo xtask table2` (config `xtask/config/table2.toml`, {seconds:.0} s). Per category \
         of the Princeton Segmentation Benchmark (3 meshes, each scaled to unit area): one latent space per \
         mesh trained on `{}` ({} columns{}, min-max normalised); test functions `{}` ({} columns, not in the \
         training set); {} eigenpairs. SE = `‖d(e(f)) − f‖ / ‖f‖` on each mesh, CE = `‖T(f) − f̃‖ / ‖f̃‖` on \
         the target's vertices (`f̃` the same descriptor computed on the target; no vertex correspondence \
         needed), over the ordered pairs. dictionary loss: `‖f − U Uᵀ f‖ / ‖f‖` on the module's dictionary (a floor of SE); `fmap`: the same CE through the classical functional map fitted \
         on the training features (k = {}); `constant`: CE of predicting the function's mean. The paper's \
         columns are its Table 2 ({} features of Kalogerakis et al. 2010). All in %.\n\n",
        config.train,
        ok.first().map_or(0, |r| r.n_train),
        if config.method.module.clip_quantile > 0.0 {
            let q = config.method.module.clip_quantile;
            format!(", each clipped at its {q} / {} quantiles (`modlat::dictionary::clip_quantiles`)", 1.0 - q)
        } else {
            String::new()
        },
        config.test,
        ok.first().map_or(0, |r| r.n_test),
        config.k_spectrum,
        config.fmap.k_source,
        PAPER_TRAINING_FEATURES
    ));
    s.push_str(
        "| category | SE | CE | CE hks | CE wks | paper SE | paper CE | dictionary loss | nearest atom | CE ÷ ‖f‖_M | \
         linear CE | fmap CE | rigid CE | constant CE | ranks |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let num = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "–".into() };
    for r in &ok {
        let p = paper(&r.category);
        let fam = |k: &str| r.ce_by_family.get(k).map_or("–".to_string(), |v| format!("{v:.2}"));
        s.push_str(&format!(
            "| {} | {:.2} | {:.2} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.2} | {} |\n",
            r.category,
            r.se,
            r.ce,
            fam("hks"),
            fam("wks"),
            p.map_or("–".into(), |x| format!("{:.2}", x.1)),
            p.map_or("–".into(), |x| format!("{:.2}", x.0)),
            r.dictionary_loss,
            r.nearest_atom,
            r.ce_source_norm,
            r.linear_ce,
            r.fmap_ce,
            num(r.rigid_ce),
            r.constant_ce,
            r.ranks.iter().map(|x| x.to_string()).collect::<Vec<_>>().join("/")
        ));
    }
    let m = means_of(&ok);
    let (below, total) = m.ce_at_or_below_paper;
    s.push_str(&format!(
        "| **mean** | {:.2} | {:.2} | | | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.2} | |\n\n\
         CE at or below the paper's in {below} of {total} categories.\n",
        m.se,
        m.ce,
        m.paper_se,
        m.paper_ce,
        m.dictionary_loss,
        m.nearest_atom,
        m.ce_source_norm,
        m.linear_ce,
        m.fmap_ce,
        m.rigid_ce.map_or("–".to_string(), |v| format!("{v:.2}")),
        m.constant_ce
    ));
    s.push_str(
        "\nColumns besides SE and CE: *nearest atom* `min_j ‖f − g_j‖ / ‖f‖`, the error of answering a test \
         function with the single nearest normalised training column on its own mesh; *CE ÷ ‖f‖_M* the CE \
         with the paper's normaliser (the source function, §4.1), in area-weighted norms so that meshes with \
         different vertex counts compare; *linear CE* `f ≈ G a` by least squares on the source (`G` the \
         normalised training columns and a constant, singular values below 1 % of the largest cut), `G̃ a` on \
         the target: what the training features determine of the test functions; *rigid CE* the test \
         function pulled back through the rigid point map of `modlat::align::rigid_point_map` \
         (principal axes + ICP, never looks at HKS/WKS): how far apart a category's HKS/WKS are under a \
         plain geometric correspondence.\n",
    );
    if !ok.is_empty() {
        s.push_str(&why(&ok, sweep));
    }
    if !sweep.is_empty() {
        s.push_str(
            "\n## What the error depends on\n\nVariants of the training set and of the method (config \
             `[full.sweep]`), each on the same few categories; means over them (%). Method options not \
             named are the main run's.\n\n| variant | training | columns | SE | CE | dictionary loss | \
             nearest atom | per category SE / CE |\n|---|---|---|---|---|---|---|---|\n",
        );
        for v in sweep {
            let per: Vec<String> = v.per_category.iter().map(|(c, se, ce)| format!("{c} {se:.1} / {ce:.1}")).collect();
            s.push_str(&format!(
                "| {} | `{}` | {} | {:.2} | {:.2} | {:.2} | {:.2} | {}{} |\n",
                v.name,
                v.train,
                v.n_train,
                v.se,
                v.ce,
                v.dictionary_loss,
                v.nearest_atom,
                per.join(", "),
                if v.failures.is_empty() { String::new() } else { format!(" (failed: {})", v.failures.join("; ")) }
            ));
        }
    }
    s.push_str(
        "\n## Fig 6: a part-label function around a cycle of three shapes\n\nThe first human segmentation of each \
         category's first mesh as part indicators (area shares), carried 0 → 1 → 2 → 0; deviation \
         `‖f_cycle − f‖ / ‖f‖` (%) and the share of faces whose argmax label comes back.\n\n\
         | category | latent deviation | latent labels back | fmap deviation | fmap labels back |\n|---|---|---|---|---|\n",
    );
    for r in &ok {
        let c = |k: &str| r.cycle.get(k).map_or("– | –".to_string(), |(d, b)| format!("{d:.1} | {:.3}", b));
        s.push_str(&format!("| {} | {} | {} |\n", r.category, c("latent"), c("fmap")));
    }
    let failures: Vec<String> =
        results.iter().flat_map(|c| c.failures.iter().map(move |f| format!("- {}: {f}", c.category))).collect();
    if !failures.is_empty() {
        s.push_str("\n## Failures\n\n");
        s.push_str(&failures.join("\n"));
        s.push('\n');
    }
    if config.picture_size > 0 {
        s.push_str(
            "\n## Fig 4: transported HKS and WKS\n\nPer category: the fifth HKS of mesh 0, its latent transport to \
             mesh 1, the same HKS computed on mesh 1; then the same for the fifth WKS (viridis, 0 → 1):\n\n",
        );
        for r in &ok {
            s.push_str(&format!("![{}](table2_{}.png)\n", r.category, r.category.to_lowercase()));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use faer::Mat;

    use super::cache::{decode_block, encode_block};
    use super::{min_max, nearest_atom_error};

    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("table2");
    }

    #[test]
    fn a_cache_block_comes_back_bit_for_bit_and_only_under_its_key() {
        let m = Mat::from_fn(3, 2, |i, j| (i as f64 + 0.1) * (j as f64 - 0.7) / 3.0);
        let bytes = encode_block("Cup/21/k=60/{}", m.as_ref());
        let back = decode_block("Cup/21/k=60/{}", &bytes, 3, 2).expect("same key and size");
        assert!((0..3).all(|i| (0..2).all(|j| back[(i, j)].to_bits() == m[(i, j)].to_bits())));
        assert!(decode_block("Cup/22/k=60/{}", &bytes, 3, 2).is_none());
        assert!(decode_block("Cup/21/k=60/{}", &bytes, 4, 2).is_none());
        assert!(decode_block("Cup/21/k=60/{}", &bytes[..bytes.len() - 1], 3, 2).is_none());
    }

    #[test]
    fn min_max_maps_every_column_onto_the_unit_interval() {
        let m = Mat::from_fn(4, 2, |i, j| if j == 0 { [2.0, 4.0, 3.0, 6.0][i] } else { 5.0 });
        let n = min_max(m.as_ref());
        assert_eq!((0..4).map(|i| n[(i, 0)]).collect::<Vec<_>>(), vec![0.0, 0.5, 0.25, 1.0]);
        // A constant column has no normalised form: zeros.
        assert!((0..4).all(|i| n[(i, 1)] == 0.0));
    }

    #[test]
    fn nearest_atom_error_is_the_distance_to_the_closest_normalised_column() {
        // Training columns normalise to (0, 1, 0, 1) and (0, 0, 1, 1); the test
        // function (0, 1, 0, 0.5) is 0.5 from the first and √1.5 from the second,
        // with ‖f‖ = √1.25.
        let train = Mat::from_fn(4, 2, |i, j| 3.0 + 2.0 * [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]][i][j]);
        let f = Mat::from_fn(4, 1, |i, _| [0.0, 1.0, 0.0, 0.5][i]);
        let want = 100.0 * 0.5 / 1.25f64.sqrt();
        assert!((nearest_atom_error(f.as_ref(), train.as_ref()) - want).abs() < 1e-12);
    }
}
