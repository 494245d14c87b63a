//! The whole per-shape pipeline through the façade, timed per stage: read
//! the mesh, its spectrum (operators and eigensolve), the descriptors of a
//! spec (scales resolved on the shape) and the module (dictionary, embedding,
//! de-embedder) with the default method. Prints one JSON line; the Python
//! side of the comparison is `benches/python/pipeline_python.py`, and
//! `benches/python/compare_pipeline.py` alternates the two.
//!
//! `cargo run --release -p modlat-benches --example pipeline -- MESH [K] [SPEC] [--export NPZ]`
//! (defaults K = 200, SPEC = `hks:50,wks:50,curv:50`); `--export` also writes
//! the spectrum, the resolved scales and the values for
//! `benches/python/descriptors_pyfm.py`; `--write DIR` also times writing
//! the spectrum (eigenvalues, the |V| × K eigenvectors, mass) as an `.npz`
//! the way `modlat spectrum` does (`modlat_io::write_npz_arrays`, eigenvectors
//! by columns, streamed, CRC-32, fsync, atomic rename) and the same bytes
//! from memory with a plain `std::fs::write` and with `write` + fsync, into DIR.

use std::error::Error;
use std::io::Write;
use std::time::Instant;

use faer::Mat;
use modlat::descriptors::ResolvedFamily;
use modlat::io::{NpyArray, NpzArray, read_mesh, write_npz, write_npz_arrays};
use modlat::{Method, Shape, spec_key};

fn matrix(m: &Mat<f64>) -> Result<NpyArray, Box<dyn Error>> {
    let (r, c) = (m.nrows(), m.ncols());
    Ok(NpyArray::matrix(r, c, (0..r * c).map(|i| m[(i / c, i % c)]).collect())?)
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut flag = |name: &str| -> Result<Option<String>, Box<dyn Error>> {
        match args.iter().position(|a| a == name) {
            Some(i) if i + 1 < args.len() => {
                let value = args.remove(i + 1);
                args.remove(i);
                Ok(Some(value))
            }
            Some(_) => Err(format!("{name} needs a path").into()),
            None => Ok(None),
        }
    };
    let export = flag("--export")?;
    let write_dir = flag("--write")?;
    let Some(path) = args.first() else {
        return Err("usage: pipeline MESH [K] [SPEC] [--export NPZ]".into());
    };
    let k: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let spec = args.get(2).cloned().unwrap_or_else(|| "hks:50,wks:50,curv:50".into());

    let t0 = Instant::now();
    let mesh = read_mesh(std::path::Path::new(path))?;
    let t1 = Instant::now();
    let shape = Shape::from_mesh("shape", mesh, k)?;
    let t2 = Instant::now();
    let resolved = shape.resolve(&spec)?;
    let values = shape.descriptors(&resolved)?;
    let t3 = Instant::now();
    // `Shape::module` would compute the descriptors again: build from these.
    let names = values.columns.iter().map(|c| c.name.clone()).collect();
    let (module, _) = Method::default().module.build("shape", &spec_key(&resolved), names, values.values.as_ref())?;
    let t4 = Instant::now();
    let secs = |a: Instant, b: Instant| (b - a).as_secs_f64();
    let mut writes = String::new();
    if let Some(dir) = write_dir {
        let dir = std::path::Path::new(&dir);
        let spectrum = shape.spectrum();
        // What `modlat spectrum --out` does: the eigenvectors by columns, streamed, CRC-32,
        // fsync, atomic rename.
        let t = Instant::now();
        let columns: Vec<&[f64]> = (0..spectrum.evecs.ncols())
            .map(|j| spectrum.evecs.col(j).try_as_col_major().map(|c| c.as_slice()).unwrap_or(&[]))
            .collect();
        let (evals, mass) =
            (NpyArray::vector(spectrum.evals.clone()), NpyArray::vector(spectrum.mass.diagonal.clone()));
        let npz = dir.join("pipeline-spectrum.npz");
        write_npz_arrays(
            &npz,
            &[
                ("evals", NpzArray::F64(&evals)),
                ("evecs", NpzArray::Columns { rows: spectrum.evecs.nrows(), columns: &columns }),
                ("mass", NpzArray::F64(&mass)),
            ],
        )?;
        let npz_seconds = t.elapsed().as_secs_f64();
        let bytes = std::fs::read(&npz)?;
        // The same bytes from memory: plain, and with fsync.
        let t = Instant::now();
        std::fs::write(dir.join("pipeline-plain.bin"), &bytes)?;
        let plain_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut file = std::fs::File::create(dir.join("pipeline-synced.bin"))?;
        file.write_all(&bytes)?;
        file.sync_all()?;
        drop(file);
        let synced_seconds = t.elapsed().as_secs_f64();
        writes = format!(
            ", \"npz_bytes\": {}, \"write_npz\": {npz_seconds}, \"write_plain\": {plain_seconds}, \"write_plain_fsync\": {synced_seconds}",
            bytes.len()
        );
    }
    println!(
        "{{\"n\": {}, \"k\": {k}, \"columns\": {}, \"rank\": {}, \"read\": {}, \"spectrum\": {}, \"descriptors\": {}, \"module\": {}, \"total\": {}{writes}}}",
        shape.n_vertices(),
        values.values.ncols(),
        module.dictionary().rank(),
        secs(t0, t1),
        secs(t1, t2),
        secs(t2, t3),
        secs(t3, t4),
        secs(t0, t4)
    );
    if let Some(out) = export {
        let (mut hks_t, mut wks_e, mut wks_s, mut curv_t) = (vec![], vec![], 0.0, vec![]);
        for f in &resolved.families {
            match f {
                ResolvedFamily::Hks(h) => hks_t = h.times.clone(),
                ResolvedFamily::Wks(w) => (wks_e, wks_s) = (w.energies.clone(), w.sigma),
                ResolvedFamily::Curv(m) => curv_t = m.times.clone(),
                _ => {}
            }
        }
        let spectrum = shape.spectrum();
        write_npz(
            std::path::Path::new(&out),
            &[
                ("evals", &NpyArray::vector(spectrum.evals.clone())),
                ("evecs", &matrix(&spectrum.evecs)?),
                ("mass", &NpyArray::vector(spectrum.mass.diagonal.clone())),
                ("hks_times", &NpyArray::vector(hks_t)),
                ("wks_energies", &NpyArray::vector(wks_e)),
                ("wks_sigma", &NpyArray::vector(vec![wks_s])),
                ("curv_times", &NpyArray::vector(curv_t)),
                ("modlat_values", &matrix(&values.values)?),
            ],
        )?;
    }
    Ok(())
}
