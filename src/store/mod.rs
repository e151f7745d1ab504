//! The store: content-addressed Zarr v3 checkpoints with atomic commits, digests, verification,
//! locks and garbage collection. Generic: it stores named arrays and JSON attributes
//! ([`Checkpoint`]) and knows nothing of the physics.
//!
//! # Layout
//!
//! ```text
//! <store>/                        default ./whirl-store, chosen by the caller
//!   store.json                    {"whirl_store_format": 2}: marks the folder as a store
//!   entries/<key>/                one entry per stage key (64 hex digits, see [`Key`])
//!     a result entry:             the entry folder is one Zarr group (whirl.kind = "result")
//!       zarr.json, <array>/...      committed as a whole by one rename
//!     a trajectory entry:         see [`trajectory`]
//!       zarr.json                   group, whirl.kind = "trajectory"
//!       checkpoints/<step:012>/     one checkpoint group per saved step
//!       series/<end:012>/           time-series segments, see [`series`]
//!   locks/<key>.lock              a lock file per entry being written, see [`lock`]
//!   tmp/                          folders and files being written; leftovers are ignored by
//!                                 readers, removed when the store is next opened for writing
//!                                 (those of dead processes of this host) or by [`Store::gc`]
//!   jobs/<study>/                 Slurm job scripts, logs and the jobs record of `whirl
//!                                 submit` ([`crate::workflow::slurm`]); not entries: verify and gc
//!                                 leave it alone
//! ```
//!
//! Every group (result, checkpoint, segment, and the trajectory's own groups) has the format of
//! [`checkpoint`]: plain Zarr v3, one chunk per array, little-endian bytes plus crc32c, a blake3
//! digest of each array's bytes in the group attributes, and a blake3 digest of all the group's
//! attribute values. Steps are zero-padded to 12 digits so that folder order is step order.
//! Every group also records who wrote it ([`provenance`]: whirl's version and source commit, the
//! host, threads, command line and date), covered by the attribute digest and outside every key.
//!
//! # Guarantees
//!
//! - Atomic commit: every group is written under `tmp/`, fsynced, and renamed into place
//!   ([`fsio::commit_dir`]). A crash at any moment leaves either no group or a complete one.
//! - Verified reads: loading verifies every digest, of the arrays and of the attribute values
//!   (reading a group's attributes alone verifies theirs); a damaged or torn group is reported
//!   ([`StoreError::Corrupt`], [`Lookup::Damaged`], [`Latest::damaged`]) and treated as missing,
//!   never loaded.
//! - Locks: one writer per entry ([`Store::lock`]); stale locks are detected and reported, and
//!   broken only on request.

pub mod checkpoint;
pub mod error;
pub mod fsio;
pub mod host;
pub mod key;
pub mod lock;
pub mod provenance;
pub mod series;
pub mod trajectory;

use std::collections::HashSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;

pub use checkpoint::{
    read_checkpoint, read_group, write_group, ArrayData, ArrayDigest, Checkpoint, DType,
    StoreElement,
};
pub use error::{Damage, Problem, StoreError};
pub use fsio::{Committed, Replace};
pub use key::{canonical_json, canonical_json_value, Key};
pub use lock::{LockInfo, LockOptions, LockStatus, StaleReason, StoreLock};
pub use provenance::{Build, Provenance};
pub use series::TimeSeries;
pub use trajectory::{Latest, Resume, Trajectory};

use error::io_err;

/// The default store folder, relative to the working directory.
pub const DEFAULT_STORE_DIR: &str = "whirl-store";

/// The store format written in `store.json`. 2: every group's attributes are covered by a digest
/// ([`checkpoint`]); a format-1 store is refused with what to do ([`Store::open`]).
pub const STORE_FORMAT: u64 = 2;

/// The largest step a checkpoint folder name (12 digits) can hold.
pub const MAX_STEP: u64 = 999_999_999_999;

/// The folder name of a step: 12 zero-padded digits. Fails beyond [`MAX_STEP`].
pub fn step_dir_name(step: u64) -> Result<String, StoreError> {
    if step > MAX_STEP {
        return Err(StoreError::BadInput(format!(
            "step {step} is beyond the largest storable step {MAX_STEP}"
        )));
    }
    Ok(format!("{step:012}"))
}

/// The step of a folder name of exactly 12 digits.
pub fn parse_step_dir(name: &str) -> Option<u64> {
    if name.len() == 12 && name.bytes().all(|b| b.is_ascii_digit()) {
        name.parse().ok()
    } else {
        None
    }
}

/// The outcome of looking up a stored group that may be missing or damaged.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup<T> {
    /// Present and verified.
    Found(T),
    /// Not present.
    Missing,
    /// Present but damaged: report it, and treat it as missing.
    Damaged(Damage),
}

/// What an entry holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EntryKind {
    /// A single result group.
    Result,
    /// A trajectory of checkpoints and a time series.
    Trajectory,
    /// A group of an unexpected kind.
    Other(String),
    /// The entry's root metadata is unreadable.
    Unknown,
}

/// What `whirl run` does about one damaged group, when it computes a stage that uses the entry
/// (the runner acts on exactly these: [`trajectory::Trajectory::check`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Remedy {
    /// A trajectory's group metadata (`zarr.json` of the entry, `checkpoints/` or `series/`) is
    /// rewritten; nothing is recomputed.
    Rewrite,
    /// The trajectory's series is broken (a damaged or missing segment, or a missing `series/`
    /// or `checkpoints/` folder): the run resumes from its checkpoint at this step (`None`: from
    /// its start); everything after it is removed and recomputed.
    ResumeFrom(Option<u64>),
    /// The checkpoint at `step` is recomputed from the checkpoint at `from` (`None`: from the
    /// start); nothing else changes.
    Recompute {
        /// The damaged checkpoint's step.
        step: u64,
        /// The latest verified checkpoint before it.
        from: Option<u64>,
    },
    /// A result entry is recomputed.
    Result,
}

impl std::fmt::Display for Remedy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Remedy::Rewrite => write!(f, "rewrites this metadata; nothing is recomputed"),
            Remedy::ResumeFrom(Some(s)) => write!(
                f,
                "resumes this run from its checkpoint at step {s} and recomputes everything \
                 after it"
            ),
            Remedy::ResumeFrom(None) => write!(f, "recomputes this run from its start"),
            Remedy::Recompute { step, from } => write!(
                f,
                "recomputes the checkpoint at step {step} from {}",
                from.map_or("the run's start".to_string(), |a| format!(
                    "the checkpoint at step {a}"
                ))
            ),
            Remedy::Result => write!(f, "recomputes this result"),
        }
    }
}

/// A damaged group and what `whirl run` does about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Repair {
    /// What is damaged.
    pub damage: Damage,
    /// What `whirl run` does.
    pub remedy: Remedy,
}

impl std::fmt::Display for Repair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}; `whirl run` {}", self.damage, self.remedy)
    }
}

/// The verification of one entry.
#[derive(Debug, Clone, PartialEq)]
pub struct EntryReport {
    /// The entry's key.
    pub key: Key,
    /// What it holds.
    pub kind: EntryKind,
    /// Groups verified intact.
    pub groups: usize,
    /// Arrays verified intact.
    pub arrays: usize,
    /// Damaged groups, each naming its array and problem, with what `whirl run` does about it.
    pub damaged: Vec<Repair>,
    /// Folders that do not belong to the layout.
    pub unknown: Vec<PathBuf>,
}

impl EntryReport {
    pub(crate) fn new(key: Key, kind: EntryKind) -> EntryReport {
        EntryReport {
            key,
            kind,
            groups: 0,
            arrays: 0,
            damaged: Vec::new(),
            unknown: Vec::new(),
        }
    }
}

/// The result of [`Store::verify`].
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyReport {
    /// One report per entry, in key order.
    pub entries: Vec<EntryReport>,
    /// Things in `entries/` that are not entries.
    pub unknown: Vec<PathBuf>,
    /// Leftovers in `tmp/` (from interrupted writes; removable with gc).
    pub leftovers: Vec<PathBuf>,
    /// Locks present, with their status.
    pub locks: Vec<(Key, LockStatus)>,
}

impl VerifyReport {
    /// Every damaged group of every entry.
    pub fn damaged(&self) -> impl Iterator<Item = &Damage> {
        self.repairs().map(|r| &r.damage)
    }

    /// Every damaged group of every entry, with what `whirl run` does about it.
    pub fn repairs(&self) -> impl Iterator<Item = &Repair> {
        self.entries.iter().flat_map(|e| e.damaged.iter())
    }

    /// True if no group is damaged.
    pub fn is_clean(&self) -> bool {
        self.damaged().next().is_none()
    }
}

/// Options of [`Store::gc_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GcOptions {
    /// A temporary folder of another host (or of unknown origin) older than this is removed;
    /// also the lock staleness threshold. Default: 10 minutes.
    pub stale_after: Duration,
    /// Report what would be removed without removing anything.
    pub dry_run: bool,
}

impl Default for GcOptions {
    fn default() -> Self {
        GcOptions {
            stale_after: LockOptions::default().stale_after,
            dry_run: false,
        }
    }
}

/// What [`Store::gc_with`] removed (or would remove, in a dry run).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GcReport {
    /// Entries removed, with their size in bytes.
    pub removed: Vec<(Key, u64)>,
    /// Entries kept because they are in the keep set.
    pub kept: Vec<Key>,
    /// Entries not in the keep set but left alone because a live process holds their lock, or
    /// holds a lock that says its run reads them ([`LockInfo::reads`]).
    pub in_use: Vec<Key>,
    /// Abandoned temporary folders and files removed.
    pub removed_tmp: Vec<PathBuf>,
    /// Stale lock files removed.
    pub removed_locks: Vec<PathBuf>,
    /// Bytes freed.
    pub bytes_freed: u64,
}

/// A store folder. Cheap to clone; holds only the path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    /// Opens the store at `root`, creating it if the folder does not exist or is empty.
    ///
    /// Fails with [`StoreError::NotAStore`] if `root` is a file, a non-empty folder without
    /// `store.json` (so a mistyped `--store` never turns a project folder into a store that gc
    /// would clean), or a store of an unknown format.
    pub fn open(root: impl AsRef<Path>) -> Result<Store, StoreError> {
        let root = root.as_ref().to_path_buf();
        let store = Store { root: root.clone() };
        let marker = store.root.join("store.json");
        if root.exists() {
            if !root.is_dir() {
                return Err(StoreError::NotAStore {
                    path: root,
                    reason: "it is a file; pick a folder for the store".into(),
                });
            }
            if marker.exists() {
                store.check_marker()?;
            } else {
                // A store being created by another process holds only its own folders until
                // its store.json lands: that is not "non-empty".
                let foreign = fs::read_dir(&root)
                    .map_err(io_err("cannot list folder", &root))?
                    .filter_map(|e| e.ok())
                    .any(|e| !matches!(e.file_name().to_str(), Some("entries" | "tmp" | "locks")));
                if foreign {
                    return Err(StoreError::NotAStore {
                        path: root,
                        reason: "the folder is not empty and has no store.json; pick a new or \
                                 empty folder for the store"
                            .into(),
                    });
                }
            }
        }
        for dir in [store.entries_dir(), store.tmp_dir(), store.locks_dir()] {
            fsio::create_dir_all_synced(&dir)?;
        }
        if !marker.exists() {
            let body = serde_json::json!({ "whirl_store_format": STORE_FORMAT });
            let bytes = serde_json::to_vec_pretty(&body).unwrap_or_default();
            fsio::write_file_atomic(&store.tmp_dir(), &marker, &bytes)?;
        }
        store.remove_dead_leftovers();
        Ok(store)
    }

    /// Removes the leftovers in `tmp/` of writers on this host whose process is gone (a kill -9
    /// mid-write): their names say whose they are ([`fsio::parse_owner`]), so no live writer's
    /// folder is touched. Leftovers of other hosts wait for [`Store::gc`]'s age rule. Best
    /// effort: a leftover that cannot be removed (a read-only store) stays, ignored by readers.
    fn remove_dead_leftovers(&self) {
        for path in list_children(&self.tmp_dir()).unwrap_or_default() {
            if fsio::written_by_dead_process(&path) {
                let _ = fsio::remove_path(&path);
            }
        }
    }

    /// Opens an existing store without creating anything (for read-only commands).
    pub fn open_existing(root: impl AsRef<Path>) -> Result<Store, StoreError> {
        let store = Store {
            root: root.as_ref().to_path_buf(),
        };
        if !store.root.join("store.json").is_file() {
            return Err(StoreError::NotAStore {
                path: store.root.clone(),
                reason: "no store.json; run a study first, or pass the right --store".into(),
            });
        }
        store.check_marker()?;
        Ok(store)
    }

    fn check_marker(&self) -> Result<(), StoreError> {
        let marker = self.root.join("store.json");
        let bytes = fs::read(&marker).map_err(io_err("cannot read", &marker))?;
        let v: Value = serde_json::from_slice(&bytes).map_err(|e| StoreError::NotAStore {
            path: self.root.clone(),
            reason: format!("store.json is unreadable: {e}"),
        })?;
        match v.get("whirl_store_format").and_then(Value::as_u64) {
            Some(STORE_FORMAT) => Ok(()),
            Some(1) => Err(StoreError::NotAStore {
                path: self.root.clone(),
                reason: format!(
                    "store.json declares format 1, written by an older whirl whose digests do not \
                     cover attribute values (analysis results, a checkpoint's scene and time); \
                     this build reads format {STORE_FORMAT} only. Run your studies into a new \
                     store (`whirl --store NEW_DIR run STUDY`), and remove this one when the new \
                     one holds what you need"
                ),
            }),
            other => Err(StoreError::NotAStore {
                path: self.root.clone(),
                reason: format!(
                    "store.json declares format {other:?}; this build reads format {STORE_FORMAT}"
                ),
            }),
        }
    }

    /// The store folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `<store>/entries`.
    pub fn entries_dir(&self) -> PathBuf {
        self.root.join("entries")
    }

    /// `<store>/tmp`.
    pub fn tmp_dir(&self) -> PathBuf {
        self.root.join("tmp")
    }

    /// `<store>/locks`.
    pub fn locks_dir(&self) -> PathBuf {
        self.root.join("locks")
    }

    /// `<store>/jobs`: what `whirl submit` writes ([`crate::workflow::slurm`]).
    pub fn jobs_dir(&self) -> PathBuf {
        self.root.join("jobs")
    }

    /// Writes `bytes` to `path` (a file inside this store, outside `entries/`) atomically,
    /// creating its folder: staged in `tmp/`, fsynced, renamed into place.
    pub fn write_file(&self, path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
        if let Some(parent) = path.parent() {
            fsio::create_dir_all_synced(parent)?;
        }
        fsio::write_file_atomic(&self.tmp_dir(), path, bytes)
    }

    /// `<store>/entries/<key>`.
    pub fn entry_dir(&self, key: &Key) -> PathBuf {
        self.entries_dir().join(key.as_str())
    }

    /// `<store>/locks/<key>.lock`.
    pub fn lock_path(&self, key: &Key) -> PathBuf {
        self.locks_dir().join(format!("{key}.lock"))
    }

    /// The keys of the entries present (folder names that are keys), sorted.
    pub fn keys(&self) -> Result<Vec<Key>, StoreError> {
        Ok(fsio::subdirs(&self.entries_dir())?
            .into_iter()
            .filter_map(|(name, _)| name.parse().ok())
            .collect())
    }

    /// What the entry of `key` holds, from its root metadata: `Ok(None)` if absent,
    /// [`EntryKind::Unknown`] if its metadata is damaged.
    pub fn entry_kind(&self, key: &Key) -> Result<Option<EntryKind>, StoreError> {
        let dir = self.entry_dir(key);
        if !dir.exists() {
            return Ok(None);
        }
        Ok(Some(match checkpoint::read_header(&dir) {
            Ok(h) if h.kind == "result" => EntryKind::Result,
            Ok(h) if h.kind == "trajectory" => EntryKind::Trajectory,
            Ok(h) => EntryKind::Other(h.kind),
            Err(StoreError::Corrupt(_)) => EntryKind::Unknown,
            Err(e) => return Err(e),
        }))
    }

    /// Commits a folder atomically at `final_dir` (inside this store), staged in `tmp/`; see
    /// [`fsio::commit_dir`] for the guarantees.
    pub fn commit_dir<F>(
        &self,
        final_dir: &Path,
        replace: Replace,
        fill: F,
    ) -> Result<Committed, StoreError>
    where
        F: FnOnce(&Path) -> Result<(), StoreError>,
    {
        fsio::commit_dir(&self.tmp_dir(), final_dir, replace, fill)
    }

    /// Writes `cp` atomically as a checkpoint group at `dir_final` (a folder inside this store),
    /// replacing any group there. Guarantee: `dir_final` never holds a partial group; after `Ok`
    /// the group is durable (fsynced).
    pub fn write_checkpoint(&self, dir_final: &Path, cp: &Checkpoint) -> Result<(), StoreError> {
        self.commit_dir(dir_final, Replace::Replace, |t| {
            write_group(t, cp, "checkpoint")
        })
        .map(|_| ())
    }

    /// Writes `cp` atomically as the result entry of `key`, replacing any result (or damaged
    /// entry) there; refuses to replace a trajectory. Returns the entry folder.
    pub fn write_result(&self, key: &Key, cp: &Checkpoint) -> Result<PathBuf, StoreError> {
        let dir = self.entry_dir(key);
        if let Some(EntryKind::Trajectory) = self.entry_kind(key)? {
            return Err(StoreError::BadInput(format!(
                "entry {} holds a trajectory; a result cannot replace it",
                dir.display()
            )));
        }
        self.commit_dir(&dir, Replace::Replace, |t| write_group(t, cp, "result"))?;
        Ok(dir)
    }

    /// Loads and verifies the result entry of `key`.
    pub fn load_result(&self, key: &Key) -> Result<Lookup<Checkpoint>, StoreError> {
        let dir = self.entry_dir(key);
        if let Ok(h) = checkpoint::read_header(&dir) {
            if h.kind != "result" {
                return Err(StoreError::BadInput(format!(
                    "entry {} holds a {}, not a result",
                    dir.display(),
                    h.kind
                )));
            }
        }
        match read_group(&dir) {
            Ok((_, cp)) => Ok(Lookup::Found(cp)),
            Err(StoreError::NotFound { .. }) => Ok(Lookup::Missing),
            Err(StoreError::Corrupt(d)) => Ok(Lookup::Damaged(*d)),
            Err(e) => Err(e),
        }
    }

    /// Who wrote each group of the entry of `key`, by folder: its root and, for a trajectory, its
    /// `checkpoints/` and `series/` groups, every checkpoint and every segment (`None`: a group of
    /// a whirl before provenance). Reads group metadata only, verifying each group's attribute
    /// digest; damaged groups are left out (`whirl verify` names them). Empty if the entry is
    /// absent.
    pub fn provenance(&self, key: &Key) -> Result<Vec<(PathBuf, Option<Provenance>)>, StoreError> {
        let root = self.entry_dir(key);
        let mut dirs = vec![root.clone()];
        if matches!(self.entry_kind(key)?, Some(EntryKind::Trajectory)) {
            for sub in ["checkpoints", "series"] {
                dirs.push(root.join(sub));
                dirs.extend(fsio::subdirs(&root.join(sub))?.into_iter().map(|(_, d)| d));
            }
        }
        let mut out = Vec::new();
        for dir in dirs {
            match checkpoint::read_header(&dir) {
                Ok(h) => out.push((dir, h.provenance)),
                Err(StoreError::Corrupt(_) | StoreError::NotFound { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(out)
    }

    /// A handle on the trajectory entry of `key` (no I/O).
    pub fn trajectory(&self, key: &Key) -> Trajectory {
        Trajectory::new(self.clone(), key.clone())
    }

    /// Acquires the lock of entry `key`; see [`lock`] for the semantics.
    pub fn lock(&self, key: &Key, opts: &LockOptions) -> Result<StoreLock, StoreError> {
        self.lock_reading(key, opts, &[])
    }

    /// Acquires the lock of entry `key` for a writer that also reads the entries `reads`, which
    /// [`Store::gc`] then leaves alone while the lock is held.
    pub fn lock_reading(
        &self,
        key: &Key,
        opts: &LockOptions,
        reads: &[Key],
    ) -> Result<StoreLock, StoreError> {
        lock::acquire(&self.lock_path(key), &self.tmp_dir(), key, opts, reads)
    }

    /// The status of entry `key`'s lock, judging staleness with `stale_after`.
    pub fn lock_status(&self, key: &Key, stale_after: Duration) -> Result<LockStatus, StoreError> {
        lock::status(&self.lock_path(key), stale_after)
    }

    /// Breaks entry `key`'s lock if it is still the one described by `holder` (as reported by
    /// [`Store::lock_status`] or [`StoreError::StaleLock`]). Returns whether it was broken.
    pub fn break_lock(&self, key: &Key, holder: &LockInfo) -> Result<bool, StoreError> {
        lock::break_lock(&self.lock_path(key), &self.tmp_dir(), holder)
    }

    /// Rechecks every digest of every group of every entry; see [`verify_store`].
    pub fn verify(&self) -> Result<VerifyReport, StoreError> {
        let mut report = VerifyReport {
            entries: Vec::new(),
            unknown: Vec::new(),
            leftovers: Vec::new(),
            locks: Vec::new(),
        };
        for (name, dir) in fsio::subdirs(&self.entries_dir())? {
            let Ok(key) = name.parse::<Key>() else {
                report.unknown.push(dir);
                continue;
            };
            report.entries.push(self.verify_entry(&key)?);
        }
        report.leftovers = list_children(&self.tmp_dir())?;
        for path in list_children(&self.locks_dir())? {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if let Some(key) = name.strip_suffix(".lock").and_then(|k| k.parse().ok()) {
                let status = lock::status(&path, LockOptions::default().stale_after)?;
                report.locks.push((key, status));
            } else {
                report.unknown.push(path);
            }
        }
        Ok(report)
    }

    /// Verifies one entry (every group, every digest).
    pub fn verify_entry(&self, key: &Key) -> Result<EntryReport, StoreError> {
        let dir = self.entry_dir(key);
        match checkpoint::read_header(&dir) {
            Ok(h) if h.kind == "trajectory" => self.trajectory(key).verify(),
            Ok(h) => {
                let kind = if h.kind == "result" {
                    EntryKind::Result
                } else {
                    EntryKind::Other(h.kind)
                };
                let mut r = EntryReport::new(key.clone(), kind);
                r.check(
                    read_checkpoint(&dir).map(|cp| cp.arrays.len()),
                    Remedy::Result,
                )?;
                Ok(r)
            }
            // A trajectory whose root metadata is damaged still holds its checkpoints and series.
            Err(StoreError::Corrupt(_)) if trajectory::looks_like_trajectory(&dir) => {
                self.trajectory(key).verify()
            }
            Err(StoreError::Corrupt(d)) => {
                let mut r = EntryReport::new(key.clone(), EntryKind::Unknown);
                r.damaged.push(Repair {
                    damage: *d,
                    remedy: Remedy::Result,
                });
                Ok(r)
            }
            Err(StoreError::NotFound { path, .. }) => Err(StoreError::NotFound {
                what: format!("entry {key}"),
                path,
            }),
            Err(e) => Err(e),
        }
    }

    /// Removes entries not in `keep` and abandoned temporary files, with default options.
    pub fn gc(&self, keep: &HashSet<Key>) -> Result<GcReport, StoreError> {
        self.gc_with(keep, &GcOptions::default())
    }

    /// Removes every entry whose key is not in `keep` (unless a live process holds its lock, or a
    /// lock whose run reads it: such an entry is reported in [`GcReport::in_use`]), stale lock files of absent entries, and
    /// abandoned leftovers in `tmp/` (see [`fsio::is_abandoned`]). Each entry is removed under its
    /// lock, by renaming it into `tmp/` and deleting it, so it disappears atomically.
    pub fn gc_with(&self, keep: &HashSet<Key>, opts: &GcOptions) -> Result<GcReport, StoreError> {
        let mut report = GcReport::default();
        let lock_opts = LockOptions {
            stale_after: opts.stale_after,
            break_stale: true,
        };
        // What live runs read: their locks say.
        let mut read = HashSet::new();
        for path in list_children(&self.locks_dir())? {
            if let LockStatus::Held(info) = lock::status(&path, opts.stale_after)? {
                read.extend(info.reads);
            }
        }
        for key in self.keys()? {
            if keep.contains(&key) {
                report.kept.push(key);
                continue;
            }
            let dir = self.entry_dir(&key);
            let held = matches!(
                self.lock_status(&key, opts.stale_after)?,
                LockStatus::Held(_)
            );
            if held || read.contains(&key) {
                report.in_use.push(key);
                continue;
            }
            let size = fsio::tree_size(&dir);
            if !opts.dry_run {
                let guard = match self.lock(&key, &lock_opts) {
                    Ok(g) => g,
                    Err(StoreError::Locked { .. }) => {
                        report.in_use.push(key);
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                fsio::remove_dir_atomic(&self.tmp_dir(), &dir)?;
                guard.release()?;
            }
            report.bytes_freed += size;
            report.removed.push((key, size));
        }
        for path in list_children(&self.locks_dir())? {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let Some(key) = name
                .strip_suffix(".lock")
                .and_then(|k| k.parse::<Key>().ok())
            else {
                continue;
            };
            if self.entry_dir(&key).exists() {
                continue;
            }
            if let LockStatus::Stale { holder, .. } = lock::status(&path, opts.stale_after)? {
                if opts.dry_run || self.break_lock(&key, &holder)? {
                    report.removed_locks.push(path);
                }
            }
        }
        for path in list_children(&self.tmp_dir())? {
            if fsio::is_abandoned(&path, opts.stale_after) {
                let size = fsio::tree_size(&path);
                if !opts.dry_run && !fsio::remove_path(&path)? {
                    continue;
                }
                report.bytes_freed += size;
                report.removed_tmp.push(path);
            }
        }
        Ok(report)
    }
}

/// The children (files and folders) of `dir`, sorted; empty if it does not exist.
fn list_children(dir: &Path) -> Result<Vec<PathBuf>, StoreError> {
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_err("cannot list folder", dir)(e)),
    };
    let mut out: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    out.sort();
    Ok(out)
}

/// Rechecks every digest of every group of every entry of `store` (a flipped byte in any array is
/// detected and named), and lists leftovers, unknown folders and locks. Never modifies the store.
pub fn verify_store(store: &Store) -> Result<VerifyReport, StoreError> {
    store.verify()
}

/// Removes the entries of `store` not in `keep`, stale locks and abandoned temporary folders
/// (default [`GcOptions`]).
pub fn gc(store: &Store, keep: &HashSet<Key>) -> Result<GcReport, StoreError> {
    store.gc(keep)
}
