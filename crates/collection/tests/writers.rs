//! Many writers at once and writers that die: concurrent adds from threads
//! and from processes all land; a writer failed (an injected error) or
//! killed (SIGKILL) at every step of an add, and at random moments, leaves a
//! collection that opens, whose `check` passes after `repair`, and that lists
//! every shape whose add was reported.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{Rng, Writer, collection_with, files, module, names, scratch};
use modlat_collection::{CollectionDir, CollectionError, Kind, Step};

/// Not a test: the body of the child writer processes the tests spawn.
#[test]
fn child_writer() {
    common::child_main();
}

#[test]
fn sixteen_threads_add_sixteen_members() {
    let dir = scratch("threads");
    // Compaction every few records, so that snapshots are rewritten while
    // other threads wait and read.
    let c = collection_with(&dir, &[]).with_compact_after(3);
    let modules: Vec<_> = (0..16).map(|i| module(&format!("t{i:02}"))).collect();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    // A reader meanwhile: every read succeeds and never loses a member.
    let reader = {
        let (c, stop) = (c.clone(), stop.clone());
        std::thread::spawn(move || {
            let (mut reads, mut last) = (0, 0);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let n = c.read().unwrap().members().len();
                assert!(n >= last, "a read saw {n} members after one saw {last}");
                (last, reads) = (n, reads + 1);
            }
            reads
        })
    };
    std::thread::scope(|s| {
        for m in &modules {
            let c = c.clone();
            s.spawn(move || c.add(m, "thread", false).unwrap());
        }
    });
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert!(reader.join().unwrap() > 0);
    let listed: BTreeSet<String> = names(&dir).into_iter().collect();
    let expected: BTreeSet<String> = (0..16).map(|i| format!("t{i:02}")).collect();
    assert_eq!(listed, expected, "16 writers, 16 members");
    let report = c.check().unwrap();
    assert!(report.passed(), "{report:#?}");
    assert_eq!(report.verified, 16);
}

#[test]
fn sixteen_processes_add_thirty_two_members() {
    let dir = scratch("processes");
    collection_with(&dir, &["first"]);
    let writers: Vec<Writer> =
        (0..16).map(|p| Writer::spawn(&dir, &[format!("p{p:02}a"), format!("p{p:02}b")], 4, None, false)).collect();
    let mut reported = BTreeSet::new();
    for w in writers {
        reported.extend(w.join());
    }
    assert_eq!(reported.len(), 32, "every add reported success");
    let listed: BTreeSet<String> = names(&dir).into_iter().collect();
    assert_eq!(listed.len(), 33);
    assert!(reported.is_subset(&listed));
    let report = CollectionDir::new(&dir).check().unwrap();
    assert!(report.passed(), "{report:#?}");
    assert_eq!(report.verified, 33);
}

#[test]
fn two_writers_of_one_name_one_wins_the_other_is_refused() {
    let dir = scratch("same-name");
    let c = collection_with(&dir, &[]);
    let m = module("twin");
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4).map(|_| s.spawn(|| c.add(&m, "x", false))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(results.iter().filter(|r| r.is_ok()).count(), 1);
    for r in results.iter().filter_map(|r| r.as_ref().err()) {
        assert!(matches!(r, CollectionError::NameTaken { name, .. } if name == "twin"), "{r}");
        assert!(r.to_string().contains("--replace"), "{r}");
    }
    assert_eq!(names(&dir), ["twin"]);
    // The losers left nothing behind.
    assert!(c.check().unwrap().passed());
    assert!(!files(&dir).iter().any(|f| f.ends_with(".tmp")), "{:?}", files(&dir));
}

/// An error injected at each step (as a full disk or a failed rename would
/// give): the add fails before it is committed and leaves no trace, or
/// after, and the member is there; either way the collection checks clean
/// without a repair, and the name can be added again if it is not in.
#[test]
fn a_writer_failed_at_each_step_leaves_a_clean_collection() {
    for step in Step::ALL {
        let dir = scratch(&format!("fail-{step}"));
        // The third record compacts (compact after 3), so every step is reached.
        collection_with(&dir, &["a", "b"]);
        let failing = CollectionDir::new(&dir).with_compact_after(3).with_fault_hook(Arc::new(move |s| {
            if s == step { Err(std::io::Error::other("injected")) } else { Ok(()) }
        }));
        let result = failing.add(&module("c"), "failing", false);
        let committed = matches!(step, Step::Recorded | Step::SnapshotWritten | Step::Compacted);
        match (&result, step) {
            (Ok(added), Step::SnapshotWritten | Step::Compacted) => {
                assert!(added.warnings.iter().any(|w| w.contains("compacting")), "{step}: {:?}", added.warnings);
            }
            (Err(e), _) if !matches!(step, Step::SnapshotWritten | Step::Compacted) => {
                assert!(e.to_string().contains(&format!("at {step}: injected")), "{step}: {e}");
            }
            _ => panic!("{step}: unexpected {:?}", result.map(|a| a.member)),
        }
        let expected: Vec<&str> = if committed { vec!["a", "b", "c"] } else { vec!["a", "b"] };
        assert_eq!(names(&dir), expected, "{step}");
        let report = CollectionDir::new(&dir).check().unwrap();
        assert!(report.passed(), "{step}: {report:#?}");
        assert!(!files(&dir).iter().any(|f| f.ends_with(".tmp")), "{step}: {:?}", files(&dir));
        let again = CollectionDir::new(&dir).add(&module("c"), "again", false);
        assert_eq!(again.is_ok(), !committed, "{step}");
    }
}

/// A writer killed (SIGKILL) while stopped at each step: the collection
/// opens at once (the dead writer's lock is gone), the same shape can be
/// added again, `check` names what the writer left, and after `repair` it
/// passes with every reported shape listed.
#[test]
fn a_writer_killed_at_each_step_leaves_a_collection_that_opens_and_repairs() {
    for step in Step::ALL {
        let dir = scratch(&format!("kill-{step}"));
        collection_with(&dir, &["a", "b"]);
        let w = Writer::spawn(&dir, &["c".into()], 3, Some((step, 1)), false);
        assert!(w.wait_for("PAUSED"), "{step}: the child did not reach its fault point");
        assert!(w.kill().is_empty(), "{step}: the add was not reported");
        let state = CollectionDir::new(&dir).read().unwrap();
        let committed = matches!(step, Step::Recorded | Step::SnapshotWritten | Step::Compacted);
        assert_eq!(state.member("c").is_ok(), committed, "{step}");
        let report = CollectionDir::new(&dir).check().unwrap();
        let kinds: BTreeSet<Kind> = report.problems.iter().map(|p| p.kind).collect();
        let expected: BTreeSet<Kind> = match step {
            Step::TempCreated | Step::TempWritten | Step::Locked => [Kind::StaleTemp].into(),
            Step::Renamed => [Kind::Orphan].into(),
            Step::RecordTorn => [Kind::Orphan, Kind::TornJournal].into(),
            Step::Recorded | Step::SnapshotWritten | Step::Compacted => [].into(),
        };
        assert_eq!(kinds, expected, "{step}: {report:#?}");
        // No stale lock: a writer right after the kill gets through at once.
        let start = Instant::now();
        let (tx, rx) = std::sync::mpsc::channel();
        let d = dir.clone();
        std::thread::spawn(move || tx.send(CollectionDir::new(&d).add(&module("c"), "again", false).is_ok()));
        let again = rx.recv_timeout(Duration::from_secs(20)).expect("the next writer was blocked");
        assert!(start.elapsed() < Duration::from_secs(5));
        assert_eq!(again, !committed, "{step}: re-adding the shape");
        let repaired = CollectionDir::new(&dir).repair().unwrap();
        assert!(repaired.passed(), "{step}: {repaired:#?}");
        assert_eq!(names(&dir), ["a", "b", "c"], "{step}");
        assert!(CollectionDir::new(&dir).check().unwrap().passed());
        assert_eq!(CollectionDir::new(&dir).read().unwrap().members().len(), 3);
    }
}

/// The same with the repair straight after the kill: an add killed after its
/// module file was in place is adopted by the repair.
#[test]
fn repair_adopts_the_module_of_a_killed_add() {
    for step in [Step::Renamed, Step::RecordTorn] {
        let dir = scratch(&format!("adopt-{step}"));
        collection_with(&dir, &["a"]);
        let w = Writer::spawn(&dir, &["z".into()], 64, Some((step, 1)), false);
        assert!(w.wait_for("PAUSED"));
        w.kill();
        let report = CollectionDir::new(&dir).repair().unwrap();
        assert!(report.passed(), "{report:#?}");
        assert!(report.repaired.iter().any(|r| r == "adopted z.mlsm as 'z'"), "{:?}", report.repaired);
        assert_eq!(names(&dir), ["a", "z"]);
        let c = CollectionDir::new(&dir);
        let m = c.module(&c.read().unwrap(), "z").unwrap();
        assert_eq!(m.to_bytes(), module("z").to_bytes());
    }
}

/// 100 kills at random moments of three writers adding at once (with
/// compaction every few records, so that kills land in compactions too).
/// After every kill the collection opens; every tenth, `check --repair`
/// leaves it passing; at the end no shape whose add was reported is missing.
#[test]
fn a_hundred_random_kills_lose_no_reported_add() {
    let dir = scratch("random-kills");
    collection_with(&dir, &["seed"]);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut reported = BTreeSet::new();
    let (mut kills, mut round) = (0, 0);
    let mut found = std::collections::BTreeMap::<Kind, usize>::new();
    let start = Instant::now();
    while kills < 100 {
        let writers: Vec<Writer> = (0..3)
            .map(|w| {
                let names: Vec<String> = (0..40).map(|i| format!("r{round}w{w}n{i}")).collect();
                Writer::spawn(&dir, &names, 1 + rng.below(6) as usize, None, false)
            })
            .collect();
        std::thread::sleep(Duration::from_millis(5 + rng.below(60)));
        for w in writers {
            reported.extend(w.kill());
            kills += 1;
        }
        round += 1;
        let opened = CollectionDir::new(&dir).read();
        assert!(opened.is_ok(), "after kill {kills}: {}", opened.unwrap_err());
        if round % 4 == 0 || kills >= 100 {
            for p in CollectionDir::new(&dir).check().unwrap().problems {
                *found.entry(p.kind).or_default() += 1;
            }
            let report = CollectionDir::new(&dir).repair().unwrap();
            assert!(report.passed(), "after kill {kills}: {report:#?}");
        }
    }
    let report = CollectionDir::new(&dir).repair().unwrap();
    assert!(report.passed(), "{report:#?}");
    let listed: BTreeSet<String> = names(&dir).into_iter().collect();
    let lost: Vec<&String> = reported.difference(&listed).collect();
    assert!(lost.is_empty(), "reported but missing: {lost:?}");
    assert!(listed.contains("seed"));
    eprintln!(
        "{kills} kills in {:.1} s: {} adds reported, {} members listed; repairs found {found:?}",
        start.elapsed().as_secs_f64(),
        reported.len(),
        listed.len()
    );
}
