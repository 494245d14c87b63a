//! Colormaps for writing per-vertex scalars as colours: piecewise-linear tables.

/// A colormap from `t ∈ [0, 1]` to 8-bit sRGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Colormap {
    /// matplotlib's perceptually uniform `viridis` (dark purple → yellow), 17 control points taken
    /// from its 256-entry table (entries 0, 16, …, 240, 255).
    #[default]
    Viridis,
    /// Moreland's diverging cool-warm map (blue → light grey → red), the 33 points of
    /// `CoolWarmFloat33` as used by matplotlib's `coolwarm`.
    Coolwarm,
}

/// `(t, [r, g, b])` control points of viridis, colours in [0, 1].
const VIRIDIS: [(f64, [f64; 3]); 17] = [
    (0.0 / 255.0, [0.267004, 0.004874, 0.329415]),
    (16.0 / 255.0, [0.282327, 0.094955, 0.417331]),
    (32.0 / 255.0, [0.278826, 0.175490, 0.483397]),
    (48.0 / 255.0, [0.258965, 0.251537, 0.524736]),
    (64.0 / 255.0, [0.229739, 0.322361, 0.545706]),
    (80.0 / 255.0, [0.199430, 0.387607, 0.554642]),
    (96.0 / 255.0, [0.172719, 0.448791, 0.557885]),
    (112.0 / 255.0, [0.149039, 0.508051, 0.557250]),
    (128.0 / 255.0, [0.127568, 0.566949, 0.550556]),
    (144.0 / 255.0, [0.120638, 0.625828, 0.533488]),
    (160.0 / 255.0, [0.157851, 0.683765, 0.501686]),
    (176.0 / 255.0, [0.246070, 0.738910, 0.452024]),
    (192.0 / 255.0, [0.369214, 0.788888, 0.382914]),
    (208.0 / 255.0, [0.515992, 0.831158, 0.294279]),
    (224.0 / 255.0, [0.678489, 0.863742, 0.189503]),
    (240.0 / 255.0, [0.845561, 0.887322, 0.099702]),
    (1.0, [0.993248, 0.906157, 0.143936]),
];

/// Moreland's CoolWarmFloat33 table: 33 equally spaced control points (t = i / 32).
const COOLWARM: [[f64; 3]; 33] = [
    [0.2298057, 0.298717966, 0.753683153],
    [0.26623388, 0.353094838, 0.801466763],
    [0.30386891, 0.406535296, 0.84495867],
    [0.342804478, 0.458757618, 0.883725899],
    [0.38301334, 0.50941904, 0.917387822],
    [0.424369608, 0.558148092, 0.945619588],
    [0.46666708, 0.604562568, 0.968154911],
    [0.509635204, 0.648280772, 0.98478814],
    [0.552953156, 0.688929332, 0.995375608],
    [0.596262162, 0.726149107, 0.999836203],
    [0.639176211, 0.759599947, 0.998151185],
    [0.681291281, 0.788964712, 0.990363227],
    [0.722193294, 0.813952739, 0.976574709],
    [0.761464949, 0.834302879, 0.956945269],
    [0.798691636, 0.849786142, 0.931688648],
    [0.833466556, 0.860207984, 0.901068838],
    [0.865395197, 0.86541021, 0.865395561],
    [0.897787179, 0.848937047, 0.820880546],
    [0.924127593, 0.827384882, 0.774508472],
    [0.944468518, 0.800927443, 0.726736146],
    [0.958852946, 0.769767752, 0.678007945],
    [0.96732803, 0.734132809, 0.628751763],
    [0.969954137, 0.694266682, 0.579375448],
    [0.966811177, 0.650421156, 0.530263762],
    [0.958003065, 0.602842431, 0.481775914],
    [0.943660866, 0.551750968, 0.434243684],
    [0.923944917, 0.49730856, 0.387970225],
    [0.89904617, 0.439559467, 0.343229596],
    [0.869186849, 0.378313092, 0.300267182],
    [0.834620542, 0.312874446, 0.259301199],
    [0.795631745, 0.24128379, 0.220525627],
    [0.752534934, 0.157246067, 0.184115123],
    [0.705673158, 0.01555616, 0.150232812],
];

impl Colormap {
    /// The colour at `t`, clamped to [0, 1] (NaN is treated as 0), linearly interpolated between
    /// the two neighbouring control points and rounded to 8 bits.
    pub fn rgb(&self, t: f64) -> [u8; 3] {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let c = match self {
            Self::Viridis => interpolate(VIRIDIS.iter().map(|&(t, c)| (t, c)), t),
            Self::Coolwarm => interpolate(COOLWARM.iter().enumerate().map(|(i, &c)| (i as f64 / 32.0, c)), t),
        };
        c.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
    }
}

/// Piecewise-linear interpolation through control points sorted by `t`, covering [0, 1].
fn interpolate(points: impl Iterator<Item = (f64, [f64; 3])>, t: f64) -> [f64; 3] {
    let mut prev: Option<(f64, [f64; 3])> = None;
    for (t1, c1) in points {
        match prev {
            Some((t0, c0)) if t <= t1 => {
                let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                return [0, 1, 2].map(|k| c0[k] + s * (c1[k] - c0[k]));
            }
            None if t <= t1 => return c1,
            _ => prev = Some((t1, c1)),
        }
    }
    prev.map_or([0.0; 3], |(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_match_the_published_tables() {
        // viridis: #440154 → #fde725; coolwarm: (59, 76, 192) → (180, 4, 38), mid (221, 221, 221).
        assert_eq!(Colormap::Viridis.rgb(0.0), [68, 1, 84]);
        assert_eq!(Colormap::Viridis.rgb(1.0), [253, 231, 37]);
        assert_eq!(Colormap::Coolwarm.rgb(0.0), [59, 76, 192]);
        assert_eq!(Colormap::Coolwarm.rgb(0.5), [221, 221, 221]);
        assert_eq!(Colormap::Coolwarm.rgb(1.0), [180, 4, 38]);
    }

    #[test]
    fn viridis_known_midpoints() {
        // matplotlib viridis(0.5) = #21918c, viridis(0.25) ≈ #3b528b.
        let close = |a: [u8; 3], b: [u8; 3]| a.iter().zip(b).all(|(&x, y)| x.abs_diff(y) <= 1);
        assert!(close(Colormap::Viridis.rgb(0.5), [33, 145, 140]), "{:?}", Colormap::Viridis.rgb(0.5));
        assert!(close(Colormap::Viridis.rgb(0.25), [59, 82, 139]), "{:?}", Colormap::Viridis.rgb(0.25));
    }

    #[test]
    fn clamps_outside_and_nan() {
        assert_eq!(Colormap::Viridis.rgb(-3.0), Colormap::Viridis.rgb(0.0));
        assert_eq!(Colormap::Viridis.rgb(7.0), Colormap::Viridis.rgb(1.0));
        assert_eq!(Colormap::Coolwarm.rgb(f64::NAN), Colormap::Coolwarm.rgb(0.0));
    }

    #[test]
    fn viridis_luminance_increases() {
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut last = -1.0;
        for i in 0..=100 {
            let l = lum(Colormap::Viridis.rgb(i as f64 / 100.0));
            assert!(l >= last - 0.8, "luminance dropped at {i}");
            last = l;
        }
    }
}
