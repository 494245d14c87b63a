//! Table 3, collections to n = 1000: add a shape, open, transfer, all maps
//! from one shape, on an on-disk collection (modules `.mlsm` + the
//! append-only manifest `collection.jsonl`).
//!
//! Shapes: every mesh of the configured datasets (the 5k remeshed sets:
//! 4344–5002 vertices), sorted, then deterministic near-isometric variants
//! of them until `max(sizes)`: shape `s` is base `s mod B`, variant
//! `v = s div B` (v = 0 the mesh itself). A variant twists the mesh about the
//! longest axis of its bounding box by `α (t − ½)` and bends it about a
//! perpendicular axis by `β (t − ½)` (t ∈ [0, 1] along that axis), with `α`,
//! `β` drawn from a hash of (base, v) (|α| ≤ amplitude, |β| ≤ amplitude / 2
//! radians): a smooth rotation field, locally almost rigid. The variants live
//! in memory only; the collection directory under `target/` is removed at
//! the end unless `keep` is set.
//!
//! Adding a shape = its spectrum and descriptors (per shape, no collection
//! involved), its module (rayon across shapes when filling up to the next
//! n), writing its `.mlsm` and appending one manifest line. At every n the
//! last `adds` shapes before n are added one at a time and timed (the median
//! is reported); then one transfer (read the
//! manifest, read the two modules it names, efficient set-up, transport one
//! function) and all maps from shape 0 to the n − 1 others (each target read
//! lazily, rayon across targets) are timed, and the peak resident memory of
//! those operations is read from `/proc/self/status` (VmHWM, reset through
//! `/proc/self/clear_refs` first).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use modlat::MethodConfig;
use modlat_descriptors::DescriptorSpec;
use modlat_latent::{Collection, MANIFEST_LOG, ShapeModule, TransportMode, Transporter};
use modlat_mesh::TriMesh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::common::{Experiment, Shape, workspace_root};
use crate::method::{build_module, check};

/// Parameters of the collection scaling (`[full.collection]`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CollectionConfig {
    /// Dataset directories whose meshes are the bases.
    pub datasets: Vec<String>,
    /// Collection sizes n at which the measurements are taken.
    pub sizes: Vec<usize>,
    /// Eigenpairs per shape.
    pub k_spectrum: usize,
    /// Descriptor pool (scales resolved per shape).
    pub descriptors: String,
    /// Largest twist of a variant (radians).
    pub amplitude: f64,
    /// Collection directory (relative to the workspace root).
    pub dir: String,
    /// Keep the directory after the run.
    pub keep: bool,
    /// Shapes added one at a time (timed) at every n; the median is reported.
    pub adds: usize,
    /// Method options.
    #[serde(default)]
    pub method: MethodConfig,
}

/// Seconds of adding one shape, by phase.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct AddTimes {
    pub variant: f64,
    pub spectrum: f64,
    pub descriptors: f64,
    pub module: f64,
    pub write: f64,
    pub manifest_append: f64,
    /// All of the above.
    pub total: f64,
    /// Module + write + append: the part a collection could make depend on n.
    pub collection_part: f64,
}

/// Measurements at one n.
#[derive(Debug, Clone, Serialize)]
pub struct CollectionRow {
    pub n: usize,
    /// Adding one shape at n: the add of median total among the last `adds` shapes, added one at a time.
    pub add: AddTimes,
    /// Shapes added one at a time at this n.
    pub adds: usize,
    /// Median of their collection parts (module + write + append).
    pub collection_part_median: f64,
    /// Seconds to fill from the previous n (rayon across shapes).
    pub fill_seconds: f64,
    pub manifest_bytes: u64,
    pub module_bytes_per_shape: f64,
    /// Read and parse the manifest.
    pub open_seconds: f64,
    /// One transfer, manifest and two module reads included.
    pub transfer_seconds: f64,
    /// Its efficient pair set-up alone.
    pub setup_seconds: f64,
    /// All maps from shape 0 to the n − 1 others.
    pub all_from_one_seconds: f64,
    /// Peak resident memory of open + transfer + all-from-one (MiB).
    pub peak_mib: f64,
    /// Resident memory before them (MiB).
    pub resident_mib: f64,
}

struct Base {
    name: String,
    mesh: TriMesh,
    source: String,
}

struct Adder<'a> {
    dir: PathBuf,
    bases: Vec<Base>,
    spec: DescriptorSpec,
    spec_name: String,
    k: usize,
    amplitude: f64,
    method: &'a modlat::Method,
    collection: Mutex<Collection>,
}

impl Adder<'_> {
    fn add(&self, s: usize) -> Result<AddTimes> {
        let t0 = Instant::now();
        let base = &self.bases[s % self.bases.len()];
        let v = s / self.bases.len();
        let name = if v == 0 { base.name.clone() } else { format!("{}-v{v}", base.name) };
        let mesh =
            if v == 0 { base.mesh.clone() } else { variant(&base.mesh, s % self.bases.len(), v, self.amplitude)? };
        let t1 = Instant::now();
        let shape = Shape::from_mesh(&name, mesh, self.k).with_context(|| format!("spectrum of {name}"))?;
        let t2 = Instant::now();
        let resolved = self.spec.resolve(&shape.input())?;
        let desc = shape.descriptors(&resolved)?.normalized_min_max()?.values;
        let t3 = Instant::now();
        let module = build_module(self.method, shape.name(), &self.spec_name, desc.as_ref())?.0;
        drop((shape, desc));
        let t4 = Instant::now();
        let mut collection = self.collection.lock().map_err(|_| anyhow::anyhow!("collection lock poisoned"))?;
        let (member, bytes) = collection.add(&module, &format!("{}#v{v}", base.source))?;
        let path = self.dir.join(&member.file);
        std::fs::write(&path, &bytes).with_context(|| format!("writing {}", path.display()))?;
        let t5 = Instant::now();
        let manifest = self.dir.join(MANIFEST_LOG);
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&manifest)
            .with_context(|| format!("opening {}", manifest.display()))?;
        f.write_all(Collection::member_line(&member).as_bytes())?;
        drop(collection);
        let t6 = Instant::now();
        let s = |a: Instant, b: Instant| (b - a).as_secs_f64();
        Ok(AddTimes {
            variant: s(t0, t1),
            spectrum: s(t1, t2),
            descriptors: s(t2, t3),
            module: s(t3, t4),
            write: s(t4, t5),
            manifest_append: s(t5, t6),
            total: s(t0, t6),
            collection_part: s(t3, t6),
        })
    }
}

/// The deterministic near-isometric variant `v` of base `b` (module docs).
fn variant(mesh: &TriMesh, b: usize, v: usize, amplitude: f64) -> Result<TriMesh> {
    let hash = |salt: u64| {
        let mut x =
            (b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (v as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ salt;
        x ^= x >> 31;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 29;
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (alpha, beta) = (amplitude * hash(1), 0.5 * amplitude * hash(2));
    let p = mesh.positions();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for q in p {
        for c in 0..3 {
            lo[c] = lo[c].min(q[c]);
            hi[c] = hi[c].max(q[c]);
        }
    }
    let axis = (0..3).max_by(|&a, &c| (hi[a] - lo[a]).total_cmp(&(hi[c] - lo[c]))).unwrap_or(0);
    let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
    let centre: Vec<f64> = (0..3).map(|c| 0.5 * (lo[c] + hi[c])).collect();
    let extent = (hi[axis] - lo[axis]).max(f64::MIN_POSITIVE);
    let moved: Vec<[f64; 3]> = p
        .iter()
        .map(|q| {
            let t = (q[axis] - lo[axis]) / extent - 0.5;
            let mut r = [q[0] - centre[0], q[1] - centre[1], q[2] - centre[2]];
            // Twist about `axis`.
            let (s, c) = (alpha * t).sin_cos();
            let (a, bb) = (r[u], r[w]);
            r[u] = c * a - s * bb;
            r[w] = s * a + c * bb;
            // Bend: rotate in the (axis, u) plane by β t.
            let (s, c) = (beta * t).sin_cos();
            let (a, bb) = (r[axis], r[u]);
            r[axis] = c * a - s * bb;
            r[u] = s * a + c * bb;
            [r[0] + centre[0], r[1] + centre[1], r[2] + centre[2]]
        })
        .collect();
    Ok(TriMesh::new(moved, mesh.faces().to_vec())?)
}

/// Peak and current resident memory of this process in MiB (Linux), if readable.
fn memory() -> (f64, f64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |key: &str| {
        text.lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

fn reset_peak() {
    // "5" resets the peak resident set size (Linux ≥ 4.0); best effort.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn read_module(dir: &Path, collection: &Collection, name: &str) -> Result<ShapeModule> {
    let member = collection.member(name)?;
    let path = dir.join(&member.file);
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(collection.module_from_bytes(name, &bytes)?)
}

fn open(dir: &Path) -> Result<Collection> {
    let path = dir.join(MANIFEST_LOG);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(Collection::from_lines(&text)?)
}

/// A smooth function on a module's domain: its first dictionary atom mapped to [0, 1].
fn test_function(m: &ShapeModule) -> Vec<f64> {
    let col = m.dictionary().basis().col(0);
    let (lo, hi) = col.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    col.iter().map(|&v| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }).collect()
}

/// Runs the scaling measurements.
pub fn run(exp: &Experiment, config: &CollectionConfig) -> Result<Vec<CollectionRow>> {
    let mut sizes = config.sizes.clone();
    sizes.sort_unstable();
    sizes.dedup();
    if sizes.first().is_none_or(|&n| n == 0) {
        bail!("collection sizes must be ≥ 1");
    }
    let mut bases = Vec::new();
    for d in &config.datasets {
        let dir = exp.data.join(d);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("listing {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "off"))
            .collect();
        files.sort();
        for f in files {
            let mesh = modlat_io::read_mesh(&f).with_context(|| format!("reading {}", f.display()))?;
            let name = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            bases.push(Base {
                name,
                mesh,
                source: format!("{d}/{}", f.file_name().unwrap_or_default().to_string_lossy()),
            });
        }
    }
    if bases.is_empty() {
        bail!("no base meshes in {:?}", config.datasets);
    }
    exp.progress(&format!("collection: {} base meshes", bases.len()));
    let dir = workspace_root().join(&config.dir);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut method = check(&config.method)?;
    method.transport.mode = TransportMode::Efficient;
    let collection = Collection::new(&config.descriptors, method.module.options());
    std::fs::write(dir.join(MANIFEST_LOG), collection.header_line())?;
    let adder = Adder {
        dir: dir.clone(),
        bases,
        spec: config.descriptors.parse().with_context(|| format!("spec {:?}", config.descriptors))?,
        spec_name: config.descriptors.clone(),
        k: config.k_spectrum,
        amplitude: config.amplitude,
        method: &method,
        collection: Mutex::new(collection),
    };
    let solver = method.solve.solver();
    let mut rows = Vec::new();
    let mut have = 0;
    for &n in &sizes {
        // Fill in parallel up to the last `adds` shapes, then add those one at a time.
        let alone = config.adds.clamp(1, n - have);
        let t0 = Instant::now();
        let fill: Vec<usize> = (have..n - alone).collect();
        fill.par_iter().try_for_each(|&s| adder.add(s).map(|_| ()))?;
        let fill_seconds = t0.elapsed().as_secs_f64();
        let mut adds: Vec<AddTimes> = (n - alone..n).map(|s| adder.add(s)).collect::<Result<_>>()?;
        adds.sort_by(|a, b| a.total.total_cmp(&b.total));
        let add = adds[adds.len() / 2];
        let mut parts: Vec<f64> = adds.iter().map(|a| a.collection_part).collect();
        parts.sort_by(f64::total_cmp);
        let collection_part_median = parts[parts.len() / 2];
        have = n;
        reset_peak();
        let (_, resident_mib) = memory();
        let t0 = Instant::now();
        let c = open(&dir)?;
        let open_seconds = t0.elapsed().as_secs_f64();
        let members = c.members();
        let (first, last) = (&members[0].name, &members[members.len() - 1].name);
        // One transfer: manifest, two modules, set-up, transport.
        let t0 = Instant::now();
        let c1 = open(&dir)?;
        let (a, b) = (read_module(&dir, &c1, first)?, read_module(&dir, &c1, last)?);
        let ts = Instant::now();
        let t = Transporter::new(&a, &b, &method.transport)?;
        let setup_seconds = ts.elapsed().as_secs_f64();
        let f = test_function(&a);
        let out = t.transport(&f, solver.as_ref())?;
        if out.values.iter().any(|v| !v.is_finite()) {
            bail!("transfer {first} -> {last}: non-finite values");
        }
        let transfer_seconds = t0.elapsed().as_secs_f64();
        // All maps from shape 0.
        let t0 = Instant::now();
        members[1..].par_iter().try_for_each(|m| -> Result<()> {
            let target = read_module(&dir, &c, &m.name)?;
            let t = Transporter::new(&a, &target, &method.transport)?;
            t.transport(&f, solver.as_ref())?;
            Ok(())
        })?;
        let all_from_one_seconds = t0.elapsed().as_secs_f64();
        let (peak_mib, _) = memory();
        let manifest_bytes = std::fs::metadata(dir.join(MANIFEST_LOG))?.len();
        let module_bytes: u64 =
            members.iter().map(|m| std::fs::metadata(dir.join(&m.file)).map_or(0, |x| x.len())).sum();
        let row = CollectionRow {
            n,
            add,
            adds: alone,
            collection_part_median,
            fill_seconds,
            manifest_bytes,
            module_bytes_per_shape: module_bytes as f64 / n as f64,
            open_seconds,
            transfer_seconds,
            setup_seconds,
            all_from_one_seconds,
            peak_mib,
            resident_mib,
        };
        exp.progress(&format!(
            "collection n = {n:4}: add {:.3} s (collection part {:.4} s), fill {:.1} s, manifest {} B, module {:.0} kB, \
             transfer {:.4} s, all from one {:.2} s, peak {:.0} MiB",
            add.total,
            add.collection_part,
            fill_seconds,
            manifest_bytes,
            row.module_bytes_per_shape / 1e3,
            transfer_seconds,
            all_from_one_seconds,
            peak_mib
        ));
        rows.push(row);
    }
    if !config.keep {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
    }
    Ok(rows)
}
