//! Descriptor set `hks:50,wks:50,curv:50` on TOSCA cat0 (27,894 vertices)
//! from a 200-eigenpair spectrum, whole and per family. The spectrum is
//! computed once outside the timed closures and exported, with the resolved
//! scales and modlat's values, to `target/bench-data/descriptors_cat0_k200.npz`
//! for the Python side (benches/python/descriptors_pyfm.py), which times
//! pyFM's HKS / WKS and scipy heat diffusion on exactly the same inputs.
//!
//! `contextual`: the contextual families of Kalogerakis et al. 2010 one by
//! one (`princ:8`, `pca:6`, `sdf:4`, `agd:11`, `gsc:9`, `spin:3`) on the
//! fixture wolf and on PSB `Human/2.off` (10,050 vertices), operators built
//! outside the timed closures.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::Mat;
use modlat_benches::data_dir;
use modlat_descriptors::{DescriptorInput, DescriptorSpec, Operators, ResolvedFamily};
use modlat_io::{NpyArray, read_mesh, write_npz};
use modlat_laplace::{Spectrum, SpectrumOptions};

fn matrix(m: &Mat<f64>) -> NpyArray {
    let (r, c) = (m.nrows(), m.ncols());
    NpyArray::matrix(r, c, (0..r * c).map(|i| m[(i / c, i % c)]).collect()).unwrap()
}

fn descriptors(c: &mut Criterion) {
    let Some(data) = data_dir() else {
        eprintln!("skipping descriptor benches");
        return;
    };
    let off = data.join("tosca_hires/cat0.off");
    if !off.is_file() {
        eprintln!("skipping descriptor benches: {} not found", off.display());
        return;
    }
    let mesh = read_mesh(&off).unwrap();
    let n = mesh.n_vertices();
    let k = 200;
    let spectrum = Spectrum::compute(&mesh, k, &SpectrumOptions::default()).unwrap();
    let ops = Operators::with_mass(&mesh, spectrum.mass.clone()).unwrap();
    let input = DescriptorInput::new().with_mesh(&mesh).with_spectrum(&spectrum).with_operators(&ops);
    let spec = DescriptorSpec::parse("hks:50,wks:50,curv:50").unwrap();
    let resolved = spec.resolve(&input).unwrap();
    let values = resolved.compute(&input).unwrap();

    // Export for the Python side.
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-data");
    std::fs::create_dir_all(&out).unwrap();
    let (mut hks_t, mut wks_e, mut wks_s, mut curv_t) = (vec![], vec![], 0.0, vec![]);
    for f in &resolved.families {
        match f {
            ResolvedFamily::Hks(h) => hks_t = h.times.clone(),
            ResolvedFamily::Wks(w) => (wks_e, wks_s) = (w.energies.clone(), w.sigma),
            ResolvedFamily::Curv(m) => curv_t = m.times.clone(),
            _ => {}
        }
    }
    write_npz(
        &out.join("descriptors_cat0_k200.npz"),
        &[
            ("evals", &NpyArray::vector(spectrum.evals.clone())),
            ("evecs", &matrix(&spectrum.evecs)),
            ("mass", &NpyArray::vector(spectrum.mass.diagonal.clone())),
            ("hks_times", &NpyArray::vector(hks_t)),
            ("wks_energies", &NpyArray::vector(wks_e)),
            ("wks_sigma", &NpyArray::vector(vec![wks_s])),
            ("curv_times", &NpyArray::vector(curv_t)),
            ("modlat_values", &matrix(&values.values)),
        ],
    )
    .unwrap();

    let only = |i: usize| modlat_descriptors::ResolvedSpec { families: vec![resolved.families[i].clone()] };
    let (hks, wks, curv) = (only(0), only(1), only(2));
    let mut group = c.benchmark_group("descriptors");
    group.sample_size(10);
    let id = format!("cat0/{n}v");
    group.bench_function(format!("{id}/hks50_wks50_curv50"), |b| {
        b.iter(|| {
            // Everything after the spectrum: L, M, the symbolic factorisation,
            // resolving the scales and the 150 columns.
            let ops = Operators::with_mass(&mesh, spectrum.mass.clone()).unwrap();
            let input = DescriptorInput::new().with_mesh(&mesh).with_spectrum(&spectrum).with_operators(&ops);
            spec.compute(&input).unwrap()
        })
    });
    group.bench_function(format!("{id}/hks50"), |b| b.iter(|| hks.compute(&input).unwrap()));
    group.bench_function(format!("{id}/wks50"), |b| b.iter(|| wks.compute(&input).unwrap()));
    group.bench_function(format!("{id}/curv50"), |b| b.iter(|| curv.compute(&input).unwrap()));
    group.bench_function(format!("{id}/operators"), |b| {
        b.iter(|| Operators::with_mass(&mesh, spectrum.mass.clone()).unwrap())
    });
    group.finish();
}

fn contextual(c: &mut Criterion) {
    let mut meshes = vec![("wolf0".to_string(), read_mesh(&modlat_benches::fixture("wolf0.off")).unwrap())];
    match data_dir().map(|d| d.join("psb/Human/2.off")) {
        Some(path) if path.is_file() => meshes.push(("psb-human2".to_string(), read_mesh(&path).unwrap())),
        _ => eprintln!("skipping the PSB mesh of the contextual benches"),
    }
    let mut group = c.benchmark_group("contextual");
    group.sample_size(10);
    for (label, mesh) in &meshes {
        let ops = Operators::new(mesh, modlat_laplace::MassKind::Barycentric).unwrap();
        let input = DescriptorInput::new().with_mesh(mesh).with_operators(&ops);
        for spec in ["princ:8", "pca:6", "sdf:4", "agd:11", "gsc:9", "spin:3"] {
            let resolved = DescriptorSpec::parse(spec).unwrap().resolve(&input).unwrap();
            let id = format!("{label}/{}v/{}", mesh.n_vertices(), spec.replace(':', ""));
            group.bench_function(id, |b| b.iter(|| resolved.compute(&input).unwrap()));
        }
    }
    group.finish();
}

criterion_group!(benches, descriptors, contextual);
criterion_main!(benches);
