//! Figure 10 (paper §4.2): video interpolation and extrapolation through the
//! latent space. Frames of the two synchronised sequences of [`crate::video`]
//! are the "descriptors" (rows = pixels, columns = frames); a module is built
//! on each sequence from the training frames, and the remaining *boxes*
//! frames are transported to synthesise the *arm* frames, scored by PSNR and
//! SSIM against the true arm frames.
//!
//! Protocols: interpolation trains on the first and last frames and every
//! `s`-th frame (paper: s = 20; the sweep over s shows how quality grows with
//! the number of training frames); extrapolation trains on the contiguous
//! flexing part (frames `0..120`) and synthesises the opening (`120..200`).
//! Baselines on the same frames: the nearest training frame (by distance
//! between boxes frames), linear blending of the two training frames around
//! the test frame in time, and the PCA / MDS embeddings through the same
//! module / transport / de-embedding machinery.

use std::path::Path;

use anyhow::{Result, bail};
use faer::{Mat, MatRef};
use modlat_deembed::Termination;
use modlat_dictionary::{Dictionary, DictionaryOptions};
use modlat_latent::Transporter;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::ExperimentArgs;
use crate::common::{Experiment, columns};
use modlat::{EmbeddingKind, MethodConfig};

use crate::method::{build_module, check, with_embedding};
use crate::video::images::{Gray, write_gif, write_png};
use crate::video::metrics::{psnr, ssim};
use crate::video::render::{Rig, Sequence};
use crate::video::rig::{FRAMES, pose};

/// Parameters of the experiment (`xtask/config/fig10.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Config {
    /// Image side in pixels.
    size: usize,
    /// Interpolation: every `interpolation_step`-th frame trains (paper: 20).
    interpolation_step: usize,
    /// Steps of the sweep over the number of training frames.
    sweep_steps: Vec<usize>,
    /// Extrapolation: the first `extrapolation_train` frames train (paper: 120).
    extrapolation_train: usize,
    /// Embeddings run through the latent machinery.
    embeddings: Vec<EmbeddingKind>,
    /// Method options (the embedding is overridden per row).
    method: MethodConfig,
    /// Diffusion bandwidth neighbours k measured on extrapolation and on the
    /// interpolations of `neighbors_steps`.
    neighbors_sweep: Vec<usize>,
    /// Interpolation steps the k sweep runs on.
    neighbors_steps: Vec<usize>,
    /// Dictionary rank caps measured on extrapolation (diffusion).
    rank_sweep: Vec<usize>,
    /// Test frames shown in a contact strip.
    strip_frames: usize,
    /// Every `gif_stride`-th test frame goes into the GIF.
    gif_stride: usize,
}

/// How a protocol splits the frames.
#[derive(Debug, Clone, Serialize)]
struct Protocol {
    name: String,
    train: Vec<usize>,
    test: Vec<usize>,
    /// Training frames left out because an earlier training frame has the same
    /// pixels in either sequence (the diffusion embedding rejects duplicate atoms).
    duplicates: Vec<usize>,
}

impl Protocol {
    fn interpolation(step: usize) -> Result<Self> {
        if step == 0 || step >= FRAMES {
            bail!("interpolation step {step} must lie in 1..{FRAMES}");
        }
        let mut train: Vec<usize> = (0..FRAMES).step_by(step).collect();
        if train.last() != Some(&(FRAMES - 1)) {
            train.push(FRAMES - 1);
        }
        let test = (0..FRAMES).filter(|f| !train.contains(f)).collect();
        Ok(Self { name: format!("interpolation/{step}"), train, test, duplicates: Vec::new() })
    }

    fn extrapolation(n: usize) -> Result<Self> {
        if !(2..FRAMES).contains(&n) {
            bail!("extrapolation training length {n} must lie in 2..{FRAMES}");
        }
        let (train, test) = ((0..n).collect(), (n..FRAMES).collect());
        Ok(Self { name: format!("extrapolation/{n}"), train, test, duplicates: Vec::new() })
    }

    /// Leaves out every training frame whose boxes or arm pixels equal those
    /// of an earlier training frame (it is neither trained on nor tested).
    fn without_duplicates(mut self, data: &Data) -> Self {
        let mut kept: Vec<usize> = Vec::new();
        for &f in &self.train {
            let same = |m: &Mat<f64>, j: usize| m.col(f) == m.col(j);
            if kept.iter().any(|&j| same(&data.boxes, j) || same(&data.arm, j)) {
                self.duplicates.push(f);
            } else {
                kept.push(f);
            }
        }
        self.train = kept;
        self
    }
}

/// A way of synthesising the test arm frames.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Method {
    /// Latent transport boxes → arm with this embedding.
    Latent(EmbeddingKind),
    /// The arm frame of the training boxes frame nearest the test boxes frame.
    Nearest,
    /// Linear blending in time of the training frames before and after.
    Blend,
    /// Not a method (it reads the true arm frame): its orthogonal projection on
    /// the span of the training arm frames, the best any output in that span
    /// (latent transport, blending, nearest) can do in PSNR.
    Projection,
}

impl Method {
    fn name(self) -> String {
        match self {
            Method::Latent(kind) => kind.name().to_string(),
            Method::Nearest => "nearest".into(),
            Method::Blend => "blend".into(),
            Method::Projection => "projection (bound)".into(),
        }
    }
}

/// What the latent machinery did.
#[derive(Debug, Clone, Serialize)]
struct Diagnostics {
    /// Dictionary rank of the boxes and arm modules.
    rank: [usize; 2],
    /// cond(E) of both modules.
    cond: [f64; 2],
    /// Training frames dropped by rank completion.
    dropped: usize,
    /// De-embeddings that ended beyond the atoms' reach (start returned).
    beyond_reach: usize,
    /// Largest de-embedding residual.
    max_residual: f64,
}

/// Scores of one method on one protocol.
#[derive(Debug, Clone, Serialize)]
struct Run {
    method: String,
    protocol: String,
    /// Embedding neighbours k and rank cap (latent methods).
    k: Option<usize>,
    max_rank: Option<usize>,
    n_train: usize,
    mean_psnr: f64,
    mean_ssim: f64,
    min_psnr: f64,
    frames: Vec<usize>,
    psnr: Vec<f64>,
    ssim: Vec<f64>,
    diagnostics: Option<Diagnostics>,
    /// Wall-clock seconds.
    seconds: f64,
}

impl Run {
    /// The same without the per-frame lists (sweeps keep the means only).
    fn summary(mut self) -> Self {
        self.frames.clear();
        self.psnr.clear();
        self.ssim.clear();
        self
    }
}

/// Both sequences as matrices (pixels × frames).
struct Data {
    size: usize,
    boxes: Mat<f64>,
    arm: Mat<f64>,
}

/// The synthesised test frames (pixels × test) of `method`, clamped to [0, 1].
fn synthesize(
    data: &Data,
    protocol: &Protocol,
    method: Method,
    config: &MethodConfig,
) -> Result<(Mat<f64>, Option<Diagnostics>)> {
    let (train, test) = (&protocol.train, &protocol.test);
    let out = match method {
        Method::Latent(kind) => {
            let config = check(&with_embedding(config, kind))?;
            let spec = format!("frames {:?}", train);
            let (boxes_train, arm_train) = (columns(data.boxes.as_ref(), train), columns(data.arm.as_ref(), train));
            let (a, b) = rayon::join(
                || build_module(&config, "boxes", &spec, boxes_train.as_ref()),
                || build_module(&config, "arm", &spec, arm_train.as_ref()),
            );
            let ((src, src_report), (dst, dst_report)) = (a?, b?);
            let transporter = Transporter::new(&src, &dst, &config.transport)?;
            let solver = config.solve.solver();
            let (moved, reports) =
                transporter.transport_batch(columns(data.boxes.as_ref(), test).as_ref(), solver.as_ref())?;
            let diagnostics = Diagnostics {
                rank: [src_report.rank, dst_report.rank],
                cond: [src_report.cond, dst_report.cond],
                dropped: transporter.dropped().len(),
                beyond_reach: reports.iter().filter(|r| r.termination == Termination::BeyondReach).count(),
                max_residual: reports.iter().map(|r| r.residual).fold(0.0, f64::max),
            };
            return Ok((clamp(moved.as_ref()), Some(diagnostics)));
        }
        Method::Nearest => {
            let picks: Vec<usize> = test
                .iter()
                .map(|&t| {
                    let d = |j: usize| (data.boxes.col(t) - data.boxes.col(j)).squared_norm_l2();
                    train.iter().copied().min_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap_or(t)
                })
                .collect();
            columns(data.arm.as_ref(), &picks)
        }
        Method::Blend => Mat::from_fn(data.arm.nrows(), test.len(), |p, k| {
            let t = test[k];
            let before = train.iter().copied().filter(|&j| j <= t).max();
            let after = train.iter().copied().filter(|&j| j >= t).min();
            match (before, after) {
                (Some(a), Some(b)) if b > a => {
                    let w = (t - a) as f64 / (b - a) as f64;
                    (1.0 - w) * data.arm[(p, a)] + w * data.arm[(p, b)]
                }
                (Some(a), _) | (None, Some(a)) => data.arm[(p, a)],
                (None, None) => 0.0,
            }
        }),
        Method::Projection => {
            let options = DictionaryOptions { max_rank: train.len(), ..DictionaryOptions::default() };
            let (dict, _, _) = Dictionary::fit(columns(data.arm.as_ref(), train).as_ref(), &options)?;
            let truth = columns(data.arm.as_ref(), test);
            clamp(dict.decode_mat(dict.encode_mat(truth.as_ref())?.as_ref(), faer::Par::Seq)?.as_ref())
        }
    };
    Ok((out, None))
}

fn clamp(m: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)].clamp(0.0, 1.0))
}

/// Runs and scores one method on one protocol; also returns the frames.
fn run(data: &Data, protocol: &Protocol, method: Method, config: &MethodConfig) -> Result<(Run, Mat<f64>)> {
    let t0 = std::time::Instant::now();
    let (got, diagnostics) = synthesize(data, protocol, method, config)?;
    let mut scores = Vec::with_capacity(protocol.test.len());
    for (k, &t) in protocol.test.iter().enumerate() {
        let (g, w) = (got.col_as_slice(k), data.arm.col_as_slice(t));
        scores.push((psnr(g, w)?, ssim(g, w, data.size)?));
    }
    let n = scores.len() as f64;
    let latent = matches!(method, Method::Latent(_));
    let run = Run {
        method: method.name(),
        protocol: protocol.name.clone(),
        k: latent.then_some(config.module.neighbors),
        max_rank: latent.then_some(config.module.max_rank),
        n_train: protocol.train.len(),
        mean_psnr: scores.iter().map(|s| s.0).sum::<f64>() / n,
        mean_ssim: scores.iter().map(|s| s.1).sum::<f64>() / n,
        min_psnr: scores.iter().map(|s| s.0).fold(f64::INFINITY, f64::min),
        frames: protocol.test.clone(),
        psnr: scores.iter().map(|s| s.0).collect(),
        ssim: scores.iter().map(|s| s.1).collect(),
        diagnostics,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((run, got))
}

/// Runs `cargo xtask fig10`.
pub fn run_experiment(args: &ExperimentArgs) -> Result<()> {
    let exp = Experiment::generated("fig10", args)?;
    let config: Config = exp.config(args)?;
    let (boxes, arm) =
        rayon::join(|| Sequence::render(Rig::Boxes, config.size), || Sequence::render(Rig::Arm, config.size));
    let data = Data { size: config.size, boxes: boxes?.matrix(), arm: arm?.matrix() };
    exp.progress(&format!("rendered 2 × {FRAMES} frames of {0} × {0}", config.size));
    let mut methods: Vec<Method> = config.embeddings.iter().map(|&k| Method::Latent(k)).collect();
    methods.extend([Method::Nearest, Method::Blend, Method::Projection]);
    let main =
        [Protocol::interpolation(config.interpolation_step)?, Protocol::extrapolation(config.extrapolation_train)?];
    let mut runs = Vec::new();
    for protocol in &main {
        let mut shown = Vec::new();
        for &method in &methods {
            let (r, frames) = run(&data, protocol, method, &config.method)?;
            exp.progress(&format!(
                "{} {}: PSNR {:.2} dB, SSIM {:.4}",
                protocol.name, r.method, r.mean_psnr, r.mean_ssim
            ));
            shown.push((r.method.clone(), frames));
            runs.push(r);
        }
        let stem = protocol.name.split('/').next().unwrap_or("protocol").to_string();
        strip(&exp.out.join(format!("fig10-{stem}.png")), &data, protocol, &shown, config.strip_frames)?;
        gif(&exp.out.join(format!("fig10-{stem}.gif")), &data, protocol, &shown[0].1, config.gif_stride)?;
        plot(&exp.out.join(format!("fig10-{stem}.svg")), protocol, &runs[runs.len() - methods.len()..])?;
    }
    let mut sweep = Vec::new();
    for &step in &config.sweep_steps {
        let protocol = Protocol::interpolation(step)?.without_duplicates(&data);
        for &method in &methods {
            let (r, _) = run(&data, &protocol, method, &config.method)?;
            exp.progress(&format!("sweep {} {}: PSNR {:.2} dB", protocol.name, r.method, r.mean_psnr));
            sweep.push(r.summary());
        }
    }
    let mut params = Vec::new();
    let mut k_protocols = Vec::new();
    for &step in &config.neighbors_steps {
        k_protocols.push(Protocol::interpolation(step)?.without_duplicates(&data));
    }
    k_protocols.push(main[1].clone());
    for protocol in &k_protocols {
        for &k in &config.neighbors_sweep {
            let mut method = config.method.clone();
            method.module.neighbors = k;
            let (r, _) = run(&data, protocol, Method::Latent(EmbeddingKind::Diffusion), &method)?;
            exp.progress(&format!("k = {k} {}: PSNR {:.2} dB", protocol.name, r.mean_psnr));
            params.push(r.summary());
        }
    }
    for &max_rank in &config.rank_sweep {
        let mut method = config.method.clone();
        method.module.max_rank = max_rank;
        let (r, _) = run(&data, &main[1], Method::Latent(EmbeddingKind::Diffusion), &method)?;
        exp.progress(&format!("rank ≤ {max_rank} {}: PSNR {:.2} dB", main[1].name, r.mean_psnr));
        params.push(r.summary());
    }
    let seconds = exp.elapsed();
    let markdown = report(&exp, &config, &main, &runs, &sweep, &params, seconds);
    // The PSNR of every main run inside and outside the training frames' range, as the table shows it.
    let split: Vec<(Option<f64>, Option<f64>)> = runs
        .iter()
        .map(|r| main.iter().find(|p| p.name == r.protocol).map_or((None, None), |p| split_by_range(r, p)))
        .collect();
    let json = json!({
        "experiment": "fig10",
        "quick": exp.quick,
        "config": config,
        "protocols": main,
        "runs": runs,
        "psnr_inside_outside": split,
        "sweep": sweep,
        "parameters": params,
        "ssim": { "window": crate::video::metrics::SSIM_WINDOW, "sigma": crate::video::metrics::SSIM_SIGMA },
        "seconds": seconds,
    });
    exp.write(&markdown, &json)
}

/// Mean PSNR of the test frames whose elbow angle lies inside (`true`) or
/// outside the range of the training frames.
fn split_by_range(run: &Run, protocol: &Protocol) -> (Option<f64>, Option<f64>) {
    let angles: Vec<f64> = protocol.train.iter().map(|&f| pose(f).elbow).collect();
    let (lo, hi) = angles.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let (mut inside, mut outside) = (Vec::new(), Vec::new());
    for (&f, &p) in run.frames.iter().zip(&run.psnr) {
        let a = pose(f).elbow;
        if a >= lo && a <= hi { inside.push(p) } else { outside.push(p) }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    (mean(&inside), mean(&outside))
}

fn report(
    exp: &Experiment,
    config: &Config,
    main: &[Protocol],
    runs: &[Run],
    sweep: &[Run],
    params: &[Run],
    seconds: f64,
) -> String {
    let mut md = String::new();
    md.push_str("# Figure 10: video interpolation and extrapolation\n\n");
    md.push_str(&format!(
        "Generated by `cargo xtask fig10{flag}` (`xtask/config/fig10.toml`, {kind} run) in {secs:.0} s. \
         Two synchronised {FRAMES}-frame sequences of {size} × {size} antialiased grayscale frames \
         (`cargo xtask video-data`: two hinged boxes and a skinned arm, one joint-angle curve); \
         pixels are the rows, frames the columns. Boxes frames are transported to arm frames; \
         PSNR (dB, peak 1) and SSIM (Wang et al. 2004, {w} × {w} Gaussian window, σ = {sigma}) per \
         synthesised frame against the true arm frame, averaged over the test frames. \
         Latent rows: diffusion k = {k}, dictionary rank ≤ {rank}, L-BFGS de-embedding; outputs clamped to [0, 1].\n\n",
        flag = if exp.quick { " --quick" } else { "" },
        size = config.size,
        kind = if exp.quick { "quick" } else { "full" },
        secs = seconds,
        w = crate::video::metrics::SSIM_WINDOW,
        sigma = crate::video::metrics::SSIM_SIGMA,
        k = config.method.module.neighbors,
        rank = config.method.module.max_rank,
    ));
    for protocol in main {
        let stem = protocol.name.split('/').next().unwrap_or("protocol");
        md.push_str(&format!(
            "## {} ({} training frames, {} test frames{})\n\n",
            protocol.name,
            protocol.train.len(),
            protocol.test.len(),
            if protocol.duplicates.is_empty() {
                String::new()
            } else {
                format!("; duplicate frames left out: {:?}", protocol.duplicates)
            }
        ));
        md.push_str(
            "\"Inside the training range\": test frames whose elbow angle lies between the smallest and the \
             largest angle of the training frames; \"outside\": the others (extrapolation in pose).\n\n",
        );
        md.push_str("| method | mean PSNR (dB) | min PSNR | mean SSIM | PSNR, angles inside the training range | PSNR, outside | notes |\n");
        md.push_str("|---|---|---|---|---|---|---|\n");
        for r in runs.iter().filter(|r| r.protocol == protocol.name) {
            let (inside, outside) = split_by_range(r, protocol);
            let f = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
            let notes = r.diagnostics.as_ref().map_or(String::new(), |d| {
                format!(
                    "rank {}/{}, cond {:.1e}/{:.1e}, dropped {}, beyond reach {}",
                    d.rank[0], d.rank[1], d.cond[0], d.cond[1], d.dropped, d.beyond_reach
                )
            });
            md.push_str(&format!(
                "| {} | {:.2} | {:.2} | {:.4} | {} | {} | {} |\n",
                r.method,
                r.mean_psnr,
                r.min_psnr,
                r.mean_ssim,
                f(inside),
                f(outside),
                notes
            ));
        }
        md.push_str(&format!(
            "\nContact strip `fig10-{stem}.png` ({} test frames evenly spaced; rows: boxes input, true arm, then {}). \
             Animation `fig10-{stem}.gif` (boxes | true arm | diffusion). Per-frame PSNR `fig10-{stem}.svg`.\n\n\
             ![contact strip](fig10-{stem}.png)\n\n![per-frame PSNR](fig10-{stem}.svg)\n\n",
            config.strip_frames,
            runs.iter()
                .filter(|r| r.protocol == protocol.name)
                .map(|r| r.method.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    md.push_str("## Quality against the number of training frames (interpolation)\n\n| step | training frames |");
    let names: Vec<String> =
        sweep.iter().filter(|r| r.protocol == sweep[0].protocol).map(|r| r.method.clone()).collect();
    for n in &names {
        md.push_str(&format!(" {n} PSNR / SSIM |"));
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(names.len()));
    md.push('\n');
    for step in &config.sweep_steps {
        let name = format!("interpolation/{step}");
        let rows: Vec<&Run> = sweep.iter().filter(|r| r.protocol == name).collect();
        md.push_str(&format!("| {step} | {} |", rows.first().map_or(0, |r| r.n_train)));
        for r in rows {
            md.push_str(&format!(" {:.2} / {:.4} |", r.mean_psnr, r.mean_ssim));
        }
        md.push('\n');
    }
    md.push_str("\n## Diffusion parameters\n\n| protocol | k | rank cap | mean PSNR | mean SSIM | dictionary rank | beyond reach |\n|---|---|---|---|---|---|---|\n");
    for r in params {
        let d = r.diagnostics.as_ref();
        md.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.4} | {} | {} |\n",
            r.protocol,
            r.k.unwrap_or(0),
            r.max_rank.unwrap_or(0),
            r.mean_psnr,
            r.mean_ssim,
            d.map_or(0, |d| d.rank[0]),
            d.map_or(0, |d| d.beyond_reach)
        ));
    }
    md
}

/// A contact strip: one column per shown test frame; rows boxes, true arm, then every method.
fn strip(path: &Path, data: &Data, protocol: &Protocol, shown: &[(String, Mat<f64>)], count: usize) -> Result<()> {
    let (s, gap) = (data.size, 2);
    let n = protocol.test.len();
    let count = count.clamp(1, n.max(1));
    let picks: Vec<usize> = (0..count).map(|i| (i * (n - 1)) / (count - 1).max(1)).collect();
    let rows = 2 + shown.len();
    let mut canvas = Gray::new(count * (s + gap) - gap, rows * (s + gap) - gap);
    canvas.pixels.fill(96);
    for (c, &k) in picks.iter().enumerate() {
        let t = protocol.test[k];
        let mut tiles = vec![data.boxes.col_as_slice(t).to_vec(), data.arm.col_as_slice(t).to_vec()];
        tiles.extend(shown.iter().map(|(_, m)| m.col_as_slice(k).to_vec()));
        for (r, tile) in tiles.iter().enumerate() {
            canvas.blit(&Gray::from_unit(s, s, tile)?, c * (s + gap), r * (s + gap));
        }
    }
    write_png(path, &canvas)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// An animated GIF of the test frames: boxes | true arm | synthesised.
fn gif(path: &Path, data: &Data, protocol: &Protocol, got: &Mat<f64>, stride: usize) -> Result<()> {
    let s = data.size;
    let mut frames = Vec::new();
    for (k, &t) in protocol.test.iter().enumerate().step_by(stride.max(1)) {
        let mut canvas = Gray::new(3 * s + 4, s);
        canvas.pixels.fill(96);
        let tiles = [data.boxes.col_as_slice(t), data.arm.col_as_slice(t), got.col_as_slice(k)];
        for (i, tile) in tiles.iter().enumerate() {
            canvas.blit(&Gray::from_unit(s, s, tile)?, i * (s + 2), 0);
        }
        frames.push(canvas);
    }
    write_gif(path, &frames, 8)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Per-frame PSNR of every method on one protocol.
fn plot(path: &Path, protocol: &Protocol, runs: &[Run]) -> Result<()> {
    let err = |e: &dyn std::fmt::Debug| anyhow::anyhow!("{e:?}");
    let hi = runs.iter().flat_map(|r| r.psnr.iter().copied()).fold(0.0, f64::max).min(80.0) + 2.0;
    let lo = runs.iter().flat_map(|r| r.psnr.iter().copied()).fold(f64::INFINITY, f64::min).max(0.0) - 2.0;
    let root = SVGBackend::new(path, (900, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Fig. 10, {}: PSNR of every synthesised arm frame", protocol.name), ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0f64..FRAMES as f64, lo.max(0.0)..hi)
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc("frame").y_desc("PSNR (dB)").draw().map_err(|e| err(&e))?;
    let colors = [RED, BLUE, GREEN, BLACK, MAGENTA, CYAN];
    for (i, r) in runs.iter().enumerate() {
        let color = colors[i % colors.len()];
        let points: Vec<(f64, f64)> = r.frames.iter().zip(&r.psnr).map(|(&f, &p)| (f as f64, p.min(hi))).collect();
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(1)))
            .map_err(|e| err(&e))?
            .label(r.method.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    println!("wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_config_tables_parse() {
        crate::common::assert_config_tables_parse::<super::Config>("fig10");
    }

    #[test]
    fn protocols_split_the_frames_as_the_paper_says() {
        let p = Protocol::interpolation(20).expect("valid step");
        // Extremal frames and every 20th: 0, 20, …, 180, 199.
        assert_eq!(p.train, vec![0, 20, 40, 60, 80, 100, 120, 140, 160, 180, 199]);
        assert_eq!(p.train.len() + p.test.len(), FRAMES);
        let e = Protocol::extrapolation(120).expect("valid length");
        assert_eq!((e.train.len(), e.test.first(), e.test.len()), (120, Some(&120), 80));
        assert!(Protocol::interpolation(0).is_err() && Protocol::extrapolation(200).is_err());
    }

    #[test]
    fn baselines_are_exact_where_they_should_be() {
        // Tiny frames: nearest is exact on a test frame equal to a training frame,
        // and blending between two equal frames returns that frame.
        let size = 16;
        let boxes = Sequence::render(Rig::Boxes, size).expect("render").matrix();
        let arm = Sequence::render(Rig::Arm, size).expect("render").matrix();
        let data = Data { size, boxes, arm };
        let p = Protocol { name: "t".into(), train: vec![0, 50, 100], test: vec![50, 75], duplicates: vec![] };
        let (near, _) = synthesize(&data, &p, Method::Nearest, &MethodConfig::default()).expect("nearest");
        assert_eq!(near.col_as_slice(0), data.arm.col_as_slice(50));
        let (blend, _) = synthesize(&data, &p, Method::Blend, &MethodConfig::default()).expect("blend");
        assert_eq!(blend.col_as_slice(0), data.arm.col_as_slice(50));
        let mid: Vec<f64> = (0..size * size).map(|i| 0.5 * data.arm[(i, 50)] + 0.5 * data.arm[(i, 100)]).collect();
        for (a, b) in blend.col_as_slice(1).iter().zip(&mid) {
            assert!((a - b).abs() < 1e-15);
        }
    }
}
