//! Entry locks: one lock file per entry, `<store>/locks/<key>.lock`, keeping two processes from
//! writing the same trajectory (or result).
//!
//! # Semantics
//!
//! - **Acquire** writes the holder's [`LockInfo`] (pid, host, a random token, acquisition and
//!   heartbeat times) to a temporary file in `<store>/tmp/`, fsyncs it and hard-links it to the
//!   lock path. `link(2)` fails if the lock path exists, so exactly one process wins, and the lock
//!   file is never seen half-written.
//! - **Held** means the lock file exists and its holder looks alive: on this host, its pid exists
//!   (`kill(pid, 0)`) and its heartbeat is younger than [`LockOptions::stale_after`]; on another
//!   host, its heartbeat is younger than `stale_after`.
//! - **Stale** means the holder looks dead: a pid that does not exist on this host, a heartbeat
//!   older than `stale_after` (a hung process, a reused pid, a crashed node), or an unreadable lock
//!   file. A stale lock is reported ([`StoreError::StaleLock`]) and never broken silently: it is
//!   broken only by [`break_lock`] or by acquiring with [`LockOptions::break_stale`] set.
//! - **Heartbeat**: the holder calls [`StoreLock::heartbeat`] now and then (at least every
//!   `stale_after / 3`, e.g. at every checkpoint or progress report) when it may run longer than
//!   `stale_after`; it rewrites the lock file atomically after checking the token is still ours.
//! - **Release**: [`StoreLock::release`] or drop removes the lock file if it still carries our
//!   token.
//!
//! Breaking a lock renames the lock file aside before checking its token, so two processes that
//! both judge a lock stale cannot both break it and then take it.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use super::error::{io_err, StoreError};
use super::fsio::{fsync_dir, unique_name};
use super::host::{hostname, pid_alive};
use super::key::Key;

/// Who holds a lock. Stored as JSON in the lock file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockInfo {
    /// The holder's process id.
    pub pid: u32,
    /// The holder's host name.
    pub host: String,
    /// A random token naming this acquisition (so a holder never removes someone else's lock).
    pub token: String,
    /// When the lock was acquired, milliseconds since the Unix epoch.
    pub acquired_unix_ms: u64,
    /// The holder's last heartbeat, milliseconds since the Unix epoch.
    pub heartbeat_unix_ms: u64,
    /// The entries the holder's run reads (the outputs its study computed or reused before):
    /// [`super::Store::gc`] leaves them alone while the lock is held. Absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reads: Vec<Key>,
}

impl LockInfo {
    /// A fresh record for this process.
    pub fn for_this_process() -> LockInfo {
        let now = now_ms();
        LockInfo {
            pid: std::process::id(),
            host: hostname(),
            token: unique_name(),
            acquired_unix_ms: now,
            heartbeat_unix_ms: now,
            reads: Vec::new(),
        }
    }

    /// Seconds since the last heartbeat (0 if the heartbeat is in the future).
    pub fn heartbeat_age_secs(&self) -> u64 {
        self.heartbeat_age().as_secs()
    }

    /// Time since the last heartbeat (zero if the heartbeat is in the future).
    pub fn heartbeat_age(&self) -> Duration {
        Duration::from_millis(now_ms().saturating_sub(self.heartbeat_unix_ms))
    }
}

/// Why a lock is judged stale.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StaleReason {
    /// The holder's pid does not exist on this host.
    DeadProcess,
    /// The heartbeat is older than the threshold.
    HeartbeatTooOld {
        /// Time since the heartbeat.
        age: Duration,
        /// The threshold.
        threshold: Duration,
    },
    /// The lock file cannot be read or parsed.
    Unreadable(String),
}

impl std::fmt::Display for StaleReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StaleReason::DeadProcess => write!(f, "that process no longer exists on this host"),
            StaleReason::HeartbeatTooOld { age, threshold } => write!(
                f,
                "its last heartbeat was {}s ago, more than the {}s threshold",
                age.as_secs(),
                threshold.as_secs()
            ),
            StaleReason::Unreadable(m) => write!(f, "the lock file is unreadable: {m}"),
        }
    }
}

/// The state of an entry's lock.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LockStatus {
    /// No lock file.
    Free,
    /// Held by a live holder.
    Held(LockInfo),
    /// Held by a holder that looks dead; breakable with [`break_lock`].
    Stale {
        /// The recorded holder (a placeholder with pid 0 if the file was unreadable).
        holder: LockInfo,
        /// Why it is judged stale.
        reason: StaleReason,
    },
}

/// How to acquire and judge locks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockOptions {
    /// A heartbeat older than this makes a lock stale. Default: 10 minutes.
    pub stale_after: Duration,
    /// Break a stale lock (reporting it in [`StoreLock::broke`]) instead of failing with
    /// [`StoreError::StaleLock`]. Default: false.
    pub break_stale: bool,
}

impl Default for LockOptions {
    fn default() -> Self {
        LockOptions {
            stale_after: Duration::from_secs(600),
            break_stale: false,
        }
    }
}

/// A held lock. Dropping it releases the lock (best effort); [`StoreLock::release`] reports errors.
#[derive(Debug)]
pub struct StoreLock {
    path: PathBuf,
    tmp_dir: PathBuf,
    key: Key,
    info: LockInfo,
    broke: Option<(LockInfo, StaleReason)>,
    released: bool,
}

impl StoreLock {
    /// The entry this lock is for.
    pub fn key(&self) -> &Key {
        &self.key
    }

    /// Our record in the lock file.
    pub fn info(&self) -> &LockInfo {
        &self.info
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The stale lock that was broken to acquire this one, if any (to report to the user).
    pub fn broke(&self) -> Option<&(LockInfo, StaleReason)> {
        self.broke.as_ref()
    }

    /// Refreshes the heartbeat. Fails with [`StoreError::LockLost`] if the lock file no longer
    /// carries our token (someone broke the lock): the caller must stop writing.
    pub fn heartbeat(&mut self) -> Result<(), StoreError> {
        self.check_ours()?;
        let mut info = self.info.clone();
        info.heartbeat_unix_ms = now_ms();
        let bytes = serde_json::to_vec_pretty(&info).unwrap_or_default();
        super::fsio::write_file_atomic(&self.tmp_dir, &self.path, &bytes)?;
        self.info = info;
        Ok(())
    }

    /// Checks that the lock file still carries our token.
    pub fn check_ours(&self) -> Result<(), StoreError> {
        match read_info(&self.path) {
            Ok(Some(found)) if found.token == self.info.token => Ok(()),
            Ok(Some(found)) => Err(StoreError::LockLost {
                path: self.path.clone(),
                reason: format!("it is now held by pid {} on {}", found.pid, found.host),
            }),
            Ok(None) => Err(StoreError::LockLost {
                path: self.path.clone(),
                reason: "the lock file was removed".into(),
            }),
            Err(m) => Err(StoreError::LockLost {
                path: self.path.clone(),
                reason: format!("the lock file is unreadable: {m}"),
            }),
        }
    }

    /// Releases the lock: removes the lock file if it still carries our token.
    pub fn release(mut self) -> Result<(), StoreError> {
        self.released = true;
        self.release_inner()
    }

    fn release_inner(&self) -> Result<(), StoreError> {
        self.check_ours()?;
        fs::remove_file(&self.path).map_err(io_err("cannot remove lock file", &self.path))?;
        if let Some(dir) = self.path.parent() {
            fsync_dir(dir)?;
        }
        Ok(())
    }
}

impl Drop for StoreLock {
    fn drop(&mut self) {
        if !self.released {
            let _ = self.release_inner();
        }
    }
}

/// Acquires the lock at `path` for entry `key`, using `tmp_dir` (same file system) to stage the
/// lock file.
///
/// Errors: [`StoreError::Locked`] if a live holder has it; [`StoreError::StaleLock`] if a dead
/// holder has it and `opts.break_stale` is false. `reads` is recorded in the lock file
/// ([`LockInfo::reads`]).
pub fn acquire(
    path: &Path,
    tmp_dir: &Path,
    key: &Key,
    opts: &LockOptions,
    reads: &[Key],
) -> Result<StoreLock, StoreError> {
    let mut broke = None;
    // A few rounds: a lock may vanish or be broken between our attempts.
    for _ in 0..4 {
        let info = LockInfo {
            reads: reads.to_vec(),
            ..LockInfo::for_this_process()
        };
        if try_link(path, tmp_dir, &info)? {
            return Ok(StoreLock {
                path: path.to_path_buf(),
                tmp_dir: tmp_dir.to_path_buf(),
                key: key.clone(),
                info,
                broke,
                released: false,
            });
        }
        match status(path, opts.stale_after)? {
            LockStatus::Free => continue,
            LockStatus::Held(holder) => {
                return Err(StoreError::Locked {
                    path: path.to_path_buf(),
                    holder: Box::new(holder),
                })
            }
            LockStatus::Stale { holder, reason } => {
                if !opts.break_stale {
                    return Err(StoreError::StaleLock {
                        path: path.to_path_buf(),
                        holder: Box::new(holder),
                        reason,
                    });
                }
                break_lock(path, tmp_dir, &holder)?;
                broke = Some((holder, reason));
            }
        }
    }
    Err(StoreError::Io {
        action: "cannot acquire lock (it keeps changing hands)".into(),
        path: path.to_path_buf(),
        source: io::Error::from(io::ErrorKind::WouldBlock),
    })
}

/// Writes `info` to a staged file and links it to `path`. Ok(false) if `path` exists.
fn try_link(path: &Path, tmp_dir: &Path, info: &LockInfo) -> Result<bool, StoreError> {
    super::fsio::create_dir_all_synced(tmp_dir)?;
    if let Some(dir) = path.parent() {
        super::fsio::create_dir_all_synced(dir)?;
    }
    let staged = tmp_dir.join(unique_name());
    let bytes = serde_json::to_vec_pretty(info).unwrap_or_default();
    let write = (|| -> io::Result<()> {
        let mut f = fs::File::create(&staged)?;
        f.write_all(&bytes)?;
        f.sync_all()
    })();
    if let Err(e) = write {
        let _ = fs::remove_file(&staged);
        return Err(io_err("cannot write lock file", &staged)(e));
    }
    let linked = fs::hard_link(&staged, path);
    let _ = fs::remove_file(&staged);
    match linked {
        Ok(()) => {
            if let Some(dir) = path.parent() {
                fsync_dir(dir)?;
            }
            Ok(true)
        }
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(io_err("cannot create lock file", path)(e)),
    }
}

/// Reads a lock file: Ok(None) if absent, Err(message) if unreadable.
fn read_info(path: &Path) -> Result<Option<LockInfo>, String> {
    match fs::read(path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| e.to_string()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}

/// The status of the lock at `path`, judging staleness with `stale_after`.
pub fn status(path: &Path, stale_after: Duration) -> Result<LockStatus, StoreError> {
    let info = match read_info(path) {
        Ok(None) => return Ok(LockStatus::Free),
        Ok(Some(info)) => info,
        Err(m) => {
            return Ok(LockStatus::Stale {
                holder: LockInfo {
                    pid: 0,
                    host: String::new(),
                    token: String::new(),
                    acquired_unix_ms: 0,
                    heartbeat_unix_ms: 0,
                    reads: Vec::new(),
                },
                reason: StaleReason::Unreadable(m),
            })
        }
    };
    if info.host == hostname() && !pid_alive(info.pid) {
        return Ok(LockStatus::Stale {
            holder: info,
            reason: StaleReason::DeadProcess,
        });
    }
    let age = info.heartbeat_age();
    if age > stale_after {
        return Ok(LockStatus::Stale {
            holder: info,
            reason: StaleReason::HeartbeatTooOld {
                age,
                threshold: stale_after,
            },
        });
    }
    Ok(LockStatus::Held(info))
}

/// Breaks the lock at `path` if it still carries `expected`'s token (as reported by [`status`]).
///
/// Returns true if it was broken, false if the lock had meanwhile vanished or changed hands (then
/// it is left alone). The lock file is renamed aside first, so the check and the removal cannot
/// race with another breaker.
pub fn break_lock(path: &Path, tmp_dir: &Path, expected: &LockInfo) -> Result<bool, StoreError> {
    super::fsio::create_dir_all_synced(tmp_dir)?;
    let aside = tmp_dir.join(unique_name());
    match fs::rename(path, &aside) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io_err("cannot move aside lock file", path)(e)),
    }
    let found = read_info(&aside);
    let same = match &found {
        Ok(Some(info)) => info.token == expected.token,
        // An unreadable lock is broken when the caller saw it unreadable (empty token).
        Err(_) => expected.token.is_empty(),
        Ok(None) => false,
    };
    if same {
        let _ = fs::remove_file(&aside);
        if let Some(dir) = path.parent() {
            fsync_dir(dir)?;
        }
        Ok(true)
    } else {
        // Someone took the lock meanwhile: put it back (fails harmlessly if yet another exists).
        let _ = fs::hard_link(&aside, path);
        let _ = fs::remove_file(&aside);
        Ok(false)
    }
}

/// Milliseconds since the Unix epoch.
fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}
