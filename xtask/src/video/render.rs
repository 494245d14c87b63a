//! Rendering the 2D meshes to antialiased grayscale images with tiny-skia,
//! and the sequences of frames as |pixels| × frames matrices.

use anyhow::{Context, Result};
use faer::Mat;
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Transform};

use super::rig::{CANVAS, FRAMES, Mesh2, arm, boxes, pose};

/// Which of the two rigs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rig {
    /// The two hinged boxes (source of the transport).
    Boxes,
    /// The arm (target).
    Arm,
}

impl Rig {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Rig::Boxes => "boxes",
            Rig::Arm => "arm",
        }
    }

    /// The mesh of this rig at `frame`.
    pub fn mesh(self, frame: usize) -> Mesh2 {
        match self {
            Rig::Boxes => boxes(pose(frame)),
            Rig::Arm => arm(pose(frame)),
        }
    }
}

/// Renders `mesh` (canvas coordinates) white on black into a `size × size`
/// image: row-major intensities in [0, 1] (antialiased coverage, 8 bits).
///
/// All triangles go into one path, each turned counter-clockwise, filled
/// with the non-zero rule: the union of the triangles, without the seams
/// that filling them one by one would leave along shared edges.
pub fn render(mesh: &Mesh2, size: usize) -> Result<Vec<u8>> {
    let scale = size as f64 / CANVAS;
    let mut pb = PathBuilder::new();
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i]);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        let (b, c) = if area < 0.0 { (c, b) } else { (b, c) };
        pb.move_to((a[0] * scale) as f32, (a[1] * scale) as f32);
        pb.line_to((b[0] * scale) as f32, (b[1] * scale) as f32);
        pb.line_to((c[0] * scale) as f32, (c[1] * scale) as f32);
        pb.close();
    }
    let path = pb.finish().context("mesh has no drawable triangle")?;
    let side = u32::try_from(size).context("image size")?;
    let mut pixmap = Pixmap::new(side, side).context("image size must be positive")?;
    let mut paint = Paint::default();
    paint.set_color_rgba8(255, 255, 255, 255);
    paint.anti_alias = true;
    pixmap.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
    // Premultiplied RGBA on a transparent background: alpha is the coverage.
    Ok(pixmap.data().chunks_exact(4).map(|px| px[3]).collect())
}

/// One rendered sequence: 8-bit frames and their size.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Which rig.
    pub rig: Rig,
    /// Image side in pixels.
    pub size: usize,
    /// `FRAMES` images, row-major, `size²` bytes each.
    pub frames: Vec<Vec<u8>>,
}

impl Sequence {
    /// Renders all [`FRAMES`] frames of `rig` at `size × size`.
    pub fn render(rig: Rig, size: usize) -> Result<Self> {
        let frames = (0..FRAMES).map(|f| render(&rig.mesh(f), size)).collect::<Result<_>>()?;
        Ok(Self { rig, size, frames })
    }

    /// The frames as a matrix: rows are pixels (row-major), columns frames, values in [0, 1].
    pub fn matrix(&self) -> Mat<f64> {
        Mat::from_fn(self.size * self.size, self.frames.len(), |p, f| f64::from(self.frames[f][p]) / 255.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coverage(img: &[u8]) -> f64 {
        img.iter().map(|&v| f64::from(v) / 255.0).sum()
    }

    #[test]
    fn rendering_is_deterministic_to_the_byte() {
        for rig in [Rig::Arm, Rig::Boxes] {
            for f in [0, 77, 150] {
                assert_eq!(render(&rig.mesh(f), 128).unwrap(), render(&rig.mesh(f), 128).unwrap());
            }
        }
    }

    #[test]
    fn frames_are_antialiased_and_cover_the_mesh_area() {
        for rig in [Rig::Arm, Rig::Boxes] {
            for f in [0, 60, 119, 199] {
                let mesh = rig.mesh(f);
                let img = render(&mesh, 128).unwrap();
                // Not trivial: both black and white pixels, and partial coverage at the edges.
                assert!(img.contains(&0) && img.contains(&255), "{} frame {f}", rig.name());
                let partial = img.iter().filter(|&&v| v > 0 && v < 255).count();
                assert!(partial > 50, "{} frame {f}: {partial} edge pixels", rig.name());
                // Total coverage equals the area of the union; for the arm (no
                // overlap at frame 0) and the boxes (overlap of a 6.5 × 13 rectangle at
                // the hinge when straight) the area is known in closed form.
                if f == 0 {
                    let area: f64 = mesh
                        .triangles
                        .iter()
                        .map(|t| {
                            let [a, b, c] = t.map(|i| mesh.positions[i]);
                            0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs()
                        })
                        .sum();
                    let overlap = if rig == Rig::Boxes { 6.5 * 13.0 } else { 0.0 };
                    let got = coverage(&img);
                    assert!(
                        (got - (area - overlap)).abs() < 0.01 * area,
                        "{}: {got} vs {}",
                        rig.name(),
                        area - overlap
                    );
                }
            }
        }
    }

    #[test]
    fn sequences_have_200_frames_in_sync() {
        let arm = Sequence::render(Rig::Arm, 32).unwrap();
        let boxes = Sequence::render(Rig::Boxes, 32).unwrap();
        assert_eq!((arm.frames.len(), boxes.frames.len()), (FRAMES, FRAMES));
        assert_eq!(arm.matrix().nrows(), 32 * 32);
        // In sync: the height of the centre of mass rises and falls together in
        // both sequences (correlation ≈ 1), and a 10-frame lag would be visibly worse.
        let height = |s: &Sequence| -> Vec<f64> {
            s.frames
                .iter()
                .map(|img| {
                    let (mut m, mut my) = (0.0, 0.0);
                    for (p, &v) in img.iter().enumerate() {
                        m += f64::from(v);
                        my += f64::from(v) * (p / 32) as f64;
                    }
                    my / m
                })
                .collect()
        };
        let corr = |a: &[f64], b: &[f64]| -> f64 {
            let n = a.len() as f64;
            let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
            let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
            let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
            let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
            cov / (va * vb).sqrt()
        };
        let (ha, hb) = (height(&arm), height(&boxes));
        let same = corr(&ha, &hb);
        let lagged = corr(&ha[10..], &hb[..FRAMES - 10]);
        assert!(same > 0.99 && lagged < same - 0.02, "correlation {same}, lagged {lagged}");
    }
}
