//! Collection directories that many writers share: the one implementation of
//! the on-disk collection behind `modlat collection`, the Python
//! `modlat.Collection` and the Dask build.
//!
//! A directory holds `collection.json` (the snapshot: spec, options,
//! generation, `seq`, members), `collection.journal` (JSON Lines, one
//! [`modlat_latent::Record`] per change since the snapshot), `collection.lock`
//! (an empty file whose advisory lock serialises writers) and one `.mlsm` per
//! member. [`CollectionDir::add`]:
//!
//! 1. writes the module into a temporary file `.<name>.mlsm.<pid>-<nonce>-<n>.tmp`
//!    that holds its own lock while its writer lives, and syncs it — no
//!    directory lock yet, so the builds and writes of many writers overlap;
//! 2. takes the directory's exclusive lock (waiting for the writer before),
//!    re-reads snapshot and journal, refuses a name another writer added
//!    meanwhile (or replaces it when asked);
//! 3. renames the module file into place (`<name>.mlsm`, or `<name>+<seq>.mlsm`
//!    when replacing a member whose file has that name) and syncs the directory;
//! 4. appends the record (one `write` of one line, then `fsync`): from here on
//!    the add is committed and only now reported;
//! 5. removes the replaced file, and every so often folds the journal into a
//!    new snapshot (written aside, renamed) before emptying the journal.
//!
//! A writer killed anywhere leaves a directory that opens: before 3 an
//! unlocked temporary file; between 3 and 4 an unrecorded module file; inside
//! 4 a torn last line, which readers ignore and the next writer cuts off
//! under the lock; inside 5 a journal whose records the snapshot already
//! holds, which replay skips by `seq`. The kernel releases the lock of a dead
//! process, so no stale lock blocks the next writer. [`CollectionDir::check`]
//! names what is left ([`Kind`]); [`CollectionDir::repair`] adopts unrecorded
//! modules of the collection's spec, drops entries whose module is gone and
//! removes the files of dead writers. Readers take the shared lock, so they
//! never see a commit half-way. Network file systems: docs/hardening.md.
//!
//! Room to grow: a member may list further files ([`modlat_latent::Member::files`],
//! each with size and checksum), written completely before its record like
//! the module file, verified by `check`, removed with the member they belong
//! to when it is replaced; an add writes only its own member's files, never
//! another's. A rewrite of every member at once (a joint re-solve) writes the
//! new files under names of the next generation, then commits them all with
//! one renamed snapshot whose `generation` is one higher, empties the journal
//! and removes the previous generation's files; every record carries the
//! generation its writer saw, so an add computed against an older generation
//! is recognisable under the lock.
//!
//! Key decision: a lock around a journal append rather than lock-free
//! appends. Appends with `O_APPEND` are atomic on a local disk only; on NFS
//! the client computes the end of the file, and two clients overwrite each
//! other. Under the lock an append is a plain positioned write, the name
//! check and the rename are race-free, and the critical section is a rename
//! and one synced line (milliseconds), while the module build stays outside it.

mod check;
mod dir;
mod error;
mod fault;
mod fsx;

pub use check::{Finding, Kind, Report};
pub use dir::{Added, CollectionDir, DEFAULT_COMPACT_AFTER, NewFile};
pub use error::CollectionError;
pub use fault::{FaultHook, Step};
pub use fsx::LOCK;
