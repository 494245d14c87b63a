//! The CI smoke run of the fuzz targets (fuzz/, libFuzzer on nightly; see docs/hardening.md) on
//! the stable toolchain: every committed seed of every target, and a few thousand deterministic
//! mutations of each (byte flips, truncations, insertions, deletions, duplicated chunks, extreme
//! integers written over the bytes), through the same calls as the fuzz targets. Any panic fails.
//! The regression inputs found by fuzzing live beside the seeds, so they replay here too.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

fn seeds(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds").join(target);
    let mut out: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no seeds in {}", dir.display());
    out
}

/// xorshift64*: deterministic mutations without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
}

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len().max(1));
        match rng.below(7) {
            0 if !b.is_empty() => b[at] ^= 1 << rng.below(8),
            1 => b.truncate(at),
            2 => b.insert(at.min(b.len()), rng.next() as u8),
            3 if !b.is_empty() => {
                let end = (at + 1 + rng.below(16)).min(b.len());
                b.drain(at..end);
            }
            4 if !b.is_empty() => {
                let end = (at + 1 + rng.below(32)).min(b.len());
                let chunk = b[at..end].to_vec();
                let to = rng.below(b.len());
                b.splice(to..to, chunk);
            }
            5 => {
                let extreme: &[u8] = match rng.below(6) {
                    0 => &u64::MAX.to_le_bytes(),
                    1 => &(u32::MAX as u64).to_le_bytes(),
                    2 => b"18446744073709551615",
                    3 => b"-1",
                    4 => b"nan",
                    _ => b"99999999999",
                };
                let end = (at + extreme.len()).min(b.len());
                b.splice(at.min(b.len())..end, extreme.iter().copied());
            }
            _ => {
                if !b.is_empty() {
                    b[at] = b"0123456789 \n-.e"[rng.below(15)];
                }
            }
        }
    }
    b
}

fn replay(target: &str, mutations_per_seed: usize, run: impl Fn(&[u8])) {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ target.len() as u64);
    for (path, seed) in seeds(target) {
        let inputs = std::iter::once(seed.clone()).chain((0..mutations_per_seed).map(|_| mutate(&mut rng, &seed)));
        for (n, input) in inputs.enumerate() {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&input)));
            assert!(outcome.is_ok(), "{target}: {} mutation {n} panics; input {:?}", path.display(), input);
        }
    }
}

fn mesh_target(ext: &str) -> impl Fn(&[u8]) + '_ {
    move |data| {
        let Ok(raw) = modlat_io::parse_raw(Path::new(&format!("fuzz.{ext}")), data) else { return };
        let _ = modlat_mesh::validate(&raw.positions, &raw.faces);
        if let Ok(mesh) = modlat_mesh::TriMesh::new(raw.positions, raw.faces) {
            let _ = modlat_mesh::repair(&mesh, modlat_mesh::RepairOptions::all());
        }
    }
}

#[test]
fn off_seeds_and_mutations() {
    replay("off", 3000, mesh_target("off"));
}

#[test]
fn obj_seeds_and_mutations() {
    replay("obj", 3000, mesh_target("obj"));
}

#[test]
fn ply_seeds_and_mutations() {
    replay("ply", 3000, mesh_target("ply"));
}

#[test]
fn npy_npz_seeds_and_mutations() {
    replay("npy", 3000, |data| {
        if let Ok(a) = modlat_io::decode_npy(Path::new("fuzz.npy"), data) {
            assert_eq!(a.data.len(), a.shape.iter().product::<usize>());
        }
        if let Ok(arrays) = modlat_io::decode_npz(Path::new("fuzz.npz"), data) {
            for (_, a) in arrays {
                assert_eq!(a.data.len(), a.shape.iter().product::<usize>());
            }
        }
    });
}

use modlat_latent::fnv1a;

/// As fuzz/fuzz_targets/mlsm.rs: the bytes with lengths clamped and a valid checksum appended,
/// so mutations reach the checks behind the checksum.
fn reseal(data: &[u8]) -> Option<Vec<u8>> {
    let u64_at = |at: usize| -> Option<u64> { Some(u64::from_le_bytes(data.get(at..at + 8)?.try_into().ok()?)) };
    let header_len = usize::try_from(u64_at(12)?).ok()?.min(data.len().saturating_sub(20));
    let header = data.get(20..20 + header_len)?;
    let payload_at = 20 + header_len;
    let payload_len = usize::try_from(u64_at(payload_at)?).ok()?.min(data.len().saturating_sub(payload_at + 8));
    let payload = data.get(payload_at + 8..payload_at + 8 + payload_len)?;
    let mut out = data[..payload_at + 8].to_vec();
    out[payload_at..payload_at + 8].copy_from_slice(&(payload_len as u64).to_le_bytes());
    out[12..20].copy_from_slice(&(header_len as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&fnv1a(&[header, payload]).to_le_bytes());
    Some(out)
}

#[test]
fn mlsm_seeds_and_mutations() {
    replay("mlsm", 3000, |data| {
        let _ = modlat_latent::ShapeModule::from_bytes(data, None);
        if let Some(sealed) = reseal(data) {
            let _ = modlat_latent::ShapeModule::from_bytes(&sealed, None);
        }
    });
}

#[test]
fn spec_seeds_and_mutations() {
    replay("spec", 3000, |data| {
        let Ok(text) = std::str::from_utf8(data) else { return };
        if let Ok(spec) = modlat_descriptors::DescriptorSpec::parse(text) {
            let _ = spec.n_columns();
            if let Ok(toml) = spec.to_toml() {
                assert!(modlat_descriptors::DescriptorSpec::from_toml(&toml).is_ok(), "{text:?}: {toml}");
            }
        }
        let _ = modlat_descriptors::DescriptorSpec::from_toml(text);
    });
}
