//! `check` and `repair` of a collection directory: every member's module file
//! exists, is the file recorded (size, checksum) and holds that shape with
//! the collection's spec; files no record lists are named (module files a
//! killed writer renamed into place but never recorded, temporary files of
//! dead writers); the journal has no unfinished or unreadable line. `repair`
//! adopts orphan modules of the collection's spec, drops entries whose module
//! is gone, records files that changed, removes what dead writers left, and
//! commits the result as one new snapshot.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use modlat_latent::{Anomaly, Change, JOURNAL, MANIFEST, MANIFEST_LOG, Member, ShapeModule, checksum};

use crate::dir::State;
use crate::fsx::{self, LOCK};
use crate::{CollectionDir, CollectionError};

/// What a finding is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A member's module file does not exist (repair drops the entry).
    Missing,
    /// A member's file cannot be read (an operating-system error).
    Unreadable,
    /// A member's file is not a module of that shape with the collection's
    /// spec (repair drops the entry and leaves the file).
    WrongModule,
    /// A member's file is a good module but not the bytes recorded (repair
    /// records the file as it is).
    Changed,
    /// A member recorded by an older modlat, without size and checksum
    /// (a note; repair records them).
    Unrecorded,
    /// A module file of the collection's spec that no record lists and whose
    /// shape is not a member: an add that never committed (repair adopts it).
    Orphan,
    /// A module file of the collection's spec that no record lists, of a shape
    /// that is a member through another file (repair removes it).
    Superseded,
    /// A `.mlsm` file that is not a module of this collection (a note; left alone).
    Foreign,
    /// A temporary file of a writer that is gone (repair removes it).
    StaleTemp,
    /// A temporary file of a writer at work (a note).
    LiveTemp,
    /// The journal ends in an unfinished record (repair cuts it off).
    TornJournal,
    /// A journal line that is not a record, or missing records (repair
    /// rebuilds the journal into the snapshot; orphan adoption recovers the
    /// members whose records were lost).
    BadJournal,
    /// Records that show unserialised writers (a note).
    Anomaly,
}

impl Kind {
    /// Whether `check` fails on it (the rest are notes).
    pub fn is_problem(self) -> bool {
        !matches!(self, Kind::Unrecorded | Kind::Foreign | Kind::LiveTemp | Kind::Anomaly)
    }
}

/// One finding of a check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Finding {
    /// What it is.
    pub kind: Kind,
    /// The file it is about (inside the directory).
    pub file: String,
    /// The shape, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// In words.
    pub detail: String,
}

/// The result of [`CollectionDir::check`] or [`CollectionDir::repair`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Report {
    /// The directory.
    pub dir: String,
    /// Members listed.
    pub members: usize,
    /// Members whose module file is verified (size, checksum, shape, spec).
    pub verified: usize,
    /// Sequence number of the last change.
    pub seq: u64,
    /// Collection generation.
    pub generation: u64,
    /// What fails the check.
    pub problems: Vec<Finding>,
    /// What does not.
    pub notes: Vec<Finding>,
    /// What a repair did (empty for a check).
    pub repaired: Vec<String>,
}

impl Report {
    /// Whether the check found no problem.
    pub fn passed(&self) -> bool {
        self.problems.is_empty()
    }
}

/// A change a repair makes.
enum Fix {
    Drop(String),
    Record(Member),
    Adopt(Member),
    Remove(String),
    /// Rebuild the journal into the snapshot (torn tail, bad lines, gaps).
    Rebuild,
}

struct Inspection {
    report: Report,
    fixes: Vec<Fix>,
}

impl Inspection {
    fn find(&mut self, kind: Kind, file: &str, name: Option<&str>, detail: String, fix: Option<Fix>) {
        let finding = Finding { kind, file: file.to_string(), name: name.map(str::to_string), detail };
        if kind.is_problem() {
            self.report.problems.push(finding);
        } else {
            self.report.notes.push(finding);
        }
        self.fixes.extend(fix);
    }
}

/// Whether `bytes` are the ones recorded for a file.
fn matches_record(bytes: &[u8], size: u64, sum: &str) -> bool {
    bytes.len() as u64 == size && checksum(bytes) == sum
}

fn inspect(dir: &Path, state: &State) -> Inspection {
    let c = &state.collection;
    let mut out = Inspection {
        report: Report {
            dir: dir.display().to_string(),
            members: c.members().len(),
            verified: 0,
            seq: c.seq(),
            generation: c.generation(),
            problems: Vec::new(),
            notes: Vec::new(),
            repaired: Vec::new(),
        },
        fixes: Vec::new(),
    };
    let mut dropped = BTreeSet::new();
    for m in c.members() {
        let name = Some(m.name.as_str());
        let bytes = match std::fs::read(dir.join(&m.file)) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let detail = format!("the module file of '{}' does not exist", m.name);
                out.find(Kind::Missing, &m.file, name, detail, Some(Fix::Drop(m.name.clone())));
                dropped.insert(m.name.clone());
                continue;
            }
            Err(e) => {
                out.find(Kind::Unreadable, &m.file, name, format!("cannot be read: {e}"), None);
                continue;
            }
        };
        let module = match ShapeModule::from_bytes(&bytes, Some(c.spec())) {
            Ok(module) if module.name() == m.name => module,
            Ok(module) => {
                let detail = format!("holds shape '{}', not '{}'", module.name(), m.name);
                out.find(Kind::WrongModule, &m.file, name, detail, Some(Fix::Drop(m.name.clone())));
                dropped.insert(m.name.clone());
                continue;
            }
            Err(e) => {
                let detail = format!("is not a module of this collection: {e}");
                out.find(Kind::WrongModule, &m.file, name, detail, Some(Fix::Drop(m.name.clone())));
                dropped.insert(m.name.clone());
                continue;
            }
        };
        let mut bad_extra = false;
        for f in &m.files {
            match std::fs::read(dir.join(&f.file)) {
                Ok(b) if matches_record(&b, f.bytes, &f.checksum) => {}
                Ok(_) => {
                    let detail = format!("the {} file of '{}' is not the one recorded", f.role, m.name);
                    out.find(Kind::Changed, &f.file, name, detail, None);
                    bad_extra = true;
                }
                Err(e) => {
                    let detail = format!("the {} file of '{}' cannot be read: {e}", f.role, m.name);
                    out.find(Kind::Missing, &f.file, name, detail, None);
                    bad_extra = true;
                }
            }
        }
        if bad_extra {
            out.fixes.push(Fix::Drop(m.name.clone()));
            dropped.insert(m.name.clone());
            continue;
        }
        let recorded = |module: &ShapeModule| {
            c.member_of(module, &m.source, &m.file).map(|(member, _)| Member { files: m.files.clone(), ..member })
        };
        if m.checksum.is_empty() {
            let detail = "no size and checksum recorded (an older modlat's manifest)".to_string();
            out.find(Kind::Unrecorded, &m.file, name, detail, recorded(&module).ok().map(Fix::Record));
            out.report.verified += 1;
        } else if !matches_record(&bytes, m.bytes, &m.checksum) {
            let detail = format!(
                "{} bytes with {}, the manifest records {} bytes with {}: a good module of '{}', changed after it was recorded",
                bytes.len(),
                checksum(&bytes),
                m.bytes,
                m.checksum,
                m.name
            );
            out.find(Kind::Changed, &m.file, name, detail, recorded(&module).ok().map(Fix::Record));
        } else {
            out.report.verified += 1;
        }
    }
    // Files no record lists.
    let listed: BTreeSet<&str> =
        c.members().iter().map(|m| m.name.as_str()).filter(|n| !dropped.contains(*n)).collect();
    let mut entries: Vec<String> = match std::fs::read_dir(dir) {
        Ok(rd) => rd.flatten().filter_map(|e| e.file_name().into_string().ok()).collect(),
        Err(e) => {
            out.find(Kind::Unreadable, ".", None, format!("the directory cannot be listed: {e}"), None);
            Vec::new()
        }
    };
    entries.sort();
    let mut candidates: BTreeMap<String, Vec<(String, std::time::SystemTime, ShapeModule)>> = BTreeMap::new();
    for file in entries {
        if [MANIFEST, JOURNAL, LOCK, MANIFEST_LOG].contains(&file.as_str()) || c.references(&file) {
            continue;
        }
        let path = dir.join(&file);
        if fsx::is_temp_name(&file) {
            match fsx::is_locked(&path) {
                Some(false) => {
                    let detail = "a temporary file of a writer that stopped part-way".to_string();
                    out.find(Kind::StaleTemp, &file, None, detail, Some(Fix::Remove(file.clone())));
                }
                Some(true) => out.find(Kind::LiveTemp, &file, None, "a writer is writing it".into(), None),
                None => out.find(Kind::LiveTemp, &file, None, "cannot be opened to tell".into(), None),
            }
            continue;
        }
        if file.ends_with(".mlsm.tmp") || file == "collection.json.tmp" {
            let detail = "a temporary file of an older modlat's interrupted write".to_string();
            out.find(Kind::StaleTemp, &file, None, detail, Some(Fix::Remove(file.clone())));
            continue;
        }
        if !file.ends_with(".mlsm") || !path.is_file() {
            continue;
        }
        let parsed = std::fs::read(&path)
            .map_err(|e| e.to_string())
            .and_then(|b| ShapeModule::from_bytes(&b, Some(c.spec())).map_err(|e| e.to_string()));
        match parsed {
            Ok(module) => {
                let mtime = path.metadata().and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
                candidates.entry(module.name().to_string()).or_default().push((file, mtime, module));
            }
            Err(e) => out.find(Kind::Foreign, &file, None, format!("not a module of this collection: {e}"), None),
        }
    }
    for (name, mut files) in candidates {
        // The newest file of a name that is not a member is adopted; the others are superseded.
        files.sort_by(|a, b| (a.1, &a.0).cmp(&(b.1, &b.0)));
        let adopt = if listed.contains(name.as_str()) { None } else { files.pop() };
        for (file, _, _) in files {
            let detail = format!("'{name}' is a member through another file");
            out.find(Kind::Superseded, &file, Some(&name), detail, Some(Fix::Remove(file.clone())));
        }
        if let Some((file, _, module)) = adopt {
            let detail = format!("a module of '{name}' that no record lists (an add that did not commit)");
            let fix = c.member_of(&module, "", &file).ok().map(|(m, _)| Fix::Adopt(m));
            out.find(Kind::Orphan, &file, Some(&name), detail, fix);
        }
    }
    let j = &state.journal;
    if j.torn > 0 {
        let detail = format!("ends in {} bytes of a record whose write did not finish", j.torn);
        out.find(Kind::TornJournal, JOURNAL, None, detail, Some(Fix::Rebuild));
    }
    for (line, why) in &j.bad {
        out.find(Kind::BadJournal, JOURNAL, None, format!("line {line} is not a record: {why}"), Some(Fix::Rebuild));
    }
    for a in &state.anomalies {
        match a {
            Anomaly::Gap { .. } => out.find(Kind::BadJournal, JOURNAL, None, a.to_string(), Some(Fix::Rebuild)),
            _ => out.find(Kind::Anomaly, JOURNAL, None, a.to_string(), None),
        }
    }
    out
}

impl CollectionDir {
    /// Checks the collection under the directory's shared lock (writers wait
    /// until it is done; it reads every module).
    pub fn check(&self) -> Result<Report, CollectionError> {
        let _lock = fsx::shared(self.path())?;
        let state = self.load(true)?;
        Ok(inspect(self.path(), &state).report)
    }

    /// Repairs what [`CollectionDir::check`] finds, under the exclusive lock,
    /// and returns the check of the result with what was done. The new
    /// members are committed as one snapshot (the journal folded into it);
    /// removals of files no record lists come after.
    pub fn repair(&self) -> Result<Report, CollectionError> {
        let _lock = fsx::exclusive(self.path())?;
        let mut done = Vec::new();
        // A dropped entry can free a file for adoption, so go round until
        // nothing is left to do (twice in the worst case seen).
        for _ in 0..4 {
            let state = self.load(true)?;
            let inspection = inspect(self.path(), &state);
            if inspection.fixes.is_empty() && state.collection.version() == modlat_latent::MANIFEST_VERSION {
                let mut report = inspection.report;
                report.repaired = done;
                return Ok(report);
            }
            let mut next = state.collection.clone();
            let mut removals = Vec::new();
            for fix in inspection.fixes {
                let change = match fix {
                    Fix::Drop(name) => {
                        done.push(format!("dropped '{name}' (its module file is gone or wrong)"));
                        Change::Drop(name)
                    }
                    Fix::Record(m) => {
                        done.push(format!("recorded the size and checksum of {}", m.file));
                        Change::Replace(m)
                    }
                    Fix::Adopt(m) => {
                        done.push(format!("adopted {} as '{}'", m.file, m.name));
                        Change::Add(m)
                    }
                    Fix::Remove(file) => {
                        removals.push(file);
                        continue;
                    }
                    Fix::Rebuild => continue,
                };
                let record = next.next_record(change);
                next.apply(&record)?;
            }
            let mut journal = self.journal_file()?;
            self.compact_locked(&next, &mut journal)?;
            if state.journal.torn > 0 || !state.journal.bad.is_empty() {
                done.push("rebuilt the journal into the snapshot".into());
            }
            for file in removals {
                let path = self.path().join(&file);
                match std::fs::remove_file(&path) {
                    Ok(()) => done.push(format!("removed {file}")),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(CollectionError::Io { path, source: e }),
                }
            }
        }
        let state = self.load(true)?;
        let mut report = inspect(self.path(), &state).report;
        report.repaired = done;
        Ok(report)
    }
}
