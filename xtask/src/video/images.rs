//! Writing 8-bit grayscale images: PNG (contact strips, frames) and animated
//! GIF (sequences), through the `png` and `gif` crates.

use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result, bail};

/// An 8-bit grayscale image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` intensities.
    pub pixels: Vec<u8>,
}

impl Gray {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, pixels: vec![0; width * height] }
    }

    /// From intensities in [0, 1] (clamped, rounded).
    pub fn from_unit(width: usize, height: usize, values: &[f64]) -> Result<Self> {
        if values.len() != width * height {
            bail!("{} values for a {width} × {height} image", values.len());
        }
        let pixels = values.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
        Ok(Self { width, height, pixels })
    }

    /// Copies `tile` with its top-left corner at (`x`, `y`) (clipped).
    pub fn blit(&mut self, tile: &Gray, x: usize, y: usize) {
        for r in 0..tile.height.min(self.height.saturating_sub(y)) {
            for c in 0..tile.width.min(self.width.saturating_sub(x)) {
                self.pixels[(y + r) * self.width + x + c] = tile.pixels[r * tile.width + c];
            }
        }
    }
}

/// Writes `image` as an 8-bit grayscale PNG.
pub fn write_png(path: &Path, image: &Gray) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder =
        png::Encoder::new(BufWriter::new(file), u32::try_from(image.width)?, u32::try_from(image.height)?);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header().with_context(|| format!("writing {}", path.display()))?;
    writer.write_image_data(&image.pixels).with_context(|| format!("writing {}", path.display()))?;
    writer.finish().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Writes `frames` (equal sizes) as a looping animated GIF with a 256-level
/// gray palette, `delay` hundredths of a second per frame.
pub fn write_gif(path: &Path, frames: &[Gray], delay: u16) -> Result<()> {
    let Some(first) = frames.first() else { bail!("no frames for {}", path.display()) };
    if frames.iter().any(|f| f.width != first.width || f.height != first.height) {
        bail!("frames of different sizes for {}", path.display());
    }
    let palette: Vec<u8> = (0..=255u8).flat_map(|v| [v, v, v]).collect();
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let (w, h) = (u16::try_from(first.width)?, u16::try_from(first.height)?);
    let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, &palette)?;
    encoder.set_repeat(gif::Repeat::Infinite)?;
    for f in frames {
        let mut frame = gif::Frame::from_indexed_pixels(w, h, f.pixels.clone(), None);
        frame.delay = delay;
        encoder.write_frame(&frame).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
