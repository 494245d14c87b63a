//! `modlat collection` with many writers and with writers that die: 16
//! concurrent `add` processes all land; `add` processes stopped at each write
//! step or killed (SIGKILL) at 100 random moments leave a collection that
//! lists, whose `check --repair` passes, and that holds every shape whose add
//! was reported; `--replace`, `check --json`. Small meshes (a 162-vertex
//! icosphere, 20 eigenpairs) keep one add to a few tens of milliseconds.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const SPEC: &str = "hks:4,wks:4";
/// 20 eigenpairs, and functional bases and pairwise maps (ZoomOut's) that fit in them.
const SMALL: [&str; 12] = [
    "--eigs",
    "20",
    "--k-start",
    "6",
    "--k-end",
    "12",
    "--pairwise",
    "fmap-orient-zoomout",
    "--pairwise-k",
    "10",
    "--pairwise-k-max",
    "20",
];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_modlat"))
}

fn modlat(args: &[&str]) -> Output {
    bin().args(args).output().expect("modlat runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-cli-collection-{}", std::process::id())).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `n` meshes `<prefix>NN.off` in `dir`: icospheres (162 vertices) stretched
/// differently along the three axes, so every module is its own.
fn meshes(dir: &Path, prefix: &str, n: usize) -> Vec<String> {
    let sphere = modlat_mesh::primitives::icosphere(2);
    (0..n)
        .map(|i| {
            let s = [1.0 + 0.07 * i as f64, 1.0 + 0.05 * (i % 5) as f64, 1.0 + 0.03 * (i % 3) as f64];
            let positions = sphere.positions().iter().map(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]]).collect();
            let mesh = modlat_mesh::TriMesh::new(positions, sphere.faces().to_vec()).unwrap();
            let path = dir.join(format!("{prefix}{i:02}.off"));
            modlat_io::write_off(&path, &mesh).unwrap();
            path.display().to_string()
        })
        .collect()
}

fn listed(dir: &Path) -> Vec<String> {
    let out = modlat(&["collection", "list", dir.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "list: {}", String::from_utf8_lossy(&out.stderr));
    let members: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    members.as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap().to_string()).collect()
}

fn check(dir: &Path, repair: bool) -> (bool, serde_json::Value) {
    let mut args = vec!["collection", "check", dir.to_str().unwrap(), "--json"];
    if repair {
        args.push("--repair");
    }
    let out = modlat(&args);
    (out.status.success(), serde_json::from_slice(&out.stdout).unwrap())
}

/// A running `modlat collection add`, its stdout and stderr read as they come.
struct Add {
    child: Child,
    out: Arc<Mutex<Vec<String>>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

impl Add {
    fn spawn(dir: &Path, meshes: &[String], env: &[(&str, String)]) -> Self {
        let mut cmd = bin();
        cmd.args(["collection", "add", dir.to_str().unwrap()]).args(meshes).args(SMALL);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let out = Arc::new(Mutex::new(Vec::new()));
        let mut readers = Vec::new();
        let pipes: [Box<dyn std::io::Read + Send>; 2] =
            [Box::new(child.stdout.take().unwrap()), Box::new(child.stderr.take().unwrap())];
        for pipe in pipes {
            let sink = out.clone();
            readers.push(std::thread::spawn(move || {
                for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                    sink.lock().unwrap().push(line);
                }
            }));
        }
        Self { child, out, readers }
    }

    fn wait_for(&self, text: &str) -> bool {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            if self.out.lock().unwrap().iter().any(|l| l.contains(text)) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }

    /// Ends the process (SIGKILL unless `wait`) and returns (exit ok, the names reported added, all lines).
    fn finish(mut self, wait: bool) -> (bool, Vec<String>, Vec<String>) {
        if !wait {
            let _ = self.child.kill();
        }
        let ok = self.child.wait().unwrap().success();
        for r in self.readers.drain(..) {
            r.join().unwrap();
        }
        let lines = self.out.lock().unwrap().clone();
        let added = lines
            .iter()
            .filter_map(|l| l.strip_prefix("added ").and_then(|r| r.split(':').next()).map(str::to_string))
            .collect();
        (ok, added, lines)
    }
}

fn create(dir: &Path, first: &str) {
    let mut args = vec!["collection", "add", dir.to_str().unwrap(), first, "--spec", SPEC];
    args.extend(SMALL);
    let out = modlat(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn sixteen_concurrent_adds_all_land() {
    let dir = scratch("sixteen");
    let coll = dir.join("coll");
    let m = meshes(&dir, "s", 17);
    create(&coll, &m[0]);
    let adds: Vec<Add> = m[1..].iter().map(|mesh| Add::spawn(&coll, std::slice::from_ref(mesh), &[])).collect();
    let mut reported = BTreeSet::new();
    for a in adds {
        let (ok, added, lines) = a.finish(true);
        assert!(ok, "{lines:?}");
        reported.extend(added);
    }
    assert_eq!(reported.len(), 16, "16 writers reported their add");
    let names: BTreeSet<String> = listed(&coll).into_iter().collect();
    let expected: BTreeSet<String> = (0..17).map(|i| format!("s{i:02}")).collect();
    assert_eq!(names, expected, "16 listed (and the first), 0 lost");
    let (passed, report) = check(&coll, false);
    assert!(passed, "{report:#}");
    assert_eq!(report["verified"], 17);
}

/// Each write step: `add` stopped there and killed; `list` works at once,
/// `check` fails exactly when the writer left something, `check --repair`
/// passes, and a killed add that had committed is listed. The same step with
/// `:error` fails the add with a message and leaves a collection that checks.
#[test]
fn adds_killed_or_failed_at_each_step_leave_a_collection_that_repairs() {
    let dir = scratch("steps");
    let m = meshes(&dir, "k", 3);
    let steps = [
        "temp-created",
        "temp-written",
        "locked",
        "renamed",
        "record-torn",
        "recorded",
        "snapshot-written",
        "compacted",
    ];
    for step in steps {
        let coll = dir.join(format!("kill-{step}"));
        create(&coll, &m[0]);
        let env = [("MODLAT_COLLECTION_FAULT", step.to_string()), ("MODLAT_COLLECTION_COMPACT_AFTER", "2".into())];
        // Two records (k00 at creation is the first): the second add compacts.
        let a = Add::spawn(&coll, std::slice::from_ref(&m[1]), &env);
        assert!(a.wait_for("paused at fault point"), "{step}");
        let (_, added, _) = a.finish(false);
        assert!(added.is_empty());
        let committed = ["recorded", "snapshot-written", "compacted"].contains(&step);
        assert_eq!(listed(&coll).contains(&"k01".to_string()), committed, "{step}");
        let (passed, report) = check(&coll, false);
        assert_eq!(passed, committed, "{step}: {report:#}");
        let (passed, report) = check(&coll, true);
        assert!(passed, "{step}: {report:#}");
        // Adopted or committed: after the repair the killed add's shape is in
        // whenever its module file was in place.
        let in_after = !["temp-created", "temp-written", "locked"].contains(&step);
        assert_eq!(listed(&coll).contains(&"k01".to_string()), in_after, "{step}");
        // The next add goes through (no stale lock) and the collection checks.
        let a = Add::spawn(&coll, std::slice::from_ref(&m[2]), &[]);
        let (ok, added, lines) = a.finish(true);
        assert!(ok && added == ["k02"], "{step}: {lines:?}");

        let coll = dir.join(format!("fail-{step}"));
        create(&coll, &m[0]);
        let env =
            [("MODLAT_COLLECTION_FAULT", format!("{step}:error")), ("MODLAT_COLLECTION_COMPACT_AFTER", "2".into())];
        let a = Add::spawn(&coll, std::slice::from_ref(&m[1]), &env);
        let (ok, added, lines) = a.finish(true);
        let after_commit = ["snapshot-written", "compacted"].contains(&step);
        assert_eq!(ok, after_commit, "{step}: {lines:?}");
        if !ok {
            assert!(lines.iter().any(|l| l.contains(&format!("at {step}: injected fault"))), "{step}: {lines:?}");
        } else {
            assert_eq!(added, ["k01"]);
            assert!(lines.iter().any(|l| l.contains("warning: compacting the journal failed")), "{lines:?}");
        }
        assert_eq!(listed(&coll).contains(&"k01".to_string()), committed, "{step}");
        let (passed, report) = check(&coll, false);
        assert!(passed, "{step}: {report:#}");
    }
}

/// 100 SIGKILLs of `modlat collection add` processes at random moments, two
/// or three adding at once, with frequent compactions. After every round the
/// collection lists; every few rounds and at the end `check --repair` passes;
/// no shape whose add was reported is missing.
#[test]
fn a_hundred_random_kills_of_add_processes_lose_nothing_reported() {
    let dir = scratch("random");
    let coll = dir.join("coll");
    let pool = meshes(&dir, "r", 60);
    create(&coll, &pool[0]);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rand = |n: u64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state % n
    };
    let (mut kills, mut round) = (0, 0);
    let mut reported = BTreeSet::new();
    let start = Instant::now();
    let mut found = std::collections::BTreeMap::<String, usize>::new();
    while kills < 100 {
        let writers = 2 + rand(2) as usize;
        let adds: Vec<Add> = (0..writers)
            .map(|w| {
                // Six new shapes per process: copies of pool meshes under new names.
                let chosen: Vec<String> = (0..6)
                    .map(|i| {
                        let path = dir.join(format!("n{round}w{w}i{i}.off"));
                        std::fs::copy(&pool[1 + rand(59) as usize], &path).unwrap();
                        path.display().to_string()
                    })
                    .collect();
                let compact = (1 + rand(4)).to_string();
                Add::spawn(&coll, &chosen, &[("MODLAT_COLLECTION_COMPACT_AFTER", compact)])
            })
            .collect();
        std::thread::sleep(Duration::from_millis(5 + rand(80)));
        for a in adds {
            let (_, added, _) = a.finish(false);
            reported.extend(added);
            kills += 1;
        }
        round += 1;
        listed(&coll);
        if round % 5 == 0 || kills >= 100 {
            let (_, before) = check(&coll, false);
            for p in before["problems"].as_array().unwrap() {
                *found.entry(p["kind"].as_str().unwrap().to_string()).or_default() += 1;
            }
            let (passed, report) = check(&coll, true);
            assert!(passed, "after {kills} kills: {report:#}");
        }
    }
    let (passed, report) = check(&coll, true);
    assert!(passed, "{report:#}");
    let names: BTreeSet<String> = listed(&coll).into_iter().collect();
    let lost: Vec<&String> = reported.difference(&names).collect();
    assert!(lost.is_empty(), "reported but not listed: {lost:?}");
    eprintln!(
        "{kills} kills in {round} rounds, {:.1} s: {} shapes reported added, {} listed; checks before repair found {found:?}",
        start.elapsed().as_secs_f64(),
        reported.len(),
        names.len()
    );
}

#[test]
fn replace_swaps_a_member_and_check_json_names_problems() {
    let dir = scratch("replace");
    let coll = dir.join("coll");
    let m = meshes(&dir, "p", 2);
    create(&coll, &m[0]);
    let d = coll.to_str().unwrap();
    // Same name, another mesh: refused, then replaced.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let same_name = other.join("p00.off");
    std::fs::copy(&m[1], &same_name).unwrap();
    let mut add = vec!["collection", "add", d, same_name.to_str().unwrap()];
    add.extend(SMALL);
    let out = modlat(&add);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("'p00' is already in the collection") && err.contains("--replace"), "{err}");
    add.push("--replace");
    let out = modlat(&add);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("replaced p00:"));
    assert_eq!(listed(&coll), ["p00"]);
    let list = modlat(&["collection", "list", d, "--json"]);
    let members: serde_json::Value = serde_json::from_slice(&list.stdout).unwrap();
    assert_eq!(members[0]["source"], same_name.display().to_string());
    assert_eq!(members[0]["file"], "p00+2.mlsm");
    assert!(!coll.join("p00.mlsm").exists(), "the replaced module file is removed");
    // A missing module file: check fails naming it, repair drops the entry.
    std::fs::remove_file(coll.join("p00+2.mlsm")).unwrap();
    let (passed, report) = check(&coll, false);
    assert!(!passed);
    assert_eq!(report["problems"][0]["kind"], "missing");
    assert_eq!(report["problems"][0]["file"], "p00+2.mlsm");
    let out = modlat(&["collection", "check", d]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--repair` fixes them"));
    let (passed, report) = check(&coll, true);
    assert!(passed, "{report:#}");
    assert!(report["repaired"][0].as_str().unwrap().contains("dropped 'p00'"), "{report:#}");
    assert!(listed(&coll).is_empty());
}
