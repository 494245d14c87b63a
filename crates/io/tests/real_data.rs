//! The shared data sets (skipped if absent): every mesh reads with the counts listed in
//! MANIFEST.tsv, and the ground-truth readers agree with the meshes they refer to.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use modlat_io::{read_barycentric_gt, read_index_map, read_mesh, read_segmentation};

/// `path → (vertices, faces)` from MANIFEST.tsv (an independent record of the counts).
fn manifest(data: &Path) -> HashMap<String, (usize, usize)> {
    let text = std::fs::read_to_string(data.join("MANIFEST.tsv")).unwrap();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let cols: Vec<&str> = l.split('\t').collect();
            Some((cols[0].to_string(), (cols.get(2)?.parse().ok()?, cols.get(3)?.parse().ok()?)))
        })
        .collect()
}

fn files_with_extension(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            files_with_extension(&path, ext, out);
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
}

#[test]
fn catalogue_meshes_match_the_manifest() {
    let Some(data) = common::data_dir() else { return };
    let counts = manifest(&data);
    let start = std::time::Instant::now();
    let mut n = 0;
    for set in ["tosca_hires", "tosca_5k", "tosca_nonisometric_5k", "faust_5k", "psb", "shrec16_partial"] {
        let mut files = Vec::new();
        files_with_extension(&data.join(set), "off", &mut files);
        for path in files {
            let mesh = read_mesh(&path).unwrap_or_else(|e| panic!("{e}"));
            let key = path.strip_prefix(&data).unwrap().to_string_lossy().into_owned();
            let expected = counts.get(&key).unwrap_or_else(|| panic!("{key} not in MANIFEST.tsv"));
            assert_eq!((mesh.n_vertices(), mesh.n_faces()), *expected, "{key}");
            n += 1;
        }
    }
    assert!(n > 100, "only {n} meshes found");
    eprintln!("read {n} meshes in {:.2} s", start.elapsed().as_secs_f64());
}

#[test]
fn vts_files_index_into_their_meshes() {
    let Some(data) = common::data_dir() else { return };
    let dir = data.join("tosca_5k");
    let map = read_index_map(&dir.join("corres/cat0.vts")).unwrap();
    assert_eq!(map.len(), 5000);
    let mesh = read_mesh(&dir.join("cat0.off")).unwrap();
    assert!(map.iter().all(|&v| v < mesh.n_vertices()));
    // The file is 1-based: its first line is 4965, so entry 0 is vertex 4964.
    assert_eq!(map[0], 4964);
    let sym = read_index_map(&dir.join("corres/cat0.sym.vts")).unwrap();
    assert_eq!(sym.len(), 5000);
}

#[test]
fn symmetry_maps_are_involutions_where_documented() {
    let Some(data) = common::data_dir() else { return };
    let dir = data.join("tosca_hires");
    for (category, mesh) in [("cat", "cat0.off"), ("horse", "horse0.off")] {
        let sym = read_index_map(&dir.join(format!("symmetry/{category}.sym"))).unwrap();
        let n = read_mesh(&dir.join(mesh)).unwrap().n_vertices();
        assert_eq!(sym.len(), n, "{category}: one line per vertex");
        assert!(sym.iter().enumerate().all(|(i, &j)| sym[j] == i), "{category}: sym(sym(i)) = i");
    }
}

#[test]
fn psb_segmentations_have_one_label_per_face() {
    let Some(data) = common::data_dir() else { return };
    let mut segs = Vec::new();
    files_with_extension(&data.join("psb"), "seg", &mut segs);
    assert!(!segs.is_empty());
    let mut faces: HashMap<PathBuf, usize> = HashMap::new();
    for seg in &segs {
        // psb/<Category>/seg/<id>_<k>.seg belongs to psb/<Category>/<id>.off.
        let stem = seg.file_stem().unwrap().to_string_lossy().into_owned();
        let id = stem.split('_').next().unwrap();
        let mesh_path = seg.parent().unwrap().parent().unwrap().join(format!("{id}.off"));
        let n_faces = *faces.entry(mesh_path.clone()).or_insert_with(|| read_mesh(&mesh_path).unwrap().n_faces());
        let labels = read_segmentation(seg).unwrap();
        assert_eq!(labels.len(), n_faces, "{}", seg.display());
        assert!(labels.iter().max().unwrap() < &n_faces);
    }
}

#[test]
fn barycentric_ground_truth_refers_to_the_full_shape() {
    let Some(data) = common::data_dir() else { return };
    let dir = data.join("shrec16_partial");
    let mut gts = Vec::new();
    files_with_extension(&dir, "baryc_gt", &mut gts);
    assert!(!gts.is_empty());
    for gt in gts {
        let stem = gt.file_stem().unwrap().to_string_lossy().into_owned(); // cuts_cat_shape_1
        let category = stem.split('_').nth(1).unwrap();
        let partial = read_mesh(&gt.with_extension("off")).unwrap();
        let full = read_mesh(&dir.join(format!("null/{category}.off"))).unwrap();
        let rows = read_barycentric_gt(&gt).unwrap();
        assert_eq!(rows.len(), partial.n_vertices(), "{stem}: one row per partial vertex");
        for (t, w) in &rows {
            assert!(*t < full.n_faces(), "{stem}: triangle {t}");
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-5, "{stem}: weights {w:?}");
        }
    }
}
