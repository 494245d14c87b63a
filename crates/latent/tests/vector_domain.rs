//! The method on a domain that is not a mesh: rows are samples of any finite
//! domain (here pixels of a small image and points of a 1D signal), columns
//! are functions on it. Nothing in `ShapeModule` or `Transporter` reads a
//! mesh: the two domains even have different sizes and dimensions.
//!
//! The "frames" are a Gaussian pulse moving along a line (source, 1D) and a
//! disk moving along a diagonal (target, 2D image), driven by the same
//! parameter t, so frame j of one corresponds to frame j of the other.

// Test helpers outside #[test] functions: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use faer::Mat;
use modlat_deembed::LevenbergMarquardt;
use modlat_embedding::DiffusionOptions;
use modlat_latent::{ModuleOptions, ShapeModule, TransportOptions, Transporter};

const SAMPLES: usize = 150;
const SIDE: usize = 20;
const FRAMES: usize = 41;

/// Parameter of frame j in [0, 1].
fn t_of(j: usize) -> f64 {
    j as f64 / (FRAMES - 1) as f64
}

/// Centre of the pulse (in samples) at parameter t.
fn pulse_centre(t: f64) -> f64 {
    20.0 + 110.0 * t
}

/// Centre of the disk (in pixels, both axes) at parameter t.
fn disk_centre(t: f64) -> f64 {
    4.0 + 11.0 * t
}

/// 1D source frames: |V| = 150 samples × FRAMES.
fn pulses() -> Mat<f64> {
    Mat::from_fn(SAMPLES, FRAMES, |i, j| {
        let d = (i as f64 - pulse_centre(t_of(j))) / 6.0;
        (-0.5 * d * d).exp()
    })
}

/// 2D target frames: |Ṽ| = 20 × 20 pixels (row-major) × FRAMES; a soft disk of radius 3.
fn disks() -> Mat<f64> {
    Mat::from_fn(SIDE * SIDE, FRAMES, |p, j| {
        let (x, y) = ((p % SIDE) as f64, (p / SIDE) as f64);
        let c = disk_centre(t_of(j));
        let r = ((x - c).powi(2) + (y - c).powi(2)).sqrt();
        1.0 / (1.0 + ((r - 3.0) / 0.7).exp())
    })
}

fn cols(m: &Mat<f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(m.nrows(), idx.len(), |i, j| m[(i, idx[j])])
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

/// Intensity-weighted centroid (x, y) of an image.
fn centroid(img: &[f64]) -> (f64, f64) {
    let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
    for (p, &v) in img.iter().enumerate() {
        let v = v.max(0.0);
        sx += v * (p % SIDE) as f64;
        sy += v * (p / SIDE) as f64;
        s += v;
    }
    (sx / s, sy / s)
}

/// Modules on the even frames (21 of 41); normalisation off, as for pixel data.
fn modules() -> (ShapeModule, ShapeModule, Vec<usize>) {
    let train: Vec<usize> = (0..FRAMES).step_by(2).collect();
    let options = ModuleOptions {
        normalize: false,
        embedding: DiffusionOptions { k: 2, ..Default::default() },
        ..Default::default()
    };
    let (a, ra) = ShapeModule::build("pulse", "frames", vec![], cols(&pulses(), &train).as_ref(), &options).unwrap();
    let (b, rb) = ShapeModule::build("disk", "frames", vec![], cols(&disks(), &train).as_ref(), &options).unwrap();
    assert_eq!((ra.n_vertices, rb.n_vertices), (SAMPLES, SIDE * SIDE));
    (a, b, train)
}

#[test]
fn training_frames_transport_to_their_partners_across_domains_of_different_size() {
    let (a, b, train) = modules();
    let t = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    assert!(t.dropped().is_empty());
    let (src, dst) = (pulses(), disks());
    let (out, _) = t.transport_batch(cols(&src, &train).as_ref(), &LevenbergMarquardt::default()).unwrap();
    assert_eq!((out.nrows(), out.ncols()), (SIDE * SIDE, train.len()));
    for (k, &j) in train.iter().enumerate() {
        // z̃ = Ẽ E⁺ E_j = Ẽ_j, whose de-embedding is the atom itself: the partner frame.
        let e = rel(out.col_as_slice(k), dst.col_as_slice(j));
        assert!(e < 1e-6, "training frame {j}: relative error {e}");
    }
}

#[test]
fn held_out_frames_put_the_disk_where_the_pulse_says() {
    let (a, b, _) = modules();
    let t = Transporter::new(&a, &b, &TransportOptions::default()).unwrap();
    let (src, dst) = (pulses(), disks());
    let test: Vec<usize> = (1..FRAMES).step_by(2).collect();
    let (out, _) = t.transport_batch(cols(&src, &test).as_ref(), &LevenbergMarquardt::default()).unwrap();
    for (k, &j) in test.iter().enumerate() {
        let (x, y) = centroid(out.col_as_slice(k));
        let want = centroid(dst.col_as_slice(j));
        // Training frames are 0.55 px apart along each axis: the nearest one is off by 0.275 px.
        assert!((x - want.0).abs() < 0.1 && (y - want.1).abs() < 0.1, "frame {j}: ({x}, {y}) vs {want:?}");
        // And the image is closer to the truth than either neighbouring training frame.
        let e = rel(out.col_as_slice(k), dst.col_as_slice(j));
        let nearest =
            rel(dst.col_as_slice(j - 1), dst.col_as_slice(j)).min(rel(dst.col_as_slice(j + 1), dst.col_as_slice(j)));
        assert!(e < 0.05 && e < 0.5 * nearest, "frame {j}: relative error {e}, nearest training frame {nearest}");
    }
}
