//! A small orthographic, flat-shaded renderer of meshes coloured per vertex
//! label (z-buffered triangles), for the segmentation pictures; panels side
//! by side are written as one PNG.

use std::path::Path;

use anyhow::{Context, Result};
use modlat_mesh::{TriMesh, cross, dot, norm, sub};

/// Distinct colours (Tableau 10 and a few more) for label ranks.
const PALETTE: [[u8; 3]; 14] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
    [255, 221, 87],
    [0, 70, 120],
    [120, 200, 120],
    [90, 20, 60],
];

/// The colour of label rank `r`.
pub fn colour(rank: usize) -> [u8; 3] {
    PALETTE[rank % PALETTE.len()]
}

/// The principal axes of the vertex positions, largest variance first.
fn principal_axes(mesh: &TriMesh) -> ([f64; 3], [[f64; 3]; 3]) {
    let n = mesh.n_vertices() as f64;
    let mut mean = [0.0; 3];
    for p in mesh.positions() {
        for d in 0..3 {
            mean[d] += p[d] / n;
        }
    }
    let mut c = faer::Mat::<f64>::zeros(3, 3);
    for p in mesh.positions() {
        let q = sub(*p, mean);
        for i in 0..3 {
            for j in 0..3 {
                c[(i, j)] += q[i] * q[j];
            }
        }
    }
    let mut axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    if let Ok(eig) = c.self_adjoint_eigen(faer::Side::Lower) {
        let u = eig.U();
        // Eigenvalues ascend: the last column has the largest variance.
        for (k, col) in [2usize, 1, 0].iter().enumerate() {
            axes[k] = [u[(0, *col)], u[(1, *col)], u[(2, *col)]];
        }
    }
    (mean, axes)
}

/// One panel: `size` × `size` RGB pixels of `mesh`, viewed along its axis of
/// least variance, faces coloured by `face_colour` and shaded by the angle
/// of their normal to the view.
pub fn panel(mesh: &TriMesh, face_colour: &dyn Fn(usize) -> [u8; 3], size: usize) -> Vec<[u8; 3]> {
    let (mean, [ax, ay, az]) = principal_axes(mesh);
    let proj: Vec<[f64; 3]> = mesh
        .positions()
        .iter()
        .map(|p| {
            let q = sub(*p, mean);
            [dot(q, ax), dot(q, ay), dot(q, az)]
        })
        .collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &proj {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-12);
    let scale = (size as f64 - 4.0) / span;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let px = |p: &[f64; 3]| -> [f64; 3] {
        [size as f64 / 2.0 + (p[0] - centre[0]) * scale, size as f64 / 2.0 - (p[1] - centre[1]) * scale, p[2]]
    };
    let mut image = vec![[255u8; 3]; size * size];
    let mut depth = vec![f64::NEG_INFINITY; size * size];
    for (f, face) in mesh.faces().iter().enumerate() {
        let [a, b, c] = face.map(|v| px(&proj[v]));
        let n = cross(sub(proj[face[1]], proj[face[0]]), sub(proj[face[2]], proj[face[0]]));
        let len = norm(n);
        let shade = if len > 0.0 { 0.35 + 0.65 * (n[2] / len).abs() } else { 0.35 };
        let base = face_colour(f);
        let rgb = base.map(|x| (x as f64 * shade).round().clamp(0.0, 255.0) as u8);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as usize).min(size - 1);
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as usize).min(size - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (sx, sy) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((b[0] - sx) * (c[1] - sy) - (b[1] - sy) * (c[0] - sx)) / area;
                let w1 = ((c[0] - sx) * (a[1] - sy) - (c[1] - sy) * (a[0] - sx)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let k = y * size + x;
                if z > depth[k] {
                    depth[k] = z;
                    image[k] = rgb;
                }
            }
        }
    }
    image
}

/// Writes panels (each `size` × `size`) side by side as an RGB PNG.
pub fn write_panels(path: &Path, panels: &[Vec<[u8; 3]>], size: usize) -> Result<()> {
    let width = size * panels.len();
    let mut data = vec![0u8; width * size * 3];
    for (p, panel) in panels.iter().enumerate() {
        for y in 0..size {
            for x in 0..size {
                let k = (y * width + p * size + x) * 3;
                data[k..k + 3].copy_from_slice(&panel[y * size + x]);
            }
        }
    }
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width as u32, size as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header().with_context(|| format!("writing {}", path.display()))?;
    writer.write_image_data(&data).with_context(|| format!("writing {}", path.display()))?;
    writer.finish().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
