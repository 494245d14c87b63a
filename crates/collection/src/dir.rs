//! [`CollectionDir`]: a collection directory — create, read, add (or
//! replace) a member, read a member's module, compact the journal.
//!
//! An add writes the module into a temporary file (no lock held: builds and
//! writes of many writers overlap), then, under the directory's exclusive
//! lock, re-reads the state, checks the name, renames the module file into
//! place and appends one record to the journal. Only then is the add
//! reported. See the crate docs for the crash analysis.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use modlat_latent::{
    Change, Collection, JOURNAL, Journal, MANIFEST, Member, MemberFile, ModuleOptions, Record, ShapeModule, checksum,
    module_file, replacement_file,
};

use crate::fsx::{self, DirLock, Temp};
use crate::{CollectionError, FaultHook, Step};

/// Journal records after which an add folds the journal into the snapshot,
/// at the least (an add compacts once the journal holds at least this many
/// records and at least as many as the snapshot has members, so compaction
/// costs O(1) per add on average).
pub const DEFAULT_COMPACT_AFTER: usize = 64;

/// A collection directory: the handle through which the CLI, the Python
/// bindings and the Dask build read and change it.
#[derive(Clone)]
pub struct CollectionDir {
    dir: PathBuf,
    fault: Option<FaultHook>,
    compact_after: usize,
}

impl std::fmt::Debug for CollectionDir {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollectionDir")
            .field("dir", &self.dir)
            .field("fault", &self.fault.is_some())
            .field("compact_after", &self.compact_after)
            .finish()
    }
}

/// What an add did.
#[derive(Debug, Clone)]
pub struct Added {
    /// The member as recorded.
    pub member: Member,
    /// The member it replaced, if any.
    pub replaced: Option<Member>,
    /// The collection right after the add (other writers may have added more since).
    pub collection: Collection,
    /// Problems after the add was committed (a failed compaction, an old
    /// module file that could not be removed): the add stands.
    pub warnings: Vec<String>,
}

/// A further file of a member to write with it: its role, the name it
/// should have, and its bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct NewFile {
    /// What it holds (e.g. `basis`).
    pub role: String,
    /// Its file name (one a member of another name cannot have: it starts with the member's name and a dot).
    pub file: String,
    /// Its bytes.
    pub bytes: Vec<u8>,
}

/// The state of a directory as read under its lock.
pub(crate) struct State {
    pub(crate) collection: Collection,
    /// Members of the snapshot before the journal was replayed.
    pub(crate) snapshot_members: usize,
    /// Seq of the snapshot.
    pub(crate) snapshot_seq: u64,
    /// The journal as read.
    pub(crate) journal: Journal,
    /// Anomalies of the replay.
    pub(crate) anomalies: Vec<modlat_latent::Anomaly>,
}

impl State {
    /// Records in the journal that the snapshot does not hold.
    pub(crate) fn live_records(&self) -> usize {
        self.journal.records.iter().filter(|r| r.seq > self.snapshot_seq).count()
    }
}

impl CollectionDir {
    /// The collection directory `dir`, not touching the disk.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into(), fault: None, compact_after: DEFAULT_COMPACT_AFTER }
    }

    /// The same directory, calling `hook` at every [`Step`] of a write.
    pub fn with_fault_hook(mut self, hook: FaultHook) -> Self {
        self.fault = Some(hook);
        self
    }

    /// The same directory, compacting after `records` journal records at the
    /// least (default [`DEFAULT_COMPACT_AFTER`]; at least 1).
    pub fn with_compact_after(mut self, records: usize) -> Self {
        self.compact_after = records.max(1);
        self
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    pub(crate) fn fault(&self, step: Step) -> Result<(), CollectionError> {
        match &self.fault {
            Some(hook) => hook(step).map_err(|source| CollectionError::Io {
                path: self.dir.clone(),
                source: std::io::Error::new(source.kind(), format!("at {step}: {source}")),
            }),
            None => Ok(()),
        }
    }

    /// Whether `dir` holds a manifest.
    pub fn exists(&self) -> bool {
        self.dir.join(MANIFEST).is_file()
    }

    /// Creates an empty collection in the directory (made if missing).
    /// Refused when one is there already, also one that another process
    /// created a moment ago.
    pub fn create(&self, spec: &str, options: &ModuleOptions) -> Result<Collection, CollectionError> {
        std::fs::create_dir_all(&self.dir).map_err(CollectionError::io(&self.dir))?;
        let _lock = fsx::exclusive(&self.dir)?;
        let journal = self.dir.join(JOURNAL);
        if self.exists() || journal.metadata().is_ok_and(|m| m.len() > 0) {
            return Err(CollectionError::Exists { dir: self.dir.clone() });
        }
        let collection = Collection::new(spec, options);
        self.write_snapshot(&collection)?;
        Ok(collection)
    }

    /// Reads the collection: the snapshot with the journal replayed onto it,
    /// under the directory's shared lock (a writer's commit is never seen
    /// half-way). A journal whose last line is unfinished reads without it
    /// (that add never completed).
    pub fn read(&self) -> Result<Collection, CollectionError> {
        let lock = fsx::shared(&self.dir)?;
        // Without a lock (a read-only copy: no lock file can be made) a
        // compaction can run between reading the snapshot and the journal;
        // the records then have a gap. Read again before calling it damage.
        let tries = if lock.is_some() { 1 } else { 5 };
        let mut attempt = 0;
        loop {
            match self.load(false) {
                Err(CollectionError::Manifest { .. }) if attempt + 1 < tries => {
                    std::thread::sleep(std::time::Duration::from_millis(20 << attempt));
                    attempt += 1;
                }
                result => return result.map(|state| state.collection),
            }
        }
    }

    /// Reads the snapshot and the journal and replays it (the caller holds a
    /// lock). `lenient`: go on past bad lines and missing records (check and
    /// repair); otherwise they are errors naming `check --repair`.
    pub(crate) fn load(&self, lenient: bool) -> Result<State, CollectionError> {
        let path = self.dir.join(MANIFEST);
        let text = match std::fs::read(&path) {
            Ok(bytes) => String::from_utf8(bytes)
                .map_err(|_| CollectionError::Manifest { path: path.clone(), what: "not UTF-8 text".into() })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CollectionError::NotACollection { dir: self.dir.clone() });
            }
            Err(e) => return Err(CollectionError::Io { path, source: e }),
        };
        let mut collection = Collection::from_json(&text)
            .map_err(|e| CollectionError::Manifest { path: path.clone(), what: e.to_string() })?;
        let (snapshot_members, snapshot_seq) = (collection.members().len(), collection.seq());
        let jpath = self.dir.join(JOURNAL);
        let bytes = match std::fs::read(&jpath) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(CollectionError::Io { path: jpath, source: e }),
        };
        let journal = Journal::parse(&bytes);
        let anomalies = if lenient {
            collection.replay_lenient(&journal.records)
        } else {
            if let Some((line, why)) = journal.bad.first() {
                return Err(CollectionError::Manifest {
                    path: jpath,
                    what: format!(
                        "line {line} is not a record ({why}); `modlat collection check {} --repair` rebuilds the journal",
                        self.dir.display()
                    ),
                });
            }
            collection.replay(&journal.records).map_err(|e| CollectionError::Manifest {
                path: jpath.clone(),
                what: format!("{e}; `modlat collection check {} --repair` rebuilds the journal", self.dir.display()),
            })?
        };
        Ok(State { collection, snapshot_members, snapshot_seq, journal, anomalies })
    }

    /// Writes `collection` as the snapshot (temporary file, synced, renamed,
    /// directory synced). The caller holds the exclusive lock.
    pub(crate) fn write_snapshot(&self, collection: &Collection) -> Result<(), CollectionError> {
        let mut temp = Temp::create(&self.dir, MANIFEST)?;
        temp.write(collection.to_json().as_bytes())?;
        temp.persist(&self.dir.join(MANIFEST))
    }

    /// Opens the journal for an append under the exclusive lock: a torn
    /// tail (a writer killed part-way through its line) is cut off first.
    /// Returns the file and the offset to write at.
    fn open_journal(&self, state: &mut State) -> Result<(File, u64), CollectionError> {
        let path = self.dir.join(JOURNAL);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(CollectionError::io(&path))?;
        // Read again through this handle: on a network file system the lock
        // just taken is what makes this read current.
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(CollectionError::io(&path))?;
        if bytes.len() != state.journal.committed + state.journal.torn {
            state.journal = Journal::parse(&bytes);
        }
        let committed = state.journal.committed as u64;
        if state.journal.torn > 0 {
            file.set_len(committed).and_then(|()| file.sync_all()).map_err(CollectionError::io(&path))?;
            state.journal.torn = 0;
        }
        Ok((file, committed))
    }

    /// Appends one record line at `at` and syncs it; on failure the journal
    /// is cut back to `at`, so no half line stays behind a live writer.
    fn append(&self, file: &mut File, at: u64, record: &Record) -> Result<(), CollectionError> {
        let path = self.dir.join(JOURNAL);
        let line = record.to_line();
        let bytes = line.as_bytes();
        let result = (|| -> Result<(), CollectionError> {
            file.seek(SeekFrom::Start(at)).map_err(CollectionError::io(&path))?;
            if self.fault.is_some() {
                let half = bytes.len() / 2;
                file.write_all(&bytes[..half]).map_err(CollectionError::io(&path))?;
                self.fault(Step::RecordTorn)?;
                file.write_all(&bytes[half..]).map_err(CollectionError::io(&path))?;
            } else {
                file.write_all(bytes).map_err(CollectionError::io(&path))?;
            }
            file.sync_data().map_err(CollectionError::io(&path))
        })();
        if result.is_err() {
            let _ = file.set_len(at).and_then(|()| file.sync_all());
        }
        result
    }

    /// Takes the exclusive lock and reads the state for a write: a version 1
    /// manifest is rewritten as the current version first, so that an older
    /// modlat, which would not see the journal, refuses the directory instead
    /// of reading it without its latest members.
    pub(crate) fn lock_for_write(&self) -> Result<(DirLock, State), CollectionError> {
        let lock = fsx::exclusive(&self.dir)?;
        let state = self.load(false)?;
        if state.collection.version() < modlat_latent::MANIFEST_VERSION {
            self.write_snapshot(&state.collection)?;
        }
        Ok((lock, state))
    }

    /// Adds a built module as a member (or, with `replace`, puts it in the
    /// place of the member of its name). Its spec must be the collection's;
    /// without `replace` its name must be new, which is checked before any
    /// file is written and again under the lock (another writer may have
    /// added the name meanwhile).
    pub fn add(&self, module: &ShapeModule, source: &str, replace: bool) -> Result<Added, CollectionError> {
        self.add_with_files(module, source, replace, &[], None)
    }

    /// [`CollectionDir::add`] with further files of the new member (e.g. its
    /// functional basis), written completely before the record that lists
    /// them; a file whose name another member of the collection uses gets
    /// `+<seq>` after the member's name. With `seen = Some(state)` the add
    /// was computed from that state of the collection (its other members'
    /// files): it is refused with [`CollectionError::Stale`] when, under the
    /// lock, the generation differs or a member of `state` was replaced or
    /// dropped since (members other writers added meanwhile are no conflict:
    /// the add read none of their files).
    pub fn add_with_files(
        &self,
        module: &ShapeModule,
        source: &str,
        replace: bool,
        files: &[NewFile],
        seen: Option<&Collection>,
    ) -> Result<Added, CollectionError> {
        let current = self.read()?;
        let name = module.name().to_string();
        if !replace && current.member(&name).is_ok() {
            return Err(CollectionError::NameTaken { dir: self.dir.clone(), name });
        }
        for f in files {
            if !f.file.starts_with(&format!("{name}.")) {
                return Err(CollectionError::Member {
                    path: self.dir.join(&f.file),
                    what: format!("a file of member '{name}' must be named '{name}.…'"),
                });
            }
        }
        let (member, bytes) = current.member_of(module, source, "")?;
        let mut temp = Temp::create_guarded(&self.dir, &module_file(&name))?;
        self.fault(Step::TempCreated)?;
        temp.write(&bytes)?;
        let mut temps = Vec::with_capacity(files.len());
        for f in files {
            let mut t = Temp::create_guarded(&self.dir, &f.file)?;
            t.write(&f.bytes)?;
            temps.push(t);
        }
        self.fault(Step::TempWritten)?;
        let (_lock, mut state) = self.lock_for_write()?;
        self.fault(Step::Locked)?;
        if let Some(seen) = seen {
            self.check_unchanged(seen, &state.collection, true)?;
        }
        let existing = state.collection.member(&name).ok().cloned();
        if existing.is_some() && !replace {
            return Err(CollectionError::NameTaken { dir: self.dir.clone(), name });
        }
        let mut record = state.collection.next_record(Change::Add(member.clone()));
        let file = if state.collection.references(&module_file(&name)) {
            replacement_file(&name, record.seq)
        } else {
            module_file(&name)
        };
        let extra: Vec<MemberFile> = files
            .iter()
            .map(|f| {
                let file = if state.collection.references(&f.file) {
                    format!("{name}+{}{}", record.seq, &f.file[name.len()..])
                } else {
                    f.file.clone()
                };
                MemberFile { role: f.role.clone(), file, bytes: f.bytes.len() as u64, checksum: checksum(&f.bytes) }
            })
            .collect();
        let member = Member { file: file.clone(), files: extra.clone(), ..member };
        record.change = match existing {
            Some(_) => Change::Replace(member.clone()),
            None => Change::Add(member.clone()),
        };
        let (mut journal, at) = self.open_journal(&mut state)?;
        let target = self.dir.join(&file);
        let committed = (|| {
            for (t, f) in temps.iter_mut().zip(&extra) {
                t.persist(&self.dir.join(&f.file))?;
            }
            temp.persist(&target)?;
            self.fault(Step::Renamed)?;
            self.append(&mut journal, at, &record)
        })();
        if let Err(e) = committed {
            // Nothing lists the files: take them away again.
            if temp.is_persisted() {
                let _ = std::fs::remove_file(&target);
            }
            for (t, f) in temps.iter().zip(&extra) {
                if t.is_persisted() {
                    let _ = std::fs::remove_file(self.dir.join(&f.file));
                }
            }
            return Err(e);
        }
        self.fault(Step::Recorded)?;
        state.collection.apply(&record)?;
        let mut warnings = Vec::new();
        if let Some(old) = &existing {
            for f in std::iter::once(&old.file).chain(old.files.iter().map(|f| &f.file)) {
                if !state.collection.references(f) {
                    if let Err(e) = std::fs::remove_file(self.dir.join(f)) {
                        if e.kind() != std::io::ErrorKind::NotFound {
                            warnings.push(format!("{}: could not remove the replaced file: {e}", f));
                        }
                    }
                }
            }
        }
        let live = state.live_records() + 1;
        if live >= self.compact_after.max(state.snapshot_members) {
            if let Err(e) = self.compact_locked(&state.collection, &mut journal) {
                warnings.push(format!("compacting the journal failed (the add stands): {e}"));
            }
        }
        Ok(Added { member, replaced: existing, collection: state.collection, warnings })
    }

    /// Refuses a write computed from `seen` when the collection is now another
    /// one: another generation, or members replaced or dropped, or (unless
    /// `additions` are allowed) members added.
    fn check_unchanged(&self, seen: &Collection, now: &Collection, additions: bool) -> Result<(), CollectionError> {
        if seen.generation() != now.generation() {
            return Err(CollectionError::Stale {
                dir: self.dir.clone(),
                what: format!(
                    "a re-solve committed generation {} after this write read generation {}",
                    now.generation(),
                    seen.generation()
                ),
            });
        }
        if additions {
            if let Some(m) = seen.members().iter().find(|m| now.member(&m.name).ok() != Some(*m)) {
                return Err(CollectionError::Stale {
                    dir: self.dir.clone(),
                    what: format!("member '{}' was replaced or dropped while this write was computed", m.name),
                });
            }
        } else if seen.members() != now.members() {
            return Err(CollectionError::Stale {
                dir: self.dir.clone(),
                what: format!(
                    "the members changed while this write was computed ({} then, {} now)",
                    seen.members().len(),
                    now.members().len()
                ),
            });
        }
        Ok(())
    }

    /// The bytes of member `name`'s file of role `role`, checked against its
    /// record (size and checksum). A member without such a file is
    /// [`CollectionError::NoFile`].
    pub fn member_file(&self, collection: &Collection, name: &str, role: &str) -> Result<Vec<u8>, CollectionError> {
        let member = collection.member(name)?;
        let Some(f) = member.files.iter().find(|f| f.role == role) else {
            return Err(CollectionError::NoFile {
                dir: self.dir.clone(),
                name: name.to_string(),
                role: role.to_string(),
                hint: String::new(),
            });
        };
        let path = self.dir.join(&f.file);
        let bytes = std::fs::read(&path).map_err(CollectionError::io(&path))?;
        if bytes.len() as u64 != f.bytes || checksum(&bytes) != f.checksum {
            return Err(CollectionError::Member {
                path,
                what: format!(
                    "{} bytes with checksum {}, but the manifest records {} bytes with {}",
                    bytes.len(),
                    checksum(&bytes),
                    f.bytes,
                    f.checksum
                ),
            });
        }
        Ok(bytes)
    }

    /// A whole-collection rewrite computed from `seen` (e.g. a joint
    /// re-solve): every `(member, file)` is written first (temporary files,
    /// no lock held), then under the exclusive lock — refused with
    /// [`CollectionError::Stale`] when the collection is no longer `seen` —
    /// renamed into place and committed by one snapshot of generation
    /// `seen.generation() + 1` listing them in place of the member's files of
    /// the same roles (the journal emptied into it); the files they replace
    /// are removed last. A crash before the snapshot's rename leaves the old
    /// generation whole (the new files are files no record lists); after it,
    /// the new one.
    pub fn rewrite(&self, seen: &Collection, files: &[(String, NewFile)]) -> Result<Collection, CollectionError> {
        let next_generation = seen.generation() + 1;
        let mut temps = Vec::with_capacity(files.len());
        for (name, f) in files {
            if !f.file.starts_with(&format!("{name}.")) {
                return Err(CollectionError::Member {
                    path: self.dir.join(&f.file),
                    what: format!("a file of member '{name}' must be named '{name}.…'"),
                });
            }
            let mut t = Temp::create_guarded(&self.dir, &f.file)?;
            t.write(&f.bytes)?;
            temps.push(t);
        }
        self.fault(Step::TempWritten)?;
        let (_lock, mut state) = self.lock_for_write()?;
        self.fault(Step::Locked)?;
        self.check_unchanged(seen, &state.collection, false)?;
        let records: Vec<(String, MemberFile)> = files
            .iter()
            .map(|(name, f)| {
                let record = MemberFile {
                    role: f.role.clone(),
                    file: f.file.clone(),
                    bytes: f.bytes.len() as u64,
                    checksum: checksum(&f.bytes),
                };
                (name.clone(), record)
            })
            .collect();
        if let Some((_, f)) = records.iter().find(|(_, f)| state.collection.references(&f.file)) {
            return Err(CollectionError::Member {
                path: self.dir.join(&f.file),
                what: "the rewrite would overwrite a file the current generation lists".into(),
            });
        }
        let next = state.collection.rewritten(next_generation, &records)?;
        let (mut journal, _) = self.open_journal(&mut state)?;
        for (t, (_, f)) in temps.iter_mut().zip(&records) {
            t.persist(&self.dir.join(&f.file))?;
        }
        self.fault(Step::Renamed)?;
        self.compact_locked(&next, &mut journal)?;
        self.fault(Step::Recorded)?;
        for m in state.collection.members() {
            for f in &m.files {
                if !next.references(&f.file) {
                    let _ = std::fs::remove_file(self.dir.join(&f.file));
                }
            }
        }
        Ok(next)
    }

    /// Folds the journal into the snapshot now, under the exclusive lock.
    pub fn compact(&self) -> Result<Collection, CollectionError> {
        let (_lock, mut state) = self.lock_for_write()?;
        let (mut journal, _) = self.open_journal(&mut state)?;
        self.compact_locked(&state.collection, &mut journal)?;
        Ok(state.collection)
    }

    /// Writes `collection` as the snapshot, then empties the journal. A crash
    /// between the two leaves records the snapshot holds, which replay skips.
    pub(crate) fn compact_locked(&self, collection: &Collection, journal: &mut File) -> Result<(), CollectionError> {
        self.write_snapshot(collection)?;
        self.fault(Step::SnapshotWritten)?;
        let path = self.dir.join(JOURNAL);
        journal.set_len(0).and_then(|()| journal.sync_all()).map_err(CollectionError::io(&path))?;
        self.fault(Step::Compacted)
    }

    /// The journal file, opened for a rewrite under the exclusive lock.
    pub(crate) fn journal_file(&self) -> Result<File, CollectionError> {
        let path = self.dir.join(JOURNAL);
        OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(CollectionError::io(&path))
    }

    /// Member `name`'s module, read from its file: the file must be the one
    /// recorded (size and checksum, when recorded) and hold that shape.
    pub fn module(&self, collection: &Collection, name: &str) -> Result<ShapeModule, CollectionError> {
        let member = collection.member(name)?;
        let path = self.dir.join(&member.file);
        let bytes = std::fs::read(&path).map_err(CollectionError::io(&path))?;
        if !member.checksum.is_empty() && (bytes.len() as u64 != member.bytes || checksum(&bytes) != member.checksum) {
            return Err(CollectionError::Member {
                path,
                what: format!(
                    "{} bytes with checksum {}, but the manifest records {} bytes with {}",
                    bytes.len(),
                    checksum(&bytes),
                    member.bytes,
                    member.checksum
                ),
            });
        }
        collection.module_from_bytes(name, &bytes).map_err(|e| CollectionError::Member { path, what: e.to_string() })
    }
}
