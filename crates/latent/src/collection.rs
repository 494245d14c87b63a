//! [`Collection`]: the manifest of a set of shape modules sharing one
//! descriptor spec, and the [`Record`]s of its journal. The crate opens no
//! files: the manifest and the journal are JSON text and the modules `.mlsm`
//! bytes; the `modlat-collection` crate keeps them in a directory (locking,
//! appends, compaction, check and repair) for the CLI and Python alike.
//!
//! A collection directory holds a snapshot, [`MANIFEST`] (`collection.json`,
//! format v2: spec, options, generation, the sequence number `seq` of the
//! last journal record it contains, the members), and a journal, [`JOURNAL`]
//! (`collection.journal`, JSON Lines): one [`Record`] per change since the
//! snapshot, numbered `seq + 1, seq + 2, …`. A record is committed once its
//! line ends in `\n`; a shorter tail is a write that never finished
//! ([`Journal::torn`]). Replaying skips records the snapshot already holds,
//! so a snapshot that was rewritten while its journal was not yet emptied
//! still reads back right. Version 1 manifests (no journal, no checksums)
//! read as they are.

use crate::{LatentError, ModuleOptions, ShapeModule};

/// File name of the manifest (the snapshot) inside a collection directory.
pub const MANIFEST: &str = "collection.json";

/// File name of the journal (JSON Lines of [`Record`]s) inside a collection directory.
pub const JOURNAL: &str = "collection.journal";

/// File name of the standalone append-only manifest ([`Collection::header_line`]
/// then one [`Collection::member_line`] per shape): a single file, no snapshot,
/// no journal records.
pub const MANIFEST_LOG: &str = "collection.jsonl";

/// The manifest version [`Collection::to_json`] writes (`collection.json`
/// v2: generation, `seq`, per-member size and checksum). Version 1 reads too.
pub const MANIFEST_VERSION: u32 = 2;

/// An additional per-member file (written completely before the record that
/// lists it, like the module file), checked by `modlat collection check`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemberFile {
    /// What the file holds (e.g. `basis`).
    pub role: String,
    /// File name inside the collection directory.
    pub file: String,
    /// Size in bytes.
    pub bytes: u64,
    /// [`checksum`] of its bytes.
    pub checksum: String,
}

/// One member of a collection, as listed in the manifest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Member {
    /// Shape name (unique in the collection).
    pub name: String,
    /// Module file name (`<name>.mlsm`; a replacement may get `<name>+<seq>.mlsm`).
    pub file: String,
    /// Where the shape came from (e.g. the mesh path).
    pub source: String,
    /// |V|.
    pub n_vertices: usize,
    /// Dictionary rank r.
    pub rank: usize,
    /// cond(E); infinite for a singular E. Written as a JSON number when
    /// finite and as the string `"inf"` otherwise (JSON has no infinity), so
    /// every value reads back.
    #[serde(with = "any_f64")]
    pub cond: f64,
    /// Size of the module file in bytes (0: not recorded, a v1 manifest).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bytes: u64,
    /// [`checksum`] of the module file (empty: not recorded, a v1 manifest).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub checksum: String,
    /// Further files of this member (e.g. the `shape`, `edges` and `basis`
    /// files of a collection's functional bases).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<MemberFile>,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// The checksum recorded for a member's file: `crc32:` and the CRC-32 of its
/// bytes in hexadecimal (with the size beside it, enough to tell a file that
/// changed after its record was written from the one recorded).
pub fn checksum(bytes: &[u8]) -> String {
    format!("crc32:{:08x}", crc32fast::hash(bytes))
}

/// The name of the module file a new member `name` gets: `<name>.mlsm`.
pub fn module_file(name: &str) -> String {
    format!("{name}.mlsm")
}

/// The name of the module file of member `name` replaced by record `seq`
/// while `<name>.mlsm` is still in use: `<name>+<seq>.mlsm` (`+` is not a
/// name character, so it cannot be another member's file).
pub fn replacement_file(name: &str, seq: u64) -> String {
    format!("{name}+{seq}.mlsm")
}

/// Serde for an `f64` that may be infinite or NaN: finite values as JSON
/// numbers, the others as the strings `"inf"`, `"-inf"`, `"nan"`. `null` (what
/// a plain `f64` field gives a non-finite value in serde_json) reads as
/// infinity, so manifests written that way still open.
mod any_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Option::<Repr>::deserialize(d)? {
            Some(Repr::Number(v)) => Ok(v),
            Some(Repr::Text(t)) => match t.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                other => {
                    Err(serde::de::Error::custom(format!("'{other}' is not a number, \"inf\", \"-inf\" or \"nan\"")))
                }
            },
            None => Ok(f64::INFINITY),
        }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Manifest {
    format: String,
    version: u32,
    spec: String,
    options: ModuleOptions,
    #[serde(default)]
    generation: u64,
    #[serde(default)]
    seq: u64,
    members: Vec<Member>,
}

/// The manifest of a collection: one descriptor spec, one set of build
/// options, and the members in the order they were added. Adding a shape
/// records only that shape; every module is built from its own shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Collection {
    manifest: Manifest,
}

/// One change of a collection, as a line of its journal.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// A new member.
    Add(Member),
    /// A member that takes the place of the one of the same name.
    Replace(Member),
    /// The member of this name leaves the collection (its module file was lost).
    Drop(String),
}

/// A journal record: change number `seq` (consecutive from the snapshot's
/// `seq + 1`), made by a writer that saw collection generation `generation`.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Sequence number.
    pub seq: u64,
    /// The collection generation the writer saw.
    pub generation: u64,
    /// What changed.
    pub change: Change,
}

/// The JSON form of a [`Record`]: `{"seq", "generation", "op", "member" | "name"}`.
#[derive(serde::Serialize, serde::Deserialize)]
struct RecordLine {
    seq: u64,
    generation: u64,
    op: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    member: Option<Member>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
}

impl Record {
    /// The record as one journal line (with its `\n`).
    pub fn to_line(&self) -> String {
        let (op, member, name) = match &self.change {
            Change::Add(m) => ("add", Some(m.clone()), None),
            Change::Replace(m) => ("replace", Some(m.clone()), None),
            Change::Drop(n) => ("drop", None, Some(n.clone())),
        };
        let line = RecordLine { seq: self.seq, generation: self.generation, op: op.into(), member, name };
        // Serialising plain data cannot fail.
        serde_json::to_string(&line).unwrap_or_default() + "\n"
    }

    /// Parses one journal line (without its `\n`).
    pub fn from_line(line: &str) -> Result<Self, String> {
        let r: RecordLine = serde_json::from_str(line).map_err(|e| e.to_string())?;
        let change = match (r.op.as_str(), r.member, r.name) {
            ("add", Some(m), None) => Change::Add(m),
            ("replace", Some(m), None) => Change::Replace(m),
            ("drop", None, Some(n)) => Change::Drop(n),
            (op, _, _) => {
                return Err(format!("'{op}' record without exactly its member (add, replace) or name (drop)"));
            }
        };
        Ok(Self { seq: r.seq, generation: r.generation, change })
    }

    /// The member name the record is about.
    pub fn name(&self) -> &str {
        match &self.change {
            Change::Add(m) | Change::Replace(m) => &m.name,
            Change::Drop(n) => n,
        }
    }
}

/// A journal read from its bytes: the committed records, the committed
/// length, an unfinished tail and the complete lines that did not parse.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Journal {
    /// The records of the committed lines that parse, in file order.
    pub records: Vec<Record>,
    /// Bytes up to and including the last `\n`.
    pub committed: usize,
    /// Bytes after it: a record whose write never finished (a crash, or a
    /// writer that is still writing when read without the lock).
    pub torn: usize,
    /// Committed lines that do not parse: (1-based line number, why).
    pub bad: Vec<(usize, String)>,
}

impl Journal {
    /// Splits `bytes` into records; never fails (see [`Journal::bad`]).
    pub fn parse(bytes: &[u8]) -> Self {
        let committed = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let mut journal = Journal { committed, torn: bytes.len() - committed, ..Default::default() };
        for (i, line) in bytes[..committed].split(|&b| b == b'\n').enumerate() {
            if line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let parsed = std::str::from_utf8(line).map_err(|e| e.to_string()).and_then(Record::from_line);
            match parsed {
                Ok(r) => journal.records.push(r),
                Err(why) => journal.bad.push((i + 1, why)),
            }
        }
        journal
    }
}

/// A record that replays but shows that two writers were not kept apart
/// (a file system whose locks are not shared between its clients), or that
/// the journal was edited.
#[derive(Debug, Clone, PartialEq)]
pub enum Anomaly {
    /// An `add` of a name already listed (it replaced the earlier member).
    DuplicateAdd {
        /// Record number.
        seq: u64,
        /// The name.
        name: String,
    },
    /// A `replace` or `drop` of a name not listed.
    NotListed {
        /// Record number.
        seq: u64,
        /// The name.
        name: String,
    },
    /// Records `from..=to` are missing (lines of the journal lost); only
    /// [`Collection::replay_lenient`] goes on past them.
    Gap {
        /// First missing record.
        from: u64,
        /// Last missing record.
        to: u64,
    },
}

impl std::fmt::Display for Anomaly {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Anomaly::DuplicateAdd { seq, name } => {
                write!(f, "record {seq} adds '{name}', which was already listed (writers were not serialised)")
            }
            Anomaly::NotListed { seq, name } => write!(f, "record {seq} changes '{name}', which was not listed"),
            Anomaly::Gap { from, to } => write!(f, "journal records {from}..{to} are missing"),
        }
    }
}

impl Collection {
    /// An empty collection.
    pub fn new(spec: &str, options: &ModuleOptions) -> Self {
        Self {
            manifest: Manifest {
                format: "modlat-collection".into(),
                version: MANIFEST_VERSION,
                spec: spec.to_string(),
                options: *options,
                generation: 0,
                seq: 0,
                members: Vec::new(),
            },
        }
    }

    /// Parses a manifest written by [`Collection::to_json`] (v2) or by an
    /// earlier modlat (v1). A newer version is refused with an error naming it.
    pub fn from_json(text: &str) -> Result<Self, LatentError> {
        #[derive(serde::Deserialize)]
        struct Head {
            format: String,
            version: u32,
        }
        let head: Head =
            serde_json::from_str(text).map_err(|e| LatentError::Collection { what: format!("bad manifest: {e}") })?;
        if head.format != "modlat-collection" {
            return Err(LatentError::Collection {
                what: format!("manifest format '{}' is not modlat-collection", head.format),
            });
        }
        if head.version == 0 || head.version > MANIFEST_VERSION {
            return Err(LatentError::Collection {
                what: format!(
                    "manifest is modlat-collection v{}, this modlat reads v1 and v{MANIFEST_VERSION}: upgrade modlat",
                    head.version
                ),
            });
        }
        let manifest: Manifest =
            serde_json::from_str(text).map_err(|e| LatentError::Collection { what: format!("bad manifest: {e}") })?;
        Ok(Self { manifest })
    }

    /// The version of the manifest this was read from (what [`Collection::new`]
    /// makes and [`Collection::to_json`] writes: [`MANIFEST_VERSION`]).
    pub fn version(&self) -> u32 {
        self.manifest.version
    }

    /// The sequence number of the last change this collection holds (0: none).
    pub fn seq(&self) -> u64 {
        self.manifest.seq
    }

    /// The generation: 0 until a whole-collection rewrite commits a new one.
    pub fn generation(&self) -> u64 {
        self.manifest.generation
    }

    /// The record of `change` that would follow this state.
    pub fn next_record(&self, change: Change) -> Record {
        Record { seq: self.manifest.seq + 1, generation: self.manifest.generation, change }
    }

    /// Applies one journal record. A record the state already holds
    /// (`seq ≤` [`Collection::seq`]) is skipped; the others must follow on
    /// without a gap. Returns what looked wrong about it, if anything.
    pub fn apply(&mut self, record: &Record) -> Result<Option<Anomaly>, LatentError> {
        if record.seq <= self.manifest.seq {
            return Ok(None);
        }
        if record.seq != self.manifest.seq + 1 {
            return Err(LatentError::Collection {
                what: format!(
                    "journal record {} follows change {}: records {}..{} are missing",
                    record.seq,
                    self.manifest.seq,
                    self.manifest.seq + 1,
                    record.seq - 1
                ),
            });
        }
        let members = &mut self.manifest.members;
        let at = members.iter().position(|m| m.name == record.name());
        let anomaly = match (&record.change, at) {
            (Change::Add(m), None) => {
                members.push(m.clone());
                None
            }
            (Change::Add(m), Some(i)) => {
                members[i] = m.clone();
                Some(Anomaly::DuplicateAdd { seq: record.seq, name: m.name.clone() })
            }
            (Change::Replace(m), Some(i)) => {
                members[i] = m.clone();
                None
            }
            (Change::Replace(m), None) => {
                members.push(m.clone());
                Some(Anomaly::NotListed { seq: record.seq, name: m.name.clone() })
            }
            (Change::Drop(_), Some(i)) => {
                members.remove(i);
                None
            }
            (Change::Drop(n), None) => Some(Anomaly::NotListed { seq: record.seq, name: n.clone() }),
        };
        self.manifest.seq = record.seq;
        Ok(anomaly)
    }

    /// Applies records in order ([`Collection::apply`]).
    pub fn replay(&mut self, records: &[Record]) -> Result<Vec<Anomaly>, LatentError> {
        let mut anomalies = Vec::new();
        for r in records {
            anomalies.extend(self.apply(r)?);
        }
        Ok(anomalies)
    }

    /// Applies records in order like [`Collection::replay`], but goes on
    /// past missing records (each gap is an [`Anomaly::Gap`]): what `check
    /// --repair` rebuilds a damaged journal from.
    pub fn replay_lenient(&mut self, records: &[Record]) -> Vec<Anomaly> {
        let mut anomalies = Vec::new();
        for r in records {
            if r.seq > self.manifest.seq + 1 {
                anomalies.push(Anomaly::Gap { from: self.manifest.seq + 1, to: r.seq - 1 });
                self.manifest.seq = r.seq - 1;
            }
            // No gap is left, so applying cannot fail.
            if let Ok(a) = self.apply(r) {
                anomalies.extend(a);
            }
        }
        anomalies
    }

    /// Whether any member lists `file` (its module or one of its further files).
    pub fn references(&self, file: &str) -> bool {
        self.members().iter().any(|m| m.file == file || m.files.iter().any(|f| f.file == file))
    }

    /// The first line of the standalone append-only manifest (JSON Lines):
    /// format, spec and options, no members. Adding a shape then appends one
    /// [`Collection::member_line`], so the cost of an add does not grow with
    /// the collection (the pretty [`Collection::to_json`] is rewritten whole).
    pub fn header_line(&self) -> String {
        let header = Manifest {
            format: "modlat-collection-log".into(),
            version: 1,
            members: Vec::new(),
            ..self.manifest.clone()
        };
        // Serialising plain data cannot fail.
        serde_json::to_string(&header).unwrap_or_default() + "\n"
    }

    /// One member as a line of the standalone append-only manifest.
    pub fn member_line(member: &Member) -> String {
        serde_json::to_string(member).unwrap_or_default() + "\n"
    }

    /// Parses a standalone append-only manifest ([`Collection::header_line`]
    /// followed by member lines; blank lines are skipped). Names must be unique.
    pub fn from_lines(text: &str) -> Result<Self, LatentError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, first)) = lines.next() else {
            return Err(LatentError::Collection { what: "empty manifest".into() });
        };
        let mut manifest: Manifest = serde_json::from_str(first)
            .map_err(|e| LatentError::Collection { what: format!("bad manifest header: {e}") })?;
        if manifest.format != "modlat-collection-log" || manifest.version != 1 {
            return Err(LatentError::Collection {
                what: format!(
                    "manifest format '{}' v{} is not modlat-collection-log v1",
                    manifest.format, manifest.version
                ),
            });
        }
        manifest.format = "modlat-collection".into();
        manifest.version = MANIFEST_VERSION;
        let mut collection = Self { manifest };
        let mut seen = std::collections::HashSet::new();
        for (i, line) in lines {
            let member: Member = serde_json::from_str(line)
                .map_err(|e| LatentError::Collection { what: format!("manifest line {}: {e}", i + 1) })?;
            if !seen.insert(member.name.clone()) {
                return Err(LatentError::Collection {
                    what: format!("manifest line {}: shape '{}' listed twice", i + 1, member.name),
                });
            }
            collection.manifest.members.push(member);
        }
        Ok(collection)
    }

    /// The manifest as pretty JSON, format v2 ([`MANIFEST_VERSION`]).
    pub fn to_json(&self) -> String {
        let manifest = Manifest { version: MANIFEST_VERSION, ..self.manifest.clone() };
        // Serialising plain data cannot fail.
        serde_json::to_string_pretty(&manifest).unwrap_or_default()
    }

    /// The descriptor spec every member shares.
    pub fn spec(&self) -> &str {
        &self.manifest.spec
    }

    /// The build options every member uses.
    pub fn options(&self) -> &ModuleOptions {
        &self.manifest.options
    }

    /// The members, in the order they were added.
    pub fn members(&self) -> &[Member] {
        &self.manifest.members
    }

    /// The member called `name`.
    pub fn member(&self, name: &str) -> Result<&Member, LatentError> {
        self.members()
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| LatentError::Collection { what: format!("no shape named '{name}' in the collection") })
    }

    /// Whether `name` can name a member: non-empty, file-safe
    /// (`[A-Za-z0-9._-]`) and without a leading dot.
    pub fn check_name(name: &str) -> Result<(), LatentError> {
        let valid = !name.is_empty()
            && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !name.starts_with('.');
        if valid {
            Ok(())
        } else {
            Err(LatentError::Collection { what: format!("shape name '{name}' must be non-empty [A-Za-z0-9._-]") })
        }
    }

    /// Whether a shape called `name` could be added: a valid name
    /// ([`Collection::check_name`]) and not yet a member. Callers check it
    /// before the expensive part (spectrum, descriptors, module build).
    pub fn check_new_name(&self, name: &str) -> Result<(), LatentError> {
        Self::check_name(name)?;
        if self.members().iter().any(|m| m.name == name) {
            return Err(LatentError::Collection {
                what: format!("a shape named '{name}' is already in the collection (--replace replaces it)"),
            });
        }
        Ok(())
    }

    /// The collection with generation `generation` and, for every member
    /// named in `files`, those further files in place of its files of the
    /// same roles (a whole-collection rewrite; `modlat-collection` commits
    /// it as one snapshot). A name that is not a member is an error.
    pub fn rewritten(&self, generation: u64, files: &[(String, MemberFile)]) -> Result<Self, LatentError> {
        let mut next = self.clone();
        next.manifest.generation = generation;
        for (name, file) in files {
            let member = next.manifest.members.iter_mut().find(|m| &m.name == name).ok_or_else(|| {
                LatentError::Collection { what: format!("no shape named '{name}' in the collection") }
            })?;
            member.files.retain(|f| f.role != file.role);
            member.files.push(file.clone());
        }
        Ok(next)
    }

    /// The member record of a built module stored as `file` (its spec
    /// checked, its name valid; whether the name is new is not checked) and
    /// the `.mlsm` bytes to store there, whose size and checksum it records.
    pub fn member_of(&self, module: &ShapeModule, source: &str, file: &str) -> Result<(Member, Vec<u8>), LatentError> {
        if module.spec() != self.spec() {
            return Err(LatentError::SpecMismatch { left: module.spec().to_string(), right: self.spec().to_string() });
        }
        Self::check_name(module.name())?;
        let bytes = module.to_bytes();
        let member = Member {
            name: module.name().to_string(),
            file: file.to_string(),
            source: source.to_string(),
            n_vertices: module.n_vertices(),
            rank: module.dictionary().rank(),
            cond: module.operator().cond(),
            bytes: bytes.len() as u64,
            checksum: checksum(&bytes),
            files: Vec::new(),
        };
        Ok((member, bytes))
    }

    /// Records a built module (its spec checked, its name unique and
    /// file-safe) in this in-memory manifest and returns the `.mlsm` bytes to
    /// store under [`Member::file`] (`<name>.mlsm`). A collection directory
    /// adds through `modlat-collection`, which also journals the change.
    pub fn add(&mut self, module: &ShapeModule, source: &str) -> Result<(Member, Vec<u8>), LatentError> {
        self.check_new_name(module.name())?;
        let (member, bytes) = self.member_of(module, source, &module_file(module.name()))?;
        self.manifest.members.push(member.clone());
        Ok((member, bytes))
    }

    /// Reads a member's module from its bytes, checking it is that member and of this spec.
    pub fn module_from_bytes(&self, name: &str, bytes: &[u8]) -> Result<ShapeModule, LatentError> {
        let member = self.member(name)?;
        let module = ShapeModule::from_bytes(bytes, Some(self.spec()))?;
        if module.name() != member.name {
            return Err(LatentError::Collection {
                what: format!("{} holds shape '{}', not '{}'", member.file, module.name(), member.name),
            });
        }
        Ok(module)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_append_only_manifest_reads_back_what_was_appended() {
        let mut c = Collection::new("hks:4", &ModuleOptions::default());
        let mut text = c.header_line();
        assert!(Collection::from_lines(&text).unwrap().members().is_empty());
        for (k, name) in ["a", "b", "c"].iter().enumerate() {
            let m = Member { cond: if k == 1 { f64::INFINITY } else { 2.5 }, ..member(name, k) };
            text.push_str(&Collection::member_line(&m));
            c.manifest.members.push(m);
        }
        assert_eq!(text.lines().count(), 4, "one line per member after the header");
        assert_eq!(Collection::from_lines(&text).unwrap(), c);
        // A repeated member and a pretty manifest are refused.
        let twice = text.clone() + &Collection::member_line(&c.members()[0]);
        assert!(Collection::from_lines(&twice).is_err());
        assert!(Collection::from_lines(&c.to_json()).is_err());
        assert!(Collection::from_lines("").is_err());
    }

    fn member(name: &str, k: usize) -> Member {
        Member {
            name: name.into(),
            file: module_file(name),
            source: format!("mesh {k}"),
            n_vertices: 10 + k,
            rank: 3,
            cond: 2.5 + k as f64,
            bytes: 100 + k as u64,
            checksum: checksum(name.as_bytes()),
            files: Vec::new(),
        }
    }

    #[test]
    fn journal_records_round_trip_and_replay_onto_the_snapshot() {
        let mut c = Collection::new("hks:4", &ModuleOptions::default());
        let changes = [
            Change::Add(member("a", 0)),
            Change::Add(member("b", 1)),
            Change::Replace(Member { file: replacement_file("a", 3), ..member("a", 7) }),
            Change::Drop("b".into()),
            Change::Add(member("c", 2)),
        ];
        let mut text = String::new();
        let mut snapshot_at_2 = None;
        for change in changes {
            let r = c.next_record(change);
            let line = r.to_line();
            assert!(line.ends_with('\n') && line.matches('\n').count() == 1, "{line}");
            assert_eq!(Record::from_line(line.trim_end()).unwrap(), r);
            text.push_str(&line);
            assert_eq!(c.apply(&r).unwrap(), None);
            if c.seq() == 2 {
                snapshot_at_2 = Some(c.to_json());
            }
        }
        // Hand-computed state: a replaced (new file), b dropped, c added last.
        let names: Vec<&str> = c.members().iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["a", "c"]);
        assert_eq!(c.member("a").unwrap().file, "a+3.mlsm");
        assert_eq!(c.member("a").unwrap().n_vertices, 17);
        assert_eq!(c.seq(), 5);
        // The empty snapshot plus the whole journal, and the snapshot at seq 2
        // plus the same whole journal (records 1 and 2 skipped), give the same state.
        let journal = Journal::parse(text.as_bytes());
        assert_eq!((journal.records.len(), journal.torn, journal.bad.len()), (5, 0, 0));
        let mut from_empty = Collection::new("hks:4", &ModuleOptions::default());
        assert!(from_empty.replay(&journal.records).unwrap().is_empty());
        assert_eq!(from_empty, c);
        let mut from_2 = Collection::from_json(&snapshot_at_2.unwrap()).unwrap();
        assert_eq!(from_2.seq(), 2);
        from_2.replay(&journal.records).unwrap();
        assert_eq!(from_2, c);
        assert!(c.references("a+3.mlsm") && !c.references("a.mlsm") && !c.references("b.mlsm"));
        // A gap (record 3 lost) is an error naming the missing records.
        let mut gap = Collection::new("hks:4", &ModuleOptions::default());
        let without_3: Vec<Record> = journal.records.iter().filter(|r| r.seq != 3).cloned().collect();
        let err = gap.replay(&without_3).unwrap_err().to_string();
        assert!(err.contains("records 3..3 are missing"), "{err}");
        let mut lenient = Collection::new("hks:4", &ModuleOptions::default());
        assert_eq!(lenient.replay_lenient(&without_3), [Anomaly::Gap { from: 3, to: 3 }]);
        assert_eq!(lenient.seq(), 5);
        // Without the replace, a keeps its first record.
        assert_eq!(lenient.member("a").unwrap().file, "a.mlsm");
    }

    #[test]
    fn a_torn_tail_is_not_committed_and_bad_lines_are_named() {
        let c = Collection::new("s", &ModuleOptions::default());
        let one = c.next_record(Change::Add(member("a", 0))).to_line();
        let mut c2 = c.clone();
        c2.apply(&Record::from_line(one.trim_end()).unwrap()).unwrap();
        let two = c2.next_record(Change::Add(member("b", 1))).to_line();
        for cut in 1..two.len() {
            let bytes = format!("{one}{}", &two[..cut]);
            let j = Journal::parse(bytes.as_bytes());
            // Only the first record is committed; a complete JSON object
            // without its newline is not either.
            assert_eq!((j.records.len(), j.committed, j.torn), (1, one.len(), cut), "cut {cut}");
            assert!(j.bad.is_empty());
        }
        let j = Journal::parse(format!("{one}\n{{\"seq\": 2, \"oops\n{two}").as_bytes());
        assert_eq!(j.records.len(), 2);
        assert_eq!(j.bad.len(), 1);
        assert_eq!(j.bad[0].0, 3, "{:?}", j.bad);
        assert_eq!(Journal::parse(b""), Journal::default());
        assert!(Record::from_line(r#"{"seq":1,"generation":0,"op":"drop"}"#).is_err());
        assert!(Record::from_line(r#"{"seq":1,"generation":0,"op":"move","name":"a"}"#).is_err());
    }

    #[test]
    fn unserialised_writers_show_as_anomalies_not_as_errors() {
        let mut c = Collection::new("s", &ModuleOptions::default());
        let r1 = c.next_record(Change::Add(member("a", 0)));
        c.apply(&r1).unwrap();
        let r2 = c.next_record(Change::Add(member("a", 1)));
        assert_eq!(c.apply(&r2).unwrap(), Some(Anomaly::DuplicateAdd { seq: 2, name: "a".into() }));
        assert_eq!(c.members().len(), 1);
        assert_eq!(c.member("a").unwrap().n_vertices, 11, "the later record wins");
        let r3 = c.next_record(Change::Drop("zz".into()));
        assert_eq!(c.apply(&r3).unwrap(), Some(Anomaly::NotListed { seq: 3, name: "zz".into() }));
        assert_eq!(c.seq(), 3);
    }

    /// The manifest written before the journal existed (v1: no seq, no
    /// generation, no checksums) reads; a newer version is refused by name.
    #[test]
    fn version_1_manifests_read_and_newer_ones_are_refused() {
        let v1 = r#"{
  "format": "modlat-collection",
  "version": 1,
  "spec": "hks:4",
  "options": OPTIONS,
  "members": [
    { "name": "w", "file": "w.mlsm", "source": "w.off", "n_vertices": 12, "rank": 4, "cond": 3.5 }
  ]
}"#
        .replace("OPTIONS", &serde_json::to_string(&ModuleOptions::default()).unwrap());
        let c = Collection::from_json(&v1).unwrap();
        assert_eq!((c.version(), c.seq(), c.generation()), (1, 0, 0));
        let w = c.member("w").unwrap();
        assert_eq!((w.bytes, w.checksum.as_str(), w.files.len()), (0, "", 0));
        // Written back as v2, with the new fields.
        let v2 = c.to_json();
        assert!(v2.contains("\"version\": 2") && v2.contains("\"seq\": 0"), "{v2}");
        assert_eq!(Collection::from_json(&v2).unwrap().members(), c.members());
        let v3 = v1.replace("\"version\": 1", "\"version\": 3");
        let err = Collection::from_json(&v3).unwrap_err().to_string();
        assert!(err.contains("v3") && err.contains("upgrade modlat"), "{err}");
        assert!(Collection::from_json(&v1.replace("modlat-collection", "other")).is_err());
    }

    /// An infinite cond(E) (a singular E) was written as JSON `null`, and the
    /// manifest then failed to parse ("invalid type: null, expected f64"): one
    /// such member made the whole collection unreadable.
    #[test]
    fn member_with_infinite_cond_round_trips_through_the_manifest() {
        let mut c = Collection::new("spec", &ModuleOptions::default());
        let member = |name: &str, cond: f64| Member { cond, ..member(name, 0) };
        c.manifest.members.push(member("singular", f64::INFINITY));
        c.manifest.members.push(member("fine", 213.602_928_003_559_24));
        c.manifest.members.push(member("tiny", 1.0 + f64::EPSILON));
        let text = c.to_json();
        assert!(text.contains("\"cond\": \"inf\"") && !text.contains("\"cond\": null"), "{text}");
        let back = Collection::from_json(&text).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.member("singular").unwrap().cond, f64::INFINITY);
        // Finite values stay JSON numbers, bit for bit.
        assert_eq!(back.member("fine").unwrap().cond.to_bits(), 213.602_928_003_559_24f64.to_bits());
        // A NaN reads back as NaN; a manifest written with `null` opens (as infinity).
        c.manifest.members[0].cond = f64::NAN;
        assert!(Collection::from_json(&c.to_json()).unwrap().members()[0].cond.is_nan());
        let legacy = text.replacen("\"inf\"", "null", 1);
        assert_eq!(Collection::from_json(&legacy).unwrap().member("singular").unwrap().cond, f64::INFINITY);
        assert!(Collection::from_json(&text.replacen("\"inf\"", "\"big\"", 1)).is_err());
    }
}
