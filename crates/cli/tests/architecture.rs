//! Tidy checks: docs/architecture.md must stay true.
//!
//! - The crate dependency edges listed in its `deps` block equal the normal
//!   (non-dev) dependency edges between workspace crates in `cargo metadata`.
//! - Every workspace crate has a paragraph (a `### name` heading) in the crate map.
//! - Every Rust source file of a crate opens with a `//!` doc comment.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Workspace crate → its workspace dependencies, from `cargo metadata`.
fn metadata_edges() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let packages = meta["packages"].as_array().expect("packages");
    let names: BTreeSet<String> = packages.iter().filter_map(|p| p["name"].as_str().map(str::to_owned)).collect();
    let mut edges = BTreeMap::new();
    for p in packages {
        let name = p["name"].as_str().unwrap_or_default().to_owned();
        let deps: BTreeSet<String> = p["dependencies"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|d| d["kind"].is_null())
            .filter_map(|d| d["name"].as_str())
            .filter(|d| names.contains(*d))
            .map(str::to_owned)
            .collect();
        edges.insert(name, deps);
    }
    edges
}

/// The `deps` block of docs/architecture.md: lines `crate: dep, dep`.
fn documented_edges(doc: &str) -> BTreeMap<String, BTreeSet<String>> {
    let start = doc.find("```deps").expect("docs/architecture.md has a ```deps block");
    let body = &doc[start + "```deps".len()..];
    let end = body.find("```").expect("the deps block is closed");
    let mut edges = BTreeMap::new();
    for line in body[..end].lines().map(str::trim).filter(|l| !l.is_empty()) {
        let (name, deps) = line.split_once(':').unwrap_or((line, ""));
        let deps = deps.split(',').map(str::trim).filter(|d| !d.is_empty() && *d != "-").map(str::to_owned).collect();
        edges.insert(name.trim().to_owned(), deps);
    }
    edges
}

#[test]
fn documented_crate_dependencies_match_cargo_metadata() {
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).expect("docs/architecture.md exists");
    let actual = metadata_edges();
    let documented = documented_edges(&doc);
    let mut problems = Vec::new();
    for (name, deps) in &actual {
        match documented.get(name) {
            None => problems.push(format!("{name} is missing from the deps block")),
            Some(d) if d != deps => problems.push(format!("{name}: documented {d:?}, cargo metadata says {deps:?}")),
            _ => {}
        }
        if !doc.contains(&format!("### {name}")) {
            problems.push(format!("{name} has no `### {name}` paragraph in the crate map"));
        }
    }
    for name in documented.keys() {
        if !actual.contains_key(name) {
            problems.push(format!("{name} is documented but is not a workspace crate"));
        }
    }
    assert!(problems.is_empty(), "docs/architecture.md is out of date:\n{}", problems.join("\n"));
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn every_source_file_opens_with_a_module_doc() {
    let mut files = Vec::new();
    for dir in ["crates", "xtask/src", "benches"] {
        rust_files(&root().join(dir), &mut files);
    }
    let missing: Vec<String> = files
        .iter()
        .filter(|f| !f.components().any(|c| c.as_os_str() == "target"))
        .filter(|f| {
            let text = std::fs::read_to_string(f).unwrap_or_default();
            !text.trim_start().starts_with("//!")
        })
        .map(|f| f.strip_prefix(root()).unwrap_or(f).display().to_string())
        .collect();
    assert!(missing.is_empty(), "files without a leading //! doc:\n{}", missing.join("\n"));
}

#[test]
fn only_the_io_and_collection_crates_and_the_binaries_open_files() {
    let mut offenders = Vec::new();
    let Ok(entries) = std::fs::read_dir(root().join("crates")) else { panic!("crates/ is readable") };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == "io" || name == "collection" || name == "cli" {
            continue;
        }
        let mut files = Vec::new();
        rust_files(&entry.path().join("src"), &mut files);
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap_or_default();
            if ["std::fs", "File::open", "File::create"].iter().any(|needle| text.contains(needle)) {
                offenders.push(file.strip_prefix(root()).unwrap_or(&file).display().to_string());
            }
        }
    }
    assert!(
        offenders.is_empty(),
        "library sources outside modlat-io and modlat-collection touching files:\n{}",
        offenders.join("\n")
    );
}
