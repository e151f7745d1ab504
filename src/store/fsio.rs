//! File-system helpers: fsync of files and folders, unique temporary names, the atomic
//! folder commit, and removal by rename-then-delete.
//!
//! The commit protocol ([`commit_dir`]): everything is written into a fresh folder under the
//! store's `tmp/`, every file and folder in it is fsynced, the folder is renamed to its final
//! place, and the parent folders are fsynced. `rename(2)` within one file system is atomic, so at
//! any crash the final path holds either nothing (or the previous version) or the complete new
//! folder; a crash leaves at most a folder in `tmp/`, which readers never look at and `gc`
//! removes.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::error::{io_err, StoreError};
use super::host::{hostname, pid_alive};

/// What [`commit_dir`] does when the final folder already exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// Keep the existing folder and discard the new one.
    Keep,
    /// Replace the existing folder with the new one. There is a moment where the final path
    /// holds nothing (the old folder has been moved to `tmp/`), never a half-written folder.
    Replace,
}

/// What [`commit_dir`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Committed {
    /// The final folder did not exist and now holds the new content.
    Created,
    /// The final folder existed and was replaced.
    Replaced,
    /// The final folder existed and was kept ([`Replace::Keep`]); the new content was discarded.
    Kept,
}

/// fsyncs one file.
pub fn fsync_file(path: &Path) -> Result<(), StoreError> {
    File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io_err("cannot fsync file", path))
}

/// fsyncs a folder (its entries). A no-op on platforms that cannot open folders.
pub fn fsync_dir(path: &Path) -> Result<(), StoreError> {
    #[cfg(unix)]
    {
        File::open(path)
            .and_then(|f| f.sync_all())
            .map_err(io_err("cannot fsync folder", path))
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Ok(())
    }
}

/// fsyncs every file and folder under `dir`, and `dir` itself, children before parents.
pub fn fsync_tree(dir: &Path) -> Result<(), StoreError> {
    for entry in fs::read_dir(dir).map_err(io_err("cannot list folder", dir))? {
        let entry = entry.map_err(io_err("cannot list folder", dir))?;
        let path = entry.path();
        let ft = entry.file_type().map_err(io_err("cannot stat", &path))?;
        if ft.is_dir() {
            fsync_tree(&path)?;
        } else if ft.is_file() {
            fsync_file(&path)?;
        }
    }
    fsync_dir(dir)
}

/// Creates `dir` and any missing ancestors, fsyncing the parent of each folder created, so the
/// new folders survive a crash.
pub fn create_dir_all_synced(dir: &Path) -> Result<(), StoreError> {
    if dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent() {
        if !parent.as_os_str().is_empty() {
            create_dir_all_synced(parent)?;
        }
    }
    match fs::create_dir(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists && dir.is_dir() => return Ok(()),
        Err(e) => return Err(io_err("cannot create folder", dir)(e)),
    }
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => fsync_dir(p),
        _ => Ok(()),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in `tmp_dir` (same file system) is
/// written and fsynced, then renamed over `path`, then `path`'s folder is fsynced.
pub fn write_file_atomic(tmp_dir: &Path, path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    let parent = path.parent().unwrap_or(Path::new("."));
    create_dir_all_synced(tmp_dir)?;
    let tmp = tmp_dir.join(unique_name());
    let result = (|| {
        let mut f = File::create(&tmp).map_err(io_err("cannot create file", &tmp))?;
        f.write_all(bytes)
            .map_err(io_err("cannot write file", &tmp))?;
        f.sync_all().map_err(io_err("cannot fsync file", &tmp))?;
        fs::rename(&tmp, path).map_err(io_err("cannot rename into place", path))?;
        fsync_dir(parent)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A name unique to this process and moment: `<pid>.<unix nanos>.<counter>.<host>`.
/// [`parse_owner`] reads the pid and host back, so `gc` can tell a live writer's folder from a
/// dead one's.
pub fn unique_name() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!(
        "{}.{nanos}.{n}.{}",
        std::process::id(),
        sanitize(&hostname())
    )
}

/// Hostname characters safe in a file name.
fn sanitize(host: &str) -> String {
    host.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The pid and host encoded in a name made by [`unique_name`], if it parses.
pub fn parse_owner(name: &str) -> Option<(u32, String)> {
    let mut parts = name.splitn(4, '.');
    let pid = parts.next()?.parse().ok()?;
    let _nanos: u128 = parts.next()?.parse().ok()?;
    let _n: u64 = parts.next()?.parse().ok()?;
    let host = parts.next()?.to_string();
    Some((pid, host))
}

/// Whether a temporary folder or file named by [`unique_name`] is abandoned: its writer is a dead
/// process on this host, or it is older than `stale_after` (other hosts, unparsable names).
pub fn is_abandoned(path: &Path, stale_after: Duration) -> bool {
    if let Some(pid) = local_writer(path) {
        return !pid_alive(pid);
    }
    let age = fs::symlink_metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| SystemTime::now().duration_since(t).ok())
        .unwrap_or_default();
    age > stale_after
}

/// Whether `path` (named by [`unique_name`]) was written by a process of this host that is gone:
/// a leftover no live writer can be using.
pub fn written_by_dead_process(path: &Path) -> bool {
    local_writer(path).is_some_and(|pid| !pid_alive(pid))
}

/// The pid of the writer of `path` (named by [`unique_name`]), if it ran on this host.
fn local_writer(path: &Path) -> Option<u32> {
    let name = path.file_name()?.to_str()?;
    let (pid, host) = parse_owner(name)?;
    (host == sanitize(&hostname())).then_some(pid)
}

/// Removes the file or folder `path`; `Ok(false)` if it was already gone.
pub fn remove_path(path: &Path) -> Result<bool, StoreError> {
    let removed = if path.is_dir() {
        fs::remove_dir_all(path)
    } else {
        fs::remove_file(path)
    };
    match removed {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(io_err("cannot remove", path)(e)),
    }
}

/// Commits a folder atomically to `final_dir`.
///
/// `fill` is called with a fresh empty folder under `tmp_root` (which must be on the same file
/// system as `final_dir`: the store's `tmp/`). If `fill` fails, the temporary folder is removed and
/// the error returned; `final_dir` is untouched. Otherwise every file and folder written is
/// fsynced, missing parents of `final_dir` are created (and fsynced), and the folder is renamed
/// into place; then the parents are fsynced.
///
/// Guarantee: at no moment does `final_dir` hold a partially written folder. If it already exists,
/// `replace` decides: [`Replace::Keep`] keeps it and discards the new folder, [`Replace::Replace`]
/// moves the old one into `tmp_root` (then deletes it) and renames the new one in.
pub fn commit_dir<F>(
    tmp_root: &Path,
    final_dir: &Path,
    replace: Replace,
    fill: F,
) -> Result<Committed, StoreError>
where
    F: FnOnce(&Path) -> Result<(), StoreError>,
{
    create_dir_all_synced(tmp_root)?;
    let tmp = tmp_root.join(unique_name());
    fs::create_dir(&tmp).map_err(io_err("cannot create temporary folder", &tmp))?;
    let staged = fill(&tmp).and_then(|()| fsync_tree(&tmp));
    if let Err(e) = staged {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let parent = final_dir.parent().unwrap_or(Path::new("."));
    if let Err(e) = create_dir_all_synced(parent) {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    match fs::rename(&tmp, final_dir) {
        Ok(()) => {
            fsync_dir(parent)?;
            fsync_dir(tmp_root)?;
            Ok(Committed::Created)
        }
        Err(e) if final_dir.exists() => {
            let _ = e;
            match replace {
                Replace::Keep => {
                    let _ = fs::remove_dir_all(&tmp);
                    Ok(Committed::Kept)
                }
                Replace::Replace => {
                    let trash = tmp_root.join(unique_name());
                    let swap = fs::rename(final_dir, &trash)
                        .map_err(io_err("cannot move aside the old", final_dir))
                        .and_then(|()| {
                            fs::rename(&tmp, final_dir)
                                .map_err(io_err("cannot rename into place", final_dir))
                        });
                    if let Err(e) = swap {
                        // Put the old folder back if it was moved aside.
                        if !final_dir.exists() && trash.exists() {
                            let _ = fs::rename(&trash, final_dir);
                        }
                        let _ = fs::remove_dir_all(&tmp);
                        return Err(e);
                    }
                    fsync_dir(parent)?;
                    fsync_dir(tmp_root)?;
                    let _ = fs::remove_dir_all(&trash);
                    Ok(Committed::Replaced)
                }
            }
        }
        Err(e) => {
            let _ = fs::remove_dir_all(&tmp);
            Err(io_err("cannot rename into place", final_dir)(e))
        }
    }
}

/// Removes a folder so that it disappears atomically: it is renamed into `tmp_root` first, then
/// deleted. A crash leaves at most a folder in `tmp_root`. Returns false if `dir` did not exist.
pub fn remove_dir_atomic(tmp_root: &Path, dir: &Path) -> Result<bool, StoreError> {
    if !dir.exists() {
        return Ok(false);
    }
    create_dir_all_synced(tmp_root)?;
    let trash = tmp_root.join(unique_name());
    fs::rename(dir, &trash).map_err(io_err("cannot move aside for removal", dir))?;
    if let Some(parent) = dir.parent() {
        fsync_dir(parent)?;
    }
    fs::remove_dir_all(&trash).map_err(io_err("cannot remove folder", &trash))?;
    Ok(true)
}

/// Total size in bytes of the files under `path` (0 if it does not exist).
pub fn tree_size(path: &Path) -> u64 {
    let Ok(meta) = fs::symlink_metadata(path) else {
        return 0;
    };
    if meta.is_dir() {
        fs::read_dir(path)
            .map(|rd| rd.flatten().map(|e| tree_size(&e.path())).sum())
            .unwrap_or(0)
    } else {
        meta.len()
    }
}

/// The names of the sub-folders of `dir`, sorted; empty if `dir` does not exist.
pub fn subdirs(dir: &Path) -> Result<Vec<(String, PathBuf)>, StoreError> {
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_err("cannot list folder", dir)(e)),
    };
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(io_err("cannot list folder", dir))?;
        let path = entry.path();
        if path.is_dir() {
            out.push((entry.file_name().to_string_lossy().into_owned(), path));
        }
    }
    out.sort();
    Ok(out)
}
