//! Shared pieces of the collection tests: small synthetic modules (a 60 × 12
//! descriptor matrix builds in about a millisecond), scratch directories, and
//! child writer processes (this test binary run again with `child_writer`
//! selected), which tests pause at a fault point or kill at random.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use faer::Mat;
use modlat_collection::{CollectionDir, Step};
use modlat_latent::{ModuleOptions, ShapeModule};

/// The descriptor spec of the synthetic modules.
pub const SPEC: &str = "synthetic:12";

/// A module of its own for every name (the phase of its functions depends on it).
pub fn module(name: &str) -> ShapeModule {
    let seed = name.bytes().fold(7u64, |h, b| h.wrapping_mul(131).wrapping_add(u64::from(b)));
    let phase = (seed % 997) as f64 / 997.0 * 3.0;
    let f = Mat::from_fn(60, 12, |i, j| ((i as f64) * 0.05 * (1.0 + j as f64 * 0.2) + phase).sin());
    ShapeModule::build(name, SPEC, vec![], f.as_ref(), &ModuleOptions::default()).unwrap().0
}

/// An empty scratch directory for `test`.
pub fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("modlat-collection-{}", std::process::id())).join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A new collection in `dir` with `names` added.
pub fn collection_with(dir: &Path, names: &[&str]) -> CollectionDir {
    let c = CollectionDir::new(dir);
    c.create(SPEC, &ModuleOptions::default()).unwrap();
    for n in names {
        c.add(&module(n), &format!("test {n}"), false).unwrap();
    }
    c
}

/// The member names of the collection in `dir`, in order.
pub fn names(dir: &Path) -> Vec<String> {
    CollectionDir::new(dir).read().unwrap().members().iter().map(|m| m.name.clone()).collect()
}

/// The files of `dir`, sorted.
pub fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    v.sort();
    v
}

/// Environment of a child writer.
pub const CHILD_ENV: &str = "MODLAT_COLLECTION_TEST_CHILD";

/// A child writer process: adds `names` to `dir` one after the other
/// (printing `ADDED name` after each add returned), compacting after
/// `compact` records, pausing at `pause` (printing `PAUSED step`) if given.
pub struct Writer {
    pub child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Writer {
    pub fn spawn(dir: &Path, names: &[String], compact: usize, pause: Option<(Step, usize)>, replace: bool) -> Self {
        let exe = std::env::current_exe().unwrap();
        let pause = pause.map(|(s, n)| format!("{}@{n}", s.name())).unwrap_or_default();
        let spec = format!("{}\n{}\n{compact}\n{pause}\n{replace}", dir.display(), names.join(","));
        let mut child = Command::new(exe)
            .args(["child_writer", "--exact", "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, spec)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = lines.clone();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                sink.lock().unwrap().push(line);
            }
        });
        Self { child, lines, reader: Some(reader) }
    }

    /// Waits (up to 30 s) until the child prints `prefix` (libtest may have
    /// put its own `test child_writer ... ` in front of the first line).
    pub fn wait_for(&self, prefix: &str) -> bool {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            if self.lines.lock().unwrap().iter().any(|l| l.contains(prefix)) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }

    /// SIGKILL (on Unix) and reap; returns the names whose add was reported.
    pub fn kill(mut self) -> Vec<String> {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.finish()
    }

    /// Waits for a normal exit; returns the names whose add was reported.
    pub fn join(mut self) -> Vec<String> {
        let status = self.child.wait().unwrap();
        assert!(status.success(), "child writer failed: {status}");
        self.finish()
    }

    fn finish(&mut self) -> Vec<String> {
        if let Some(r) = self.reader.take() {
            r.join().unwrap();
        }
        self.lines.lock().unwrap().iter().filter_map(|l| l.split_once("ADDED ").map(|(_, n)| n.to_string())).collect()
    }
}

/// The body of a child writer (see [`Writer::spawn`]); does nothing outside one.
pub fn child_main() {
    let Ok(spec) = std::env::var(CHILD_ENV) else { return };
    let lines: Vec<&str> = spec.split('\n').collect();
    let (dir, names, compact, pause, replace) = (lines[0], lines[1], lines[2], lines[3], lines[4] == "true");
    let mut c = CollectionDir::new(dir).with_compact_after(compact.parse().unwrap());
    if let Some((step, n)) = pause.split_once('@') {
        let step = Step::from_name(step).unwrap();
        let n: usize = n.parse().unwrap();
        let seen = Arc::new(Mutex::new(0usize));
        c = c.with_fault_hook(Arc::new(move |s| {
            if s == step {
                let mut k = seen.lock().unwrap();
                *k += 1;
                if *k == n {
                    println!("PAUSED {s}");
                    loop {
                        std::thread::sleep(Duration::from_secs(1));
                    }
                }
            }
            Ok(())
        }));
    }
    for name in names.split(',').filter(|n| !n.is_empty()) {
        match c.add(&module(name), "child", replace) {
            Ok(_) => println!("ADDED {name}"),
            Err(e) => println!("FAILED {name}: {e}"),
        }
    }
    std::process::exit(0);
}

/// A small deterministic generator (xorshift) for kill times.
pub struct Rng(pub u64);

impl Rng {
    pub fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % n
    }
}
