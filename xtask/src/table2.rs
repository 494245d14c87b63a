//! Table 2 (paper §4.1, "Training/Testing on different feature types") with
//! the pictures of Figs 4 and 6: latent spaces built on contextual features
//! on the Princeton Segmentation Benchmark, HKS and WKS transported between
//! the shapes of each category.
//!
//! Protocol, per category of `psb/` (3 meshes, each scaled to unit area so
//! that the descriptor scales resolved on the first mesh mean the same on
//! all three): one module per mesh trained on the contextual features
//! (`train`, min-max normalised per mesh, paper §4); the test functions
//! (`test`, 10 HKS + 10 WKS, also min-max normalised) are not in the
//! training set. Per test function `f` on mesh `S` and its counterpart `f̃`
//! on mesh `S̃` (the same descriptor computed there):
//! * SE (paper §4.1): `‖d(e(f)) − f‖ / ‖f‖` on `S`, averaged over the three
//!   meshes;
//! * CE: `‖T(f) − f̃‖ / ‖f̃‖` on the vertices of `S̃`, `T` the latent
//!   transport of Eq. 8, averaged over the six ordered pairs. PSB has no
//!   vertex correspondence between meshes; the paper's CE compares the
//!   transported function with the corresponding descriptor of the target,
//!   which lives on the target's vertices, so none is needed. The
//!   normalisation is by the target's own descriptor (the paper writes
//!   `‖f_k‖`; both are min-max normalised functions of unit-area shapes).
//!
//! For reference the same CE through the classical functional map fitted on
//! the same training features (`fmap`), and the "constant" baseline (CE of
//! predicting the mean of `f` everywhere, the error of a transfer that
//! keeps nothing of the function's shape).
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
}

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
        .mesh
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
    let faces = member.shape.mesh.faces();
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

fn run_category(exp: &Experiment, config: &Config, category: &str) -> Result<CategoryResult> {
    let t0 = std::time::Instant::now();
    let dir = exp.data.join("psb").join(category);
    let ids = mesh_ids(&dir)?;
    let members: Vec<Member> =
        ids.par_iter().map(|id| load_member(&dir, id, config.k_spectrum)).collect::<Result<_>>()?;
    let input = members[0].shape.input();
    let train_spec = DescriptorSpec::parse(&config.train)?.resolve(&input).context("resolving the training set")?;
    let test_spec = DescriptorSpec::parse(&config.test)?.resolve(&input).context("resolving the test set")?;
    let train: Vec<Mat<f64>> =
        members.par_iter().map(|m| Ok(m.shape.descriptors(&train_spec)?.values)).collect::<Result<_>>()?;
    let test = members.iter().map(|m| m.shape.descriptors(&test_spec)).collect::<Result<Vec<_>>>()?;
    let families: Vec<String> = test[0].columns.iter().map(|c| c.family.clone()).collect();
    exp.progress(&format!(
        "{category}: {} meshes, {} training and {} test columns",
        members.len(),
        train[0].ncols(),
        test[0].len()
    ));
    let method = check(&config.method)?;
    let modules: Vec<ShapeModule> = members
        .par_iter()
        .zip(&train)
        .map(|(m, d)| Ok(build_module(&method, &m.shape.name, &config.train, d.as_ref())?.0))
        .collect::<Result<_>>()?;
    let mut r = CategoryResult {
        category: category.into(),
        meshes: ids.clone(),
        vertices: members.iter().map(|m| m.shape.mesh.n_vertices()).collect(),
        n_train: train[0].ncols(),
        n_test: test[0].len(),
        ranks: modules.iter().map(|m| m.dictionary().rank()).collect(),
        ..Default::default()
    };
    let solver = method.solve.solver();
    // Self-error: d(e(f)) on every mesh, and the dictionary loss.
    let mut losses = Vec::new();
    for (m, (module, t)) in modules.iter().zip(&test).enumerate() {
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
        r.se_per_mesh.push(se);
        let dict = module.dictionary();
        let projected: Vec<Vec<f64>> = (0..f.ncols())
            .map(|j| -> Result<Vec<f64>> { Ok(dict.decode(&dict.encode(&column(f.as_ref(), j))?)?) })
            .collect::<Result<_>>()?;
        let projected = Mat::from_fn(f.nrows(), f.ncols(), |i, j| projected[j][i]);
        losses.push(mean(&column_errors_percent(projected.as_ref(), f.as_ref(), f.as_ref())?));
        exp.progress(&format!("{category}: SE on {} {se:.2}%", ids[m]));
    }
    r.se = mean(&r.se_per_mesh);
    r.dictionary_loss = mean(&losses);
    // Cross-errors, functional-map reference, constant baseline.
    let (mut ce_all, mut fmap_all, mut const_all) = (Vec::new(), Vec::new(), Vec::new());
    let mut by_family: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let mut picture: Vec<Vec<[u8; 3]>> = Vec::new();
    for i in 0..members.len() {
        for j in 0..members.len() {
            if i == j {
                continue;
            }
            let (f, want) = (&test[i].values, &test[j].values);
            let latent = modlat::transfer(&modules[i], &modules[j], &method)?;
            let moved = latent.transfer(f.as_ref())?.values;
            let cols = column_errors_percent(moved.as_ref(), want.as_ref(), want.as_ref())?;
            for (c, fam) in cols.iter().zip(&families) {
                by_family.entry(fam.clone()).or_default().push(*c);
            }
            let ce = mean(&cols);
            r.ce_per_pair.push((i, j, ce));
            ce_all.push(ce);
            let (src, tgt) = (&members[i].shape.spectrum, &members[j].shape.spectrum);
            match FunctionalMap::fit(src, tgt, train[i].as_ref(), train[j].as_ref(), &config.fmap) {
                Ok((c, _)) => {
                    let moved_f = FmapTransfer::new(&c, src, tgt).transfer(f.as_ref())?.values;
                    fmap_all.push(mean(&column_errors_percent(moved_f.as_ref(), want.as_ref(), want.as_ref())?));
                }
                Err(e) => r.failures.push(format!("fmap {} -> {}: {e}", ids[i], ids[j])),
            }
            let constant =
                Mat::from_fn(want.nrows(), f.ncols(), |_, c| f.col(c).iter().sum::<f64>() / f.nrows() as f64);
            const_all.push(mean(&column_errors_percent(constant.as_ref(), want.as_ref(), want.as_ref())?));
            exp.progress(&format!("{category}: CE {} -> {} {ce:.2}%", ids[i], ids[j]));
            if i == 0 && j == 1 && config.picture_size > 0 {
                // One HKS and one WKS column: source, transported, target's own.
                for fam in ["hks", "wks"] {
                    let Some(c) = families.iter().enumerate().filter(|(_, f)| *f == fam).map(|(c, _)| c).nth(4) else {
                        continue;
                    };
                    let s = column(f.as_ref(), c);
                    let (t, w) = (column(moved.as_ref(), c), column(want.as_ref(), c));
                    let size = config.picture_size;
                    picture.push(render::panel(
                        &members[0].shape.mesh,
                        &{
                            let col = face_colours(&members[0], &s, 0.0, 1.0);
                            move |k| col[k]
                        },
                        size,
                    ));
                    for v in [t, w] {
                        let col = face_colours(&members[1], &v, 0.0, 1.0);
                        picture.push(render::panel(&members[1].shape.mesh, &|k| col[k], size));
                    }
                }
            }
        }
    }
    r.ce = mean(&ce_all);
    r.fmap_ce = mean(&fmap_all);
    r.constant_ce = mean(&const_all);
    r.ce_by_family = by_family.into_iter().map(|(k, v)| (k, mean(&v))).collect();
    if !picture.is_empty() {
        let p = exp.out.join(format!("table2_{}.png", category.to_lowercase()));
        render::write_panels(&p, &picture, config.picture_size)?;
    }
    // Fig 6: the part indicators of mesh 0 around 0 → 1 → 2 → 0.
    if members.len() >= 3 {
        let seg = &members[0].segs[0];
        let labels = LabelSet::of(seg)?;
        let start = face_label_shares(&members[0].shape.mesh, seg, &labels)?;
        let order = [0usize, 1, 2, 0];
        let latent: Vec<_> = order
            .windows(2)
            .map(|w| modlat::transfer(&modules[w[0]], &modules[w[1]], &method))
            .collect::<Result<_, _>>()?;
        let refs: Vec<&dyn Transfer> = latent.iter().map(|t| t as &dyn Transfer).collect();
        let back = around(&refs, start.as_ref())?;
        r.cycle.insert("latent".into(), cycle_scores(&members[0], start.as_ref(), back.as_ref(), seg)?);
        let fmaps: Vec<FunctionalMap> = order
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                FunctionalMap::fit(
                    &members[a].shape.spectrum,
                    &members[b].shape.spectrum,
                    train[a].as_ref(),
                    train[b].as_ref(),
                    &config.fmap,
                )
                .map(|x| x.0)
            })
            .collect::<Result<_, _>>()?;
        let seams: Vec<FmapTransfer<'_>> = order
            .windows(2)
            .zip(&fmaps)
            .map(|(w, c)| FmapTransfer::new(c, &members[w[0]].shape.spectrum, &members[w[1]].shape.spectrum))
            .collect();
        let refs: Vec<&dyn Transfer> = seams.iter().map(|t| t as &dyn Transfer).collect();
        let back = around(&refs, start.as_ref())?;
        r.cycle.insert("fmap".into(), cycle_scores(&members[0], start.as_ref(), back.as_ref(), seg)?);
    }
    r.seconds = t0.elapsed().as_secs_f64();
    Ok(r)
}

/// Runs the experiment.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    let Some(exp) = Experiment::start("table2", args)? else { return Ok(()) };
    let config: Config = exp.config(args)?;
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
    let markdown = markdown(&config, &results, exp.elapsed());
    let json = json!({ "config": config, "categories": results, "paper": PAPER, "seconds": exp.elapsed() });
    exp.write(&markdown, &json)
}

fn markdown(config: &Config, results: &[CategoryResult], seconds: f64) -> String {
    let ok: Vec<&CategoryResult> = results.iter().filter(|r| r.failures.is_empty() || r.n_test > 0).collect();
    let mut s = String::new();
    s.push_str("# Table 2: HKS / WKS transported on latent spaces of contextual features (PSB)\n\n");
    s.push_str(&format!(
        "Generated by `cargo xtask table2` (config `xtask/config/table2.toml`, {seconds:.0} s). Per category \
         of the Princeton Segmentation Benchmark (3 meshes, each scaled to unit area): one latent space per \
         mesh trained on `{}` ({} columns, min-max normalised); test functions `{}` ({} columns, not in the \
         training set); {} eigenpairs. SE = `‖d(e(f)) − f‖ / ‖f‖` on each mesh, CE = `‖T(f) − f̃‖ / ‖f̃‖` on \
         the target's vertices (`f̃` the same descriptor computed on the target; no vertex correspondence \
         needed), over the 6 ordered pairs. dictionary loss: `‖f − U Uᵀ f‖ / ‖f‖` on the module's dictionary (a floor of SE); `fmap`: the same CE through the classical functional map fitted \
         on the training features (k = {}); `constant`: CE of predicting the function's mean. The paper's \
         columns are its Table 2 (628 features of Kalogerakis et al. 2010). All in %.\n\n",
        config.train,
        ok.first().map_or(0, |r| r.n_train),
        config.test,
        ok.first().map_or(0, |r| r.n_test),
        config.k_spectrum,
        config.fmap.k_source
    ));
    s.push_str(
        "| category | SE | CE | CE hks | CE wks | paper SE | paper CE | dictionary loss | fmap CE | constant CE | ranks |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let (mut below, mut total) = (0, 0);
    for r in &ok {
        let p = paper(&r.category);
        if let Some((pce, _)) = p {
            total += 1;
            if r.ce <= pce {
                below += 1;
            }
        }
        let fam = |k: &str| r.ce_by_family.get(k).map_or("–".to_string(), |v| format!("{v:.2}"));
        s.push_str(&format!(
            "| {} | {:.2} | {:.2} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {} |\n",
            r.category,
            r.se,
            r.ce,
            fam("hks"),
            fam("wks"),
            p.map_or("–".into(), |x| format!("{:.2}", x.1)),
            p.map_or("–".into(), |x| format!("{:.2}", x.0)),
            r.dictionary_loss,
            r.fmap_ce,
            r.constant_ce,
            r.ranks.iter().map(|x| x.to_string()).collect::<Vec<_>>().join("/")
        ));
    }
    let m = |f: &dyn Fn(&CategoryResult) -> f64| mean(&ok.iter().map(|r| f(r)).collect::<Vec<_>>());
    let pm =
        |f: &dyn Fn((f64, f64)) -> f64| mean(&ok.iter().filter_map(|r| paper(&r.category)).map(f).collect::<Vec<_>>());
    s.push_str(&format!(
        "| **mean** | {:.2} | {:.2} | | | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | |\n\nCE at or below the paper's in {below} of \
         {total} categories.\n",
        m(&|r| r.se),
        m(&|r| r.ce),
        pm(&|x| x.1),
        pm(&|x| x.0),
        m(&|r| r.dictionary_loss),
        m(&|r| r.fmap_ce),
        m(&|r| r.constant_ce)
    ));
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
    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("table2");
    }
}
