//! `check` and `repair` on damage made by hand, names (refused, replaced),
//! compaction, and collections written by an older modlat (manifest v1).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeSet;

use common::{SPEC, collection_with, files, module, names, scratch};
use modlat_collection::{CollectionDir, CollectionError, Kind};
use modlat_latent::{Collection, JOURNAL, MANIFEST, ModuleOptions};

#[test]
fn a_taken_name_is_refused_and_replace_swaps_the_module_atomically() {
    let dir = scratch("names");
    let c = collection_with(&dir, &["a", "b"]);
    let err = c.add(&module("a"), "again", false).unwrap_err();
    assert!(matches!(&err, CollectionError::NameTaken { name, .. } if name == "a"), "{err}");
    // A different module under the same name: the first replace goes to
    // a+<seq>.mlsm (a.mlsm is in use until the record commits), the second
    // back to a.mlsm; the replaced file is removed each time.
    let renamed = |phase: f64| {
        // Another module named "a".
        let f = faer::Mat::from_fn(60, 12, |i, j| ((i as f64) * 0.05 * (1.0 + j as f64 * 0.2) + phase).sin());
        modlat_latent::ShapeModule::build("a", SPEC, vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0
    };
    let first = renamed(1.7);
    assert_ne!(first.to_bytes(), module("a").to_bytes());
    let added = c.add(&first, "replacement", true).unwrap();
    assert_eq!(added.member.file, "a+3.mlsm");
    assert_eq!(added.replaced.as_ref().unwrap().file, "a.mlsm");
    assert!(!dir.join("a.mlsm").exists());
    assert_eq!(names(&dir), ["a", "b"], "a keeps its place");
    let state = c.read().unwrap();
    assert_eq!(c.module(&state, "a").unwrap().to_bytes(), first.to_bytes());
    let second = renamed(2.3);
    let added = c.add(&second, "second", true).unwrap();
    assert_eq!(added.member.file, "a.mlsm");
    assert!(!dir.join("a+3.mlsm").exists());
    assert_eq!(c.module(&c.read().unwrap(), "a").unwrap().to_bytes(), second.to_bytes());
    // --replace of a new name adds it.
    let added = c.add(&module("n"), "new", true).unwrap();
    assert!(added.replaced.is_none());
    assert_eq!(names(&dir), ["a", "b", "n"]);
    assert!(c.check().unwrap().passed());
    // A name that is not file-safe is refused before anything is written.
    let f = faer::Mat::from_fn(60, 12, |i, j| ((i * (j + 1)) as f64 * 0.01).cos());
    let slash =
        modlat_latent::ShapeModule::build("../up", SPEC, vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0;
    assert!(c.add(&slash, "bad", false).unwrap_err().to_string().contains("must be non-empty [A-Za-z0-9._-]"));
    // A module of another spec is refused.
    let foreign =
        modlat_latent::ShapeModule::build("f", "other", vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0;
    assert!(matches!(c.add(&foreign, "x", false), Err(CollectionError::Latent(_))));
    assert!(!files(&dir).iter().any(|f| f.ends_with(".tmp") || f.starts_with("f.")), "{:?}", files(&dir));
}

#[test]
fn create_refuses_an_existing_collection_and_read_names_a_missing_one() {
    let dir = scratch("create");
    let c = collection_with(&dir, &["a"]);
    assert!(matches!(c.create(SPEC, &ModuleOptions::default()), Err(CollectionError::Exists { .. })));
    let nowhere = CollectionDir::new(dir.join("nowhere"));
    let err = nowhere.read().unwrap_err();
    assert!(matches!(err, CollectionError::NotACollection { .. }), "{err}");
    assert!(err.to_string().contains("no collection.json"), "{err}");
}

/// Compaction folds the journal into the snapshot and empties it; the state
/// read is the same before and after, and what the snapshot says is the
/// members in order.
#[test]
fn compaction_keeps_the_state_and_empties_the_journal() {
    let dir = scratch("compact");
    let c = collection_with(&dir, &[]).with_compact_after(5);
    for i in 0..4 {
        c.add(&module(&format!("m{i}")), "x", false).unwrap();
    }
    assert_eq!(std::fs::read_to_string(dir.join(JOURNAL)).unwrap().lines().count(), 4);
    let before = c.read().unwrap();
    // The fifth record compacts: snapshot at seq 5, journal empty.
    c.add(&module("m4"), "x", false).unwrap();
    assert_eq!(std::fs::metadata(dir.join(JOURNAL)).unwrap().len(), 0);
    let snapshot = Collection::from_json(&std::fs::read_to_string(dir.join(MANIFEST)).unwrap()).unwrap();
    assert_eq!(snapshot.seq(), 5);
    assert_eq!(snapshot.members().len(), 5);
    assert_eq!(&snapshot.members()[..4], before.members());
    assert_eq!(c.read().unwrap(), snapshot);
    // Explicit compaction of an empty journal changes nothing.
    assert_eq!(c.compact().unwrap(), snapshot);
    // With 5 members in the snapshot and compact-after 2, the next
    // compaction waits for 5 records (amortised O(1) per add).
    let c = c.with_compact_after(2);
    for i in 5..9 {
        c.add(&module(&format!("m{i}")), "x", false).unwrap();
    }
    assert_eq!(std::fs::read_to_string(dir.join(JOURNAL)).unwrap().lines().count(), 4);
    c.add(&module("m9"), "x", false).unwrap();
    assert_eq!(std::fs::metadata(dir.join(JOURNAL)).unwrap().len(), 0);
    assert_eq!(names(&dir).len(), 10);
}

#[test]
fn check_names_damage_and_repair_fixes_it() {
    let dir = scratch("damage");
    let c = collection_with(&dir, &["a", "b", "c", "d", "e"]);
    assert!(c.check().unwrap().passed());
    // a: module file deleted; b: another shape's module copied over it;
    // c: a good module of c, but not the recorded bytes; d: truncated.
    std::fs::remove_file(dir.join("a.mlsm")).unwrap();
    std::fs::write(dir.join("b.mlsm"), module("zz").to_bytes()).unwrap();
    let f = faer::Mat::from_fn(60, 12, |i, j| ((i as f64) * 0.03 * (1.0 + j as f64 * 0.3)).cos());
    let c2 = modlat_latent::ShapeModule::build("c", SPEC, vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0;
    std::fs::write(dir.join("c.mlsm"), c2.to_bytes()).unwrap();
    let d = std::fs::read(dir.join("d.mlsm")).unwrap();
    std::fs::write(dir.join("d.mlsm"), &d[..d.len() / 2]).unwrap();
    // Files nobody listed: an orphan of this spec, a module of another spec,
    // a stale temporary file of an older modlat, and a user's own file.
    std::fs::write(dir.join("o.mlsm"), module("o").to_bytes()).unwrap();
    let g = modlat_latent::ShapeModule::build("g", "other", vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0;
    std::fs::write(dir.join("g.mlsm"), g.to_bytes()).unwrap();
    std::fs::write(dir.join("e.mlsm.tmp"), b"half").unwrap();
    std::fs::write(dir.join("README.txt"), b"mine").unwrap();
    // Reading still works (check is what looks at the files)...
    assert_eq!(names(&dir), ["a", "b", "c", "d", "e"]);
    // ...and reading a damaged member's module says what is wrong.
    let state = c.read().unwrap();
    let err = c.module(&state, "c").unwrap_err().to_string();
    assert!(err.contains("c.mlsm") && err.contains("manifest records"), "{err}");
    let report = c.check().unwrap();
    let by_file: BTreeSet<(String, Kind)> = report.problems.iter().map(|p| (p.file.clone(), p.kind)).collect();
    let expected: BTreeSet<(String, Kind)> = [
        ("a.mlsm", Kind::Missing),
        ("b.mlsm", Kind::WrongModule),
        ("c.mlsm", Kind::Changed),
        ("d.mlsm", Kind::WrongModule),
        ("o.mlsm", Kind::Orphan),
        ("e.mlsm.tmp", Kind::StaleTemp),
    ]
    .into_iter()
    .map(|(f, k)| (f.to_string(), k))
    .collect();
    assert_eq!(by_file, expected, "{report:#?}");
    assert_eq!(report.verified, 1, "only e is intact");
    assert!(report.notes.iter().any(|n| n.kind == Kind::Foreign && n.file == "g.mlsm"), "{report:#?}");
    // The report serialises with snake_case kinds (what `check --json` prints).
    let json = serde_json::to_string(&report).unwrap();
    assert!(json.contains("\"kind\":\"wrong_module\"") && json.contains("\"kind\":\"stale_temp\""), "{json}");

    let repaired = c.repair().unwrap();
    assert!(repaired.passed(), "{repaired:#?}");
    // a, d dropped; b dropped, then its file (a good module of zz) adopted as
    // zz; c recorded as it is now; o adopted; the temporary file removed.
    assert_eq!(names(&dir), ["c", "e", "o", "zz"]);
    let state = c.read().unwrap();
    assert_eq!(state.member("zz").unwrap().file, "b.mlsm");
    assert_eq!(c.module(&state, "c").unwrap().to_bytes(), c2.to_bytes());
    assert!(!dir.join("e.mlsm.tmp").exists());
    assert!(dir.join("g.mlsm").exists() && dir.join("README.txt").exists(), "foreign files stay");
    assert!(dir.join("d.mlsm").exists(), "a broken module file is left for its owner to look at");
    assert_eq!(std::fs::metadata(dir.join(JOURNAL)).unwrap().len(), 0, "repair commits one snapshot");
    let again = c.repair().unwrap();
    assert!(again.passed() && again.repaired.is_empty(), "{again:#?}");
}

/// A journal line lost or garbled: reading refuses it and names the repair;
/// the repair rebuilds the journal and adopts the member whose record was
/// lost (its module file is there).
#[test]
fn a_damaged_journal_is_rebuilt_and_its_lost_members_recovered() {
    let dir = scratch("journal");
    let c = collection_with(&dir, &["a", "b", "c"]);
    let text = std::fs::read_to_string(dir.join(JOURNAL)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    // Record 2 (b) garbled in the middle of the file.
    std::fs::write(dir.join(JOURNAL), format!("{}\n{{\"seq\": 2, garbage\n{}\n", lines[0], lines[2])).unwrap();
    let err = c.read().unwrap_err().to_string();
    assert!(err.contains("line 2 is not a record") && err.contains("--repair"), "{err}");
    let report = c.check().unwrap();
    assert!(report.problems.iter().any(|p| p.kind == Kind::BadJournal), "{report:#?}");
    assert!(report.problems.iter().any(|p| p.kind == Kind::Orphan && p.file == "b.mlsm"), "{report:#?}");
    let err = c.add(&module("d"), "x", false).unwrap_err().to_string();
    assert!(err.contains("--repair"), "a writer does not append to a damaged journal: {err}");
    let repaired = c.repair().unwrap();
    assert!(repaired.passed(), "{repaired:#?}");
    assert_eq!(names(&dir), ["a", "c", "b"]);
    c.add(&module("d"), "x", false).unwrap();
    assert_eq!(names(&dir), ["a", "c", "b", "d"]);
    assert!(c.check().unwrap().passed());
}

/// A collection written by an older modlat (collection.json v1, no journal,
/// no lock file, no checksums) opens and checks as it is; the first add
/// rewrites the manifest as v2 (so the older modlat refuses it rather than
/// missing the journal), and repair records the sizes and checksums.
#[test]
fn a_version_1_collection_opens_upgrades_on_write_and_gets_checksums_on_repair() {
    let dir = scratch("v1");
    let mut legacy = Collection::new(SPEC, &ModuleOptions::default());
    let mut members = Vec::new();
    for n in ["w0", "w1"] {
        let (m, bytes) = legacy.add(&module(n), &format!("{n}.off")).unwrap();
        std::fs::write(dir.join(&m.file), bytes).unwrap();
        members.push(serde_json::json!({
            "name": m.name, "file": m.file, "source": m.source,
            "n_vertices": m.n_vertices, "rank": m.rank, "cond": m.cond,
        }));
    }
    let v1 = serde_json::json!({
        "format": "modlat-collection", "version": 1, "spec": SPEC,
        "options": ModuleOptions::default(), "members": members,
    });
    std::fs::write(dir.join(MANIFEST), serde_json::to_string_pretty(&v1).unwrap()).unwrap();
    let c = CollectionDir::new(&dir);
    let state = c.read().unwrap();
    assert_eq!((state.version(), names(&dir)), (1, vec!["w0".to_string(), "w1".to_string()]));
    assert_eq!(c.module(&state, "w1").unwrap().to_bytes(), module("w1").to_bytes());
    let report = c.check().unwrap();
    assert!(report.passed(), "{report:#?}");
    assert_eq!(report.notes.iter().filter(|n| n.kind == Kind::Unrecorded).count(), 2);
    c.add(&module("w2"), "w2.off", false).unwrap();
    let text = std::fs::read_to_string(dir.join(MANIFEST)).unwrap();
    assert!(text.contains("\"version\": 2"), "{text}");
    assert_eq!(names(&dir), ["w0", "w1", "w2"]);
    let repaired = c.repair().unwrap();
    assert!(repaired.passed(), "{repaired:#?}");
    assert!(repaired.notes.is_empty(), "{repaired:#?}");
    assert!(c.read().unwrap().members().iter().all(|m| m.checksum.starts_with("crc32:") && m.bytes > 0));
}

/// A manifest of a newer format is refused with an error that names it.
#[test]
fn a_newer_manifest_is_refused_by_name() {
    let dir = scratch("v3");
    collection_with(&dir, &["a"]);
    let text = std::fs::read_to_string(dir.join(MANIFEST)).unwrap().replace("\"version\": 2", "\"version\": 3");
    std::fs::write(dir.join(MANIFEST), text).unwrap();
    let err = CollectionDir::new(&dir).read().unwrap_err().to_string();
    assert!(err.contains("collection.json") && err.contains("v3") && err.contains("upgrade modlat"), "{err}");
}
