//! Point maps between two 5k-vertex shapes: a FAUST pair (tr_reg_080 →
//! tr_reg_084) and a non-isometric TOSCA pair (8_gorilla_01 → 8_man_01), with
//! the spectra (k = 100) computed once. Benches: the whole default point map
//! of `modlat pointmap` after the spectra (`pointmap/default`), its ZoomOut
//! alone from the fitted map (`zoomout`, k 50 → 100 by 5), the discrete
//! optimisation of both directions on the same schedule (`discrete`), one exact
//! nearest-neighbour search in 50 and 100 dimensions (`nearest_rows`), and
//! the per-shape preprocessing of a pair, the two spectra side by side
//! (`spectra_pair`). The pyFM side: `benches/python/compare_pointmap.py`.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use modlat::Shape;
use modlat::fmap::{
    DiscreteOptions, FmapEnergy, PipelineOptions, ZoomOutOptions, discrete_zoomout, nearest_rows, point_map_between,
    zoomout,
};
use modlat::pointmap::{PointMapOptions, point_map};
use modlat_benches::data_dir;

/// The bench pairs present in the shared data: (label, source path, target path).
fn pairs() -> Vec<(&'static str, std::path::PathBuf, std::path::PathBuf)> {
    let Some(dir) = data_dir() else { return Vec::new() };
    [
        ("faust_080_084", "faust_5k/tr_reg_080.off", "faust_5k/tr_reg_084.off"),
        ("tosca_gorilla01_man01", "tosca_nonisometric_5k/8_gorilla_01.off", "tosca_nonisometric_5k/8_man_01.off"),
    ]
    .into_iter()
    .map(|(label, a, b)| (label, dir.join(a), dir.join(b)))
    .filter(|(_, a, b)| a.is_file() && b.is_file())
    .collect()
}

fn pointmaps(c: &mut Criterion) {
    let mut group = c.benchmark_group("pointmap");
    group.sample_size(10);
    for (label, a, b) in pairs() {
        group.bench_function(format!("spectra_pair/{label}"), |bench| {
            bench.iter(|| {
                let (s, d) = rayon::join(|| Shape::load(&a, 100), || Shape::load(&b, 100));
                (s.unwrap(), d.unwrap())
            })
        });
        let (src, dst) = (Shape::load(&a, 100).unwrap(), Shape::load(&b, 100).unwrap());
        group.bench_function(format!("default/{label}"), |bench| {
            bench.iter(|| point_map(&src, &dst, &PointMapOptions::default()).unwrap())
        });
        let fit = PipelineOptions {
            energy: FmapEnergy { k_source: 50, k_target: 50, orientation: 0.1, ..Default::default() },
            zoomout: None,
            ..Default::default()
        };
        let (initial, report) =
            point_map_between((src.mesh(), src.spectrum()), (dst.mesh(), dst.spectrum()), &fit).unwrap();
        let schedule = ZoomOutOptions { k_start: 50, k_end: 100, step: 5 };
        group.bench_function(format!("zoomout/{label}"), |bench| {
            bench.iter(|| zoomout(src.spectrum(), dst.spectrum(), &initial, &schedule).unwrap())
        });
        let backward = report.fitted.source_to_target(dst.spectrum(), src.spectrum()).unwrap();
        let discrete = DiscreteOptions { schedule, ..DiscreteOptions::default() };
        group.bench_function(format!("discrete/{label}"), |bench| {
            bench.iter(|| discrete_zoomout(src.spectrum(), dst.spectrum(), &initial, &backward, &discrete).unwrap())
        });
        for k in [50, 100] {
            // Target rows against source rows in k dimensions (as ZoomOut's search at basis size k).
            let (p, q) = (dst.spectrum().evecs.subcols(0, k), src.spectrum().evecs.subcols(0, k));
            group.bench_function(format!("nearest_rows/{label}/k{k}"), |bench| {
                bench.iter(|| nearest_rows(q, p).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, pointmaps);
criterion_main!(benches);
