//! Fault injection: the named points ([`Step`]) of an add and of a
//! compaction at which a [`FaultHook`] can fail the writer (an error, as the
//! operating system would return) or stop it (the CLI pauses there so that a
//! test can kill it). Without a hook nothing is called and every write is one
//! system call as usual.

use std::sync::Arc;

/// A point of a write at which a fault can be injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Step {
    /// The temporary module file exists (and is locked), nothing is written.
    TempCreated,
    /// The module bytes are in the temporary file, synced; the directory is not locked yet.
    TempWritten,
    /// The directory lock is held and the state is read.
    Locked,
    /// The module file is in place under its final name; no record lists it.
    Renamed,
    /// Half of the record's journal line is written.
    RecordTorn,
    /// The record is in the journal, synced: the add is committed.
    Recorded,
    /// Compaction: the new snapshot is in place, the journal not yet emptied.
    SnapshotWritten,
    /// Compaction: the journal is emptied; the lock is still held.
    Compacted,
}

impl Step {
    /// Every step, in the order an add with compaction passes them.
    pub const ALL: [Step; 8] = [
        Step::TempCreated,
        Step::TempWritten,
        Step::Locked,
        Step::Renamed,
        Step::RecordTorn,
        Step::Recorded,
        Step::SnapshotWritten,
        Step::Compacted,
    ];

    /// The step's name (`temp-created`, `temp-written`, …).
    pub fn name(self) -> &'static str {
        match self {
            Step::TempCreated => "temp-created",
            Step::TempWritten => "temp-written",
            Step::Locked => "locked",
            Step::Renamed => "renamed",
            Step::RecordTorn => "record-torn",
            Step::Recorded => "recorded",
            Step::SnapshotWritten => "snapshot-written",
            Step::Compacted => "compacted",
        }
    }

    /// The step of a name given by [`Step::name`].
    pub fn from_name(name: &str) -> Option<Step> {
        Step::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Called at every [`Step`]; an error fails the write there.
pub type FaultHook = Arc<dyn Fn(Step) -> std::io::Result<()> + Send + Sync>;
