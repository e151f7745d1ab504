//! The store's typed errors, and [`Damage`]: a description of one corrupt or torn stored group.
//!
//! Exit-code semantics ([`StoreError::exit_code`]): bad input from the user (an invalid key, an
//! invalid array name, a folder that is not a store, a missing entry the user asked for) and a
//! corrupt store entry reported to the user are `2`; an I/O failure, a zarrs failure or a lock held
//! by someone else is `1`.

use std::fmt;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::lock::{LockInfo, StaleReason};

/// What is wrong with a stored group (a checkpoint, a result or a time-series segment).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// The group's `zarr.json` is missing, unreadable or not a Zarr v3 group.
    GroupMetadata(String),
    /// The group's `whirl` attribute is missing or names a format this build does not know.
    Format(String),
    /// The group has no usable `digests` attribute.
    Digests(String),
    /// An array listed in `digests` has no folder.
    ArrayMissing,
    /// An array folder exists that `digests` does not list.
    ArrayUnlisted,
    /// The array's `zarr.json` is missing or unreadable.
    ArrayMetadata(String),
    /// The array's data type differs from the one recorded with its digest.
    DtypeMismatch {
        /// Recorded in the group's `digests`.
        stored: String,
        /// Found in the array's `zarr.json`.
        found: String,
    },
    /// The array's shape differs from the one recorded with its digest.
    ShapeMismatch {
        /// Recorded in the group's `digests`.
        stored: Vec<u64>,
        /// Found in the array's `zarr.json`.
        found: Vec<u64>,
    },
    /// The array is not stored as the single chunk this format writes.
    Chunking(String),
    /// The array's chunk file is missing (a torn write or a deleted file).
    ChunkMissing,
    /// The chunk file has the wrong length for the array's shape and data type.
    ChunkSize {
        /// Bytes expected: elements times element size plus the 4-byte crc32c.
        expected: u64,
        /// Bytes found.
        found: u64,
    },
    /// The chunk could not be decoded (this includes a crc32c checksum failure).
    ChunkUnreadable(String),
    /// The decoded bytes do not hash to the recorded blake3 digest.
    DigestMismatch {
        /// Recorded in the group's `digests`.
        stored: String,
        /// Computed from the bytes read.
        computed: String,
    },
    /// A time-series segment is inconsistent with its neighbours.
    Series(String),
    /// The group's attribute values do not hash to `whirl.attributes_blake3`: an attribute was
    /// edited or damaged (or the digest is missing).
    AttributesMismatch {
        /// Recorded in `whirl.attributes_blake3` (`None`: absent).
        stored: Option<String>,
        /// Computed from the attributes read.
        computed: String,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::GroupMetadata(m) => write!(f, "group metadata (zarr.json) unusable: {m}"),
            Problem::Format(m) => write!(f, "not a whirl group of a known format: {m}"),
            Problem::Digests(m) => write!(f, "digests attribute unusable: {m}"),
            Problem::ArrayMissing => write!(f, "listed in the digests but its folder is missing"),
            Problem::ArrayUnlisted => write!(f, "present but not listed in the group's digests"),
            Problem::ArrayMetadata(m) => write!(f, "array metadata (zarr.json) unusable: {m}"),
            Problem::DtypeMismatch { stored, found } => {
                write!(f, "data type {found} differs from the recorded {stored}")
            }
            Problem::ShapeMismatch { stored, found } => {
                write!(f, "shape {found:?} differs from the recorded {stored:?}")
            }
            Problem::Chunking(m) => write!(f, "unexpected chunking: {m}"),
            Problem::ChunkMissing => write!(f, "chunk file missing (torn write or deleted file)"),
            Problem::ChunkSize { expected, found } => {
                write!(f, "chunk file has {found} bytes, expected {expected}")
            }
            Problem::ChunkUnreadable(m) => {
                write!(
                    f,
                    "chunk cannot be decoded ({m}); its bytes on disk are damaged"
                )
            }
            Problem::DigestMismatch { stored, computed } => write!(
                f,
                "digest mismatch (stored {}..., computed {}...)",
                short(stored),
                short(computed)
            ),
            Problem::Series(m) => write!(f, "time series inconsistent: {m}"),
            Problem::AttributesMismatch { stored, computed } => write!(
                f,
                "attribute values differ from their digest (stored {}, computed {}...): an \
                 attribute in zarr.json was edited or damaged",
                stored
                    .as_deref()
                    .map_or("none".to_string(), |s| format!("{}...", short(s))),
                short(computed)
            ),
        }
    }
}

fn short(hex: &str) -> &str {
    hex.get(..12).unwrap_or(hex)
}

/// One damaged stored group: where it is, which array (if one is to blame) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The group's folder.
    pub path: PathBuf,
    /// The array to blame, when the problem is in one array.
    pub array: Option<String>,
    /// What is wrong.
    pub problem: Problem,
}

impl Damage {
    /// Damage of the group at `path` as a whole.
    pub fn group(path: &Path, problem: Problem) -> Self {
        Damage {
            path: path.to_path_buf(),
            array: None,
            problem,
        }
    }

    /// Damage of array `array` of the group at `path`.
    pub fn array(path: &Path, array: &str, problem: Problem) -> Self {
        Damage {
            path: path.to_path_buf(),
            array: Some(array.to_string()),
            problem,
        }
    }
}

impl Damage {
    /// What the damaged group is, from its place in the layout: "checkpoint",
    /// "time-series segment", "entry" or "group".
    pub fn what(&self) -> &'static str {
        let parent = self
            .path
            .parent()
            .and_then(Path::file_name)
            .and_then(|n| n.to_str());
        match parent {
            Some("checkpoints") => "checkpoint",
            Some("series") => "time-series segment",
            Some("entries") => "entry",
            _ => "group",
        }
    }
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (what, path) = (self.what(), self.path.display());
        match &self.array {
            Some(a) => write!(f, "{what} {path}: array `{a}` {}", self.problem),
            None => write!(f, "{what} {path}: {}", self.problem),
        }
    }
}

/// Errors of the store and of checkpoint reading and writing.
#[derive(Debug, Error)]
pub enum StoreError {
    /// A file-system operation failed.
    #[error("{action} {}: {source}", path.display())]
    Io {
        /// What was being done, e.g. "cannot create folder".
        action: String,
        /// The path it was done to.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A stored group is corrupt or torn. It is never loaded; callers treat it as missing.
    #[error(
        "{0}; it is ignored and counts as missing (recomputed where needed); run \
         `whirl verify` to list every damaged entry"
    )]
    Corrupt(Box<Damage>),
    /// Something asked for is not in the store.
    #[error("{what} not found at {}", path.display())]
    NotFound {
        /// What was asked for, e.g. "checkpoint at step 1000".
        what: String,
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The folder given as the store is not a whirl store.
    #[error("{} is not a whirl store: {reason}", path.display())]
    NotAStore {
        /// The folder.
        path: PathBuf,
        /// Why, and what to do.
        reason: String,
    },
    /// Invalid input to the store: a bad array name, mismatched shape, bad key text.
    #[error("{0}")]
    BadInput(String),
    /// zarrs failed to write or open something.
    #[error("zarr error at {}: {message}", path.display())]
    Zarr {
        /// The group or array folder.
        path: PathBuf,
        /// zarrs' message.
        message: String,
    },
    /// A key struct could not be serialised.
    #[error("cannot encode a key: {0}")]
    KeyEncoding(String),
    /// Another live process holds the lock.
    #[error(
        "{} is locked by pid {} on host {} (heartbeat {}s ago); wait for it to finish (`whirl run --share` computes the other stages meanwhile)",
        path.display(), holder.pid, holder.host, holder.heartbeat_age_secs()
    )]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// Who holds it.
        holder: Box<LockInfo>,
    },
    /// The lock is held by a process that looks dead; it is not broken unless asked.
    #[error(
        "{} has a stale lock from pid {} on host {} ({reason}); break it explicitly \
         (e.g. `whirl run --break-stale-locks`) if that process is really gone",
        path.display(), holder.pid, holder.host
    )]
    StaleLock {
        /// The lock file.
        path: PathBuf,
        /// The recorded holder.
        holder: Box<LockInfo>,
        /// Why it is judged stale.
        reason: StaleReason,
    },
    /// Our lock was broken or replaced by someone else while we held it.
    #[error("lost the lock {}: {reason}; stop writing to this entry", path.display())]
    LockLost {
        /// The lock file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
}

impl StoreError {
    /// The process exit code: 2 for bad input or a corrupt entry reported to the user, 1 for a
    /// failure (I/O, zarrs, locks).
    pub fn exit_code(&self) -> i32 {
        match self {
            StoreError::Corrupt(_)
            | StoreError::NotFound { .. }
            | StoreError::NotAStore { .. }
            | StoreError::BadInput(_) => 2,
            StoreError::Io { .. }
            | StoreError::Zarr { .. }
            | StoreError::KeyEncoding(_)
            | StoreError::Locked { .. }
            | StoreError::StaleLock { .. }
            | StoreError::LockLost { .. } => 1,
        }
    }

    /// The damage, when this error is [`StoreError::Corrupt`].
    pub fn damage(&self) -> Option<&Damage> {
        match self {
            StoreError::Corrupt(d) => Some(d),
            _ => None,
        }
    }

    pub(crate) fn corrupt(damage: Damage) -> Self {
        StoreError::Corrupt(Box::new(damage))
    }

    pub(crate) fn zarr(path: &Path, e: impl fmt::Display) -> Self {
        StoreError::Zarr {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

/// Builds a closure mapping an `io::Error` to [`StoreError::Io`] with an action and a path.
pub(crate) fn io_err<'a>(
    action: &'a str,
    path: &'a Path,
) -> impl FnOnce(std::io::Error) -> StoreError + 'a {
    move |source| StoreError::Io {
        action: action.to_string(),
        path: path.to_path_buf(),
        source,
    }
}
