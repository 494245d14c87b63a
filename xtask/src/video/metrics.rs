//! Image quality: PSNR and SSIM (Wang, Bovik, Sheikh, Simoncelli 2004,
//! "Image quality assessment: from error visibility to structural
//! similarity", eq. 13 with the 11 × 11 circular-symmetric Gaussian window of
//! σ = 1.5, K₁ = 0.01, K₂ = 0.03; the mean SSIM is over the windows that lie
//! wholly inside the image, as in the authors' reference code).

use anyhow::{Result, bail};

/// PSNR above this is reported as this (identical images).
pub const PSNR_CAP: f64 = 100.0;

/// Peak signal-to-noise ratio in dB of `got` against `want` (values in [0, 1],
/// peak 1): `10 log₁₀(1 / MSE)`, capped at [`PSNR_CAP`].
pub fn psnr(got: &[f64], want: &[f64]) -> Result<f64> {
    if got.len() != want.len() || got.is_empty() {
        bail!("PSNR of {} pixels against {}", got.len(), want.len());
    }
    let mse = got.iter().zip(want).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / got.len() as f64;
    if !mse.is_finite() {
        bail!("non-finite pixel in PSNR");
    }
    Ok(if mse <= 0.0 { PSNR_CAP } else { (10.0 * (1.0 / mse).log10()).min(PSNR_CAP) })
}

/// Side of the SSIM window.
pub const SSIM_WINDOW: usize = 11;
/// Standard deviation of the SSIM window.
pub const SSIM_SIGMA: f64 = 1.5;

/// The normalised 11 × 11 Gaussian window (row-major, sums to 1).
pub fn gaussian_window() -> Vec<f64> {
    let h = (SSIM_WINDOW / 2) as f64;
    let g: Vec<f64> = (0..SSIM_WINDOW * SSIM_WINDOW)
        .map(|k| {
            let (x, y) = ((k % SSIM_WINDOW) as f64 - h, (k / SSIM_WINDOW) as f64 - h);
            (-(x * x + y * y) / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp()
        })
        .collect();
    let s: f64 = g.iter().sum();
    g.into_iter().map(|v| v / s).collect()
}

/// Mean SSIM of two `side × side` images (row-major, dynamic range L = 1).
pub fn ssim(x: &[f64], y: &[f64], side: usize) -> Result<f64> {
    if x.len() != side * side || y.len() != side * side {
        bail!("SSIM of {} and {} pixels on a {side} × {side} image", x.len(), y.len());
    }
    if side < SSIM_WINDOW {
        bail!("SSIM needs images of at least {SSIM_WINDOW} × {SSIM_WINDOW}, got {side} × {side}");
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        bail!("non-finite pixel in SSIM");
    }
    let (c1, c2) = ((0.01f64).powi(2), (0.03f64).powi(2));
    let w = gaussian_window();
    let n = side - SSIM_WINDOW + 1;
    let mut total = 0.0;
    for r in 0..n {
        for c in 0..n {
            let (mut mx, mut my, mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (k, &wk) in w.iter().enumerate() {
                let p = (r + k / SSIM_WINDOW) * side + c + k % SSIM_WINDOW;
                let (a, b) = (x[p], y[p]);
                mx += wk * a;
                my += wk * b;
                xx += wk * a * a;
                yy += wk * b * b;
                xy += wk * a * b;
            }
            let (vx, vy, cxy) = (xx - mx * mx, yy - my * my, xy - mx * my);
            total += ((2.0 * mx * my + c1) * (2.0 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
        }
    }
    Ok(total / (n * n) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(side: usize) -> Vec<f64> {
        (0..side * side)
            .map(|p| 0.5 + 0.4 * ((p % side) as f64 * 0.7).sin() * ((p / side) as f64 * 0.3).cos())
            .collect()
    }

    #[test]
    fn window_is_normalised_symmetric_and_peaked() {
        let w = gaussian_window();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for r in 0..SSIM_WINDOW {
            for c in 0..SSIM_WINDOW {
                let v = w[r * SSIM_WINDOW + c];
                assert_eq!(v, w[c * SSIM_WINDOW + r]);
                assert_eq!(v, w[(SSIM_WINDOW - 1 - r) * SSIM_WINDOW + c]);
            }
        }
        // exp(-1/(2σ²)) between the centre and its neighbour.
        let ratio = w[5 * SSIM_WINDOW + 6] / w[5 * SSIM_WINDOW + 5];
        assert!((ratio - (-1.0 / 4.5f64).exp()).abs() < 1e-14);
    }

    #[test]
    fn identical_images_have_ssim_one() {
        let x = pattern(24);
        assert!((ssim(&x, &x, 24).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(psnr(&x, &x).unwrap(), PSNR_CAP);
    }

    #[test]
    fn constant_images_with_an_offset_give_the_luminance_term() {
        // x ≡ a, y ≡ a + c: σ = 0, so SSIM = (2a(a+c) + C₁) / (a² + (a+c)² + C₁) in every window.
        // a = 0.5, c = 0.1: (0.6 + 1e-4) / (0.61 + 1e-4) = 0.6001 / 0.6101.
        let (x, y) = (vec![0.5; 400], vec![0.6; 400]);
        assert!((ssim(&x, &y, 20).unwrap() - 0.6001 / 0.6101).abs() < 1e-12);
        // Black against white: (0 + C₁)/(1 + C₁) = 1e-4 / 1.0001.
        let (x, y) = (vec![0.0; 400], vec![1.0; 400]);
        assert!((ssim(&x, &y, 20).unwrap() - 1e-4 / 1.0001).abs() < 1e-15);
        // PSNR of a constant offset c: 10 log₁₀(1/c²) = 20 dB for c = 0.1.
        assert!((psnr(&[0.6; 400], &[0.5; 400]).unwrap() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn an_offset_on_a_pattern_keeps_structure_and_contrast() {
        // y = x + c keeps every window's variance and covariance: only luminance
        // drops: 1 − c² / (μ² + (μ + c)² + C₁) per window, which for window means
        // μ in [0.1, 0.9] (the pattern's range) and c = 0.1 lies in [0.8, 0.994].
        let x = pattern(24);
        let y: Vec<f64> = x.iter().map(|v| v + 0.1).collect();
        let s = ssim(&x, &y, 24).unwrap();
        assert!(s > 0.8 && s < 0.995, "{s}");
        // Negating the pattern around its mean destroys structure: SSIM < 0.
        let z: Vec<f64> = x.iter().map(|v| 1.0 - v).collect();
        assert!(ssim(&x, &z, 24).unwrap() < 0.0);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(ssim(&[0.0; 100], &[0.0; 100], 10).is_err());
        assert!(ssim(&[0.0; 400], &[0.0; 399], 20).is_err());
        assert!(psnr(&[f64::NAN], &[0.0]).is_err());
    }
}
