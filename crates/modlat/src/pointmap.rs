//! Point-to-point maps between two [`Shape`]s, by every method `modlat
//! pointmap` offers: one implementation that the CLI, the Python package and
//! the experiments call, so that a method name means the same map everywhere.
//!
//! Methods ([`PointMapMethod`]), measured in `docs/experiments/fig7.md`:
//! * `shells` (default): `modlat_match::match_pair` — intrinsic (orientation-aware
//!   functional maps) and rigid hypotheses, each refined by a smooth-shells alignment in the
//!   product space of coordinates, normals and spectral coordinates, the best fit kept;
//! * `fmap-orient-zoomout`: `modlat_fmap::point_map_between` —
//!   100 WKS of unit `L²(M)` norm, the functional-map energy (descriptor,
//!   resolvent Laplacian mask, descriptor commutativity and the
//!   orientation-preserving term of Ren et al. 2018, k = 50) solved exactly,
//!   then ZoomOut (Melzi et al. 2019) from k to k-max by step;
//! * `fmap-orient-discrete`: the same fit, its map in both directions refined
//!   together by the discrete optimisation of Ren et al. 2021 (bijective
//!   ZoomOut, `modlat_fmap::discrete_zoomout`) on the same schedule;
//! * `fmap-energy-zoomout`: the same without the orientation term;
//! * `pool-fmap-zoomout`: a functional map fitted on the latent spaces'
//!   training pool `hks:50,wks:50,curv:50` (scales resolved on the source,
//!   columns of unit `L²(M)` norm; descriptor, Laplacian and
//!   descriptor-commutativity terms), then ZoomOut;
//! * `fmap`, `fmap-zoomout`: the classical WKS functional map (`wks:100`,
//!   min-max columns), without and with ZoomOut;
//! * `descriptor-nn`, `descriptor-nn-zoomout`: nearest neighbours in the
//!   (min-max normalised) pool descriptor space, without and with ZoomOut.
//!
//! Every functional map is fitted from the target to the source, so that the
//! point map it encodes goes from the source to the target.
//!
//! Every result carries a [`Confidence`] (`modlat_match::assess`: how well a smooth
//! orientation-preserving deformation explains the map, and how much of it is reversed),
//! whatever the method, so maps of different methods can be compared and a failed one told
//! from a good one without ground truth; below [`CONFIDENCE_WARNING`] it probably holds a
//! flipped or misplaced part.

use faer::Mat;
use modlat_descriptors::ResolvedSpec;
use modlat_fmap::{
    DiscreteOptions, FmapEnergy, FmapOptions, FunctionalMap, PipelineOptions, PipelineReport, ZoomOutOptions,
    discrete_zoomout, nearest_point_map, point_map_between, zoomout,
};
pub use modlat_match::{CONFIDENCE_WARNING, Confidence, MatchOptions, MatchReport};
use modlat_transfer::PointMap;

use crate::{Error, Shape};

/// The descriptor pool of the latent spaces, used by the `pool-*` and `descriptor-nn*` methods.
pub const POOL_SPEC: &str = "hks:50,wks:50,curv:50";

/// How a point map is computed (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum PointMapMethod {
    /// Intrinsic and rigid hypotheses refined by smooth shells, the best fit kept (the default).
    #[default]
    Shells,
    /// WKS functional-map energy with the orientation term, then ZoomOut.
    FmapOrientZoomout,
    /// The same fit, both directions refined together by bijective ZoomOut.
    FmapOrientDiscrete,
    /// WKS functional-map energy without the orientation term, then ZoomOut.
    FmapEnergyZoomout,
    /// Functional map on the hks/wks/curv pool, then ZoomOut.
    PoolFmapZoomout,
    /// Classical WKS functional map.
    Fmap,
    /// Classical WKS functional map, then ZoomOut.
    FmapZoomout,
    /// Nearest neighbours in descriptor space.
    DescriptorNn,
    /// Nearest neighbours in descriptor space, then ZoomOut.
    DescriptorNnZoomout,
}

impl PointMapMethod {
    /// Every method, in the order of the module docs.
    pub const ALL: [PointMapMethod; 9] = [
        PointMapMethod::Shells,
        PointMapMethod::FmapOrientZoomout,
        PointMapMethod::FmapOrientDiscrete,
        PointMapMethod::FmapEnergyZoomout,
        PointMapMethod::PoolFmapZoomout,
        PointMapMethod::Fmap,
        PointMapMethod::FmapZoomout,
        PointMapMethod::DescriptorNn,
        PointMapMethod::DescriptorNnZoomout,
    ];

    /// The method's kebab-case name (`fmap-orient-zoomout`, ...).
    pub fn name(self) -> &'static str {
        match self {
            PointMapMethod::Shells => "shells",
            PointMapMethod::FmapOrientZoomout => "fmap-orient-zoomout",
            PointMapMethod::FmapOrientDiscrete => "fmap-orient-discrete",
            PointMapMethod::FmapEnergyZoomout => "fmap-energy-zoomout",
            PointMapMethod::PoolFmapZoomout => "pool-fmap-zoomout",
            PointMapMethod::Fmap => "fmap",
            PointMapMethod::FmapZoomout => "fmap-zoomout",
            PointMapMethod::DescriptorNn => "descriptor-nn",
            PointMapMethod::DescriptorNnZoomout => "descriptor-nn-zoomout",
        }
    }

    /// Whether ZoomOut refines the initial map.
    pub fn refines(self) -> bool {
        !matches!(self, PointMapMethod::Shells | PointMapMethod::Fmap | PointMapMethod::DescriptorNn)
    }

    /// Eigenpairs each shape needs for this method with `options`.
    pub fn eigenpairs_needed(self, options: &PointMapOptions) -> usize {
        match self {
            PointMapMethod::Shells => options.matching.eigenpairs_needed(),
            m if m.refines() => options.k_max,
            _ => options.k,
        }
    }

    /// Eigenpairs worth computing for this method (at least [`Self::eigenpairs_needed`]).
    pub fn eigenpairs_wanted(self, options: &PointMapOptions) -> usize {
        match self {
            PointMapMethod::Shells => options.matching.eigenpairs_wanted(),
            m => m.eigenpairs_needed(options),
        }
    }
}

impl std::str::FromStr for PointMapMethod {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        PointMapMethod::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| Error::Config {
            field: "point-map method".into(),
            why: format!(
                "'{s}' is not one of {}",
                PointMapMethod::ALL.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ")
            ),
        })
    }
}

/// The options of [`point_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct PointMapOptions {
    /// The method.
    pub method: PointMapMethod,
    /// Size of the functional map (basis size of the fit, ZoomOut's first k).
    pub k: usize,
    /// ZoomOut's last basis size: both shapes need at least this many eigenpairs.
    pub k_max: usize,
    /// ZoomOut's growth of k per iteration.
    pub step: usize,
    /// The options of the `shells` method.
    pub matching: MatchOptions,
}

impl Default for PointMapOptions {
    fn default() -> Self {
        PointMapOptions {
            method: PointMapMethod::default(),
            k: 50,
            k_max: 100,
            step: 5,
            matching: MatchOptions::default(),
        }
    }
}

impl PointMapOptions {
    fn check(&self, src: &Shape, dst: &Shape) -> Result<(), Error> {
        let bad = |why: String| Err(Error::Config { field: "point map".into(), why });
        if self.k == 0 || self.k > self.k_max || self.step == 0 {
            return bad(format!(
                "need 0 < k <= k-max and step > 0 (got k {}, k-max {}, step {})",
                self.k, self.k_max, self.step
            ));
        }
        if self.method == PointMapMethod::Shells {
            self.matching.check()?;
        }
        let needed = self.method.eigenpairs_needed(self);
        for shape in [src, dst] {
            let have = shape.spectrum().evals.len();
            if have < needed {
                return bad(format!("{} has {have} eigenpairs, the map needs {needed}", shape.name()));
            }
        }
        Ok(())
    }
}

/// A point map with its confidence and what the method did.
#[derive(Debug, Clone)]
pub struct PointMapResult {
    /// For every source vertex, its image on the target.
    pub map: PointMap,
    /// How far the map can be trusted (module docs).
    pub confidence: Confidence,
    /// The `shells` method's hypotheses and timings (`None` for the other methods).
    pub report: Option<MatchReport>,
    /// ZoomOut's basis size at every iteration (empty without ZoomOut).
    pub zoomout_sizes: Vec<usize>,
    /// Vertices whose image changed at every ZoomOut iteration.
    pub zoomout_changed: Vec<usize>,
}

/// Eigenpairs the confidence of a map uses (fewer when a shape has fewer).
const CONFIDENCE_EIGENPAIRS: usize = 100;

/// The [`Confidence`] of any point map from `src` to `dst` (module docs).
pub fn confidence(src: &Shape, dst: &Shape, map: &PointMap) -> Result<Confidence, Error> {
    if map.from_vertices() != src.n_vertices() || map.to_vertices() != dst.n_vertices() {
        return Err(Error::Config {
            field: "point map".into(),
            why: format!(
                "the map goes from {} to {} vertices, the shapes have {} and {}",
                map.from_vertices(),
                map.to_vertices(),
                src.n_vertices(),
                dst.n_vertices()
            ),
        });
    }
    let k = CONFIDENCE_EIGENPAIRS.min(src.spectrum().len()).min(dst.spectrum().len());
    Ok(modlat_match::assess(
        (src.mesh(), src.spectrum()),
        (dst.mesh(), dst.spectrum()),
        map.images(),
        k,
        modlat_match::ASSESS_NORMAL_WEIGHT,
    )?)
}

/// The point map from `src` to `dst` by `options.method` (module docs).
pub fn point_map(src: &Shape, dst: &Shape, options: &PointMapOptions) -> Result<PointMapResult, Error> {
    options.check(src, dst)?;
    let (s, d) = (src.spectrum(), dst.spectrum());
    let (k, k_max) = (options.k, options.k_max);
    // A functional map fitted dst → src: its target-to-source map goes src → dst.
    let fitted = |spec: &str, unit: bool| -> Result<PointMap, Error> {
        let resolved = src.resolve(spec)?;
        let (fs, fd) = (fmap_descriptors(src, &resolved, unit)?, fmap_descriptors(dst, &resolved, unit)?);
        let fmap_options = FmapOptions {
            k_source: k,
            k_target: k,
            laplacian_weight: 1.0,
            commutativity_weight: 0.1,
            commutativity_descriptors: 25,
            ..FmapOptions::default()
        };
        let (c, _) = FunctionalMap::fit(d, s, fd.as_ref(), fs.as_ref(), &fmap_options)?;
        Ok(c.target_to_source(d, s)?)
    };
    let nn = || -> Result<PointMap, Error> {
        let resolved = src.resolve(POOL_SPEC)?;
        let (fs, fd) = (fmap_descriptors(src, &resolved, false)?, fmap_descriptors(dst, &resolved, false)?);
        Ok(nearest_point_map(fs.as_ref(), fd.as_ref())?)
    };
    let energy = |orientation: f64| -> Result<(PointMap, PipelineReport), Error> {
        let pipeline = PipelineOptions {
            energy: FmapEnergy { k_source: k, k_target: k, orientation, ..Default::default() },
            zoomout: None,
            ..Default::default()
        };
        Ok(point_map_between((src.mesh(), s), (dst.mesh(), d), &pipeline)?)
    };
    let schedule = ZoomOutOptions { k_start: k, k_end: k_max, step: options.step };
    let finish = |map: PointMap, report: Option<MatchReport>, sizes: Vec<usize>, changed: Vec<usize>| {
        let confidence = match &report {
            Some(r) => r.confidence,
            None => confidence(src, dst, &map)?,
        };
        Ok(PointMapResult { map, confidence, report, zoomout_sizes: sizes, zoomout_changed: changed })
    };
    let initial = match options.method {
        PointMapMethod::Shells => {
            let (map, report) = modlat_match::match_pair((src.mesh(), s), (dst.mesh(), d), &options.matching)?;
            return finish(map, Some(report), Vec::new(), Vec::new());
        }
        PointMapMethod::FmapOrientDiscrete => {
            let (src_to_dst, report) = energy(0.1)?;
            // The fit goes dst → src: its source-to-target map goes dst → src.
            let dst_to_src = report.fitted.source_to_target(d, s)?;
            let discrete = DiscreteOptions { schedule, ..DiscreteOptions::default() };
            let out = discrete_zoomout(s, d, &src_to_dst, &dst_to_src, &discrete)?;
            return finish(out.ab, None, out.report.sizes, out.report.changed_ab);
        }
        PointMapMethod::FmapOrientZoomout => energy(0.1)?.0,
        PointMapMethod::FmapEnergyZoomout => energy(0.0)?.0,
        PointMapMethod::PoolFmapZoomout => fitted(POOL_SPEC, true)?,
        PointMapMethod::Fmap | PointMapMethod::FmapZoomout => fitted("wks:100", false)?,
        PointMapMethod::DescriptorNn | PointMapMethod::DescriptorNnZoomout => nn()?,
    };
    if !options.method.refines() {
        return finish(initial, None, Vec::new(), Vec::new());
    }
    let z = zoomout(s, d, &initial, &schedule)?;
    finish(z.map, None, z.report.sizes, z.report.changed)
}

/// Descriptors of `spec` on a shape for a functional-map fit: min-max
/// columns, or columns of unit `L²(M)` norm.
pub fn fmap_descriptors(shape: &Shape, spec: &ResolvedSpec, unit_mass_norm: bool) -> Result<Mat<f64>, Error> {
    let d = shape.descriptors(spec)?;
    if !unit_mass_norm {
        return Ok(d.normalized_min_max()?.values);
    }
    let m = &shape.spectrum().mass.diagonal;
    let mut norms = Vec::with_capacity(d.values.ncols());
    for (j, column) in d.columns.iter().enumerate() {
        let n = d.values.col(j).iter().zip(m).map(|(f, w)| w * f * f).sum::<f64>().sqrt();
        if !(n > 0.0 && n.is_finite()) {
            return Err(Error::Config {
                field: "descriptors".into(),
                why: format!("descriptor '{}' on {} has zero or non-finite norm", column.name, shape.name()),
            });
        }
        norms.push(n);
    }
    let raw = d.values;
    Ok(Mat::from_fn(raw.nrows(), raw.ncols(), |i, j| raw[(i, j)] / norms[j]))
}

/// A smooth colour per vertex: the coordinates along the principal axes of the mesh, each
/// scaled to [40, 255] as red, green and blue — the colour field `modlat pointmap --ply` and
/// fig7's pictures pull back through a map, so that a flip shows as swapped colours.
pub fn coordinate_colours(mesh: &modlat_mesh::TriMesh) -> Vec<[u8; 3]> {
    let p = mesh.positions();
    let n = p.len().max(1) as f64;
    let c = [0, 1, 2].map(|k| p.iter().map(|q| q[k]).sum::<f64>() / n);
    let cov = Mat::from_fn(3, 3, |a, b| p.iter().map(|q| (q[a] - c[a]) * (q[b] - c[b])).sum::<f64>() / n);
    let axes: Vec<[f64; 3]> = match cov.self_adjoint_eigen(faer::Side::Lower) {
        Ok(e) => (0..3).rev().map(|j| [e.U()[(0, j)], e.U()[(1, j)], e.U()[(2, j)]]).collect(),
        Err(_) => vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };
    let coords: Vec<[f64; 3]> =
        p.iter().map(|q| [0, 1, 2].map(|a| (0..3).map(|k| (q[k] - c[k]) * axes[a][k]).sum::<f64>())).collect();
    let range =
        |a: usize| coords.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x[a]), hi.max(x[a])));
    let ranges = [range(0), range(1), range(2)];
    coords
        .iter()
        .map(|x| {
            [0, 1, 2].map(|a| {
                let (lo, hi) = ranges[a];
                let t = if hi > lo { (x[a] - lo) / (hi - lo) } else { 0.5 };
                (40.0 + 215.0 * t).round().clamp(0.0, 255.0) as u8
            })
        })
        .collect()
}
