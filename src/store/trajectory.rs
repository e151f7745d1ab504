//! A trajectory entry: checkpoints of one time integration indexed by step, plus its time series.
//!
//! ```text
//! entries/<key>/zarr.json                     group, whirl.kind = "trajectory"
//! entries/<key>/checkpoints/zarr.json         group, whirl.kind = "checkpoints"
//! entries/<key>/checkpoints/<step:012>/       one checkpoint group per saved step
//! entries/<key>/series/zarr.json              group, whirl.kind = "series"
//! entries/<key>/series/<end:012>/             time-series segments (see [`super::series`])
//! ```
//!
//! The entry root (with its two empty sub-groups) is committed atomically when the trajectory is
//! first created; each checkpoint and each segment is then committed atomically on its own. Every
//! writing operation takes the entry's [`StoreLock`] as proof that the caller holds it.
//!
//! # Saving and resuming
//!
//! [`Trajectory::save`] commits the series rows since the previous save as a segment ending at
//! the step, then the checkpoint. The order matters: a crash between the two leaves a segment
//! without its checkpoint, which the next resume cuts away; the reverse order could leave a
//! checkpoint whose series rows are lost.
//!
//! [`Trajectory::resume`] finds the latest checkpoint at or before the target step that verifies
//! and whose series chain is intact up to it, reports every damaged group met on the way, and,
//! when the run continues from the tip of the trajectory, cuts the checkpoints and series back to
//! that step. A resumed run then appends exactly what an uninterrupted run would have.

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Map;

use super::checkpoint::{
    group_tag, read_checkpoint, read_header, write_group, write_plain_group, Checkpoint,
};
use super::error::{io_err, Damage, Problem, StoreError};
use super::fsio::{
    commit_dir, remove_dir_atomic, subdirs, unique_name, write_file_atomic, Replace,
};
use super::key::Key;
use super::lock::StoreLock;
use super::series::{read_chain, read_segment, segment_dirs, segment_info, TimeSeries};
use super::{parse_step_dir, step_dir_name, EntryKind, EntryReport, Remedy, Repair, Store};

/// A handle on the trajectory entry of one key. Creating the handle does no I/O.
#[derive(Debug, Clone)]
pub struct Trajectory {
    store: Store,
    key: Key,
}

/// The latest verified checkpoint found, and the damage met while looking.
#[derive(Debug, Clone)]
pub struct Latest {
    /// The step and the verified checkpoint, if any qualifies.
    pub found: Option<(u64, Checkpoint)>,
    /// Damaged checkpoints passed over (newest first).
    pub damaged: Vec<Damage>,
}

/// Where a run resumes, as decided by [`Trajectory::resume`].
#[derive(Debug, Clone)]
pub struct Resume {
    /// The step and verified checkpoint to continue from; `None`: start from the initial state.
    pub from: Option<(u64, Checkpoint)>,
    /// The stored series up to `from` (verified); `None` if there is none.
    pub series: Option<TimeSeries>,
    /// Damaged groups (checkpoints or series segments) met, to report to the user.
    pub damaged: Vec<Damage>,
    /// Folders removed by the cut-back.
    pub removed: Vec<PathBuf>,
}

impl Trajectory {
    pub(crate) fn new(store: Store, key: Key) -> Trajectory {
        Trajectory { store, key }
    }

    /// The key.
    pub fn key(&self) -> &Key {
        &self.key
    }

    /// The entry folder, `entries/<key>/`.
    pub fn dir(&self) -> PathBuf {
        self.store.entry_dir(&self.key)
    }

    /// The `checkpoints/` folder.
    pub fn checkpoints_dir(&self) -> PathBuf {
        self.dir().join("checkpoints")
    }

    /// The `series/` folder.
    pub fn series_dir(&self) -> PathBuf {
        self.dir().join("series")
    }

    /// The folder of the checkpoint at `step` (whether or not it exists). Fails for a step beyond
    /// 12 digits.
    pub fn checkpoint_dir(&self, step: u64) -> Result<PathBuf, StoreError> {
        Ok(self.checkpoints_dir().join(step_dir_name(step)?))
    }

    /// Whether the entry root exists (it may hold no checkpoint yet).
    pub fn exists(&self) -> bool {
        self.dir().join("zarr.json").is_file()
    }

    fn check_lock(&self, lock: &StoreLock) -> Result<(), StoreError> {
        if lock.key() != &self.key {
            return Err(StoreError::BadInput(format!(
                "the lock given is for entry {}, not {}",
                lock.key().short(),
                self.key.short()
            )));
        }
        lock.check_ours()
    }

    /// Creates the entry root (atomically) if it does not exist, and repairs it if it does: a
    /// missing or damaged `zarr.json` of the entry, of `checkpoints/` or of `series/` is
    /// rewritten, a missing `checkpoints/` or `series/` folder recreated (each atomically). Fails
    /// if the entry holds something other than a trajectory.
    pub fn create(&self, lock: &StoreLock) -> Result<(), StoreError> {
        self.check_lock(lock)?;
        let tmp = self.store.tmp_dir();
        match read_header(&self.dir()) {
            Ok(h) if h.kind == "trajectory" => {}
            Ok(h) => {
                return Err(StoreError::BadInput(format!(
                    "entry {} holds a {}, not a trajectory",
                    self.dir().display(),
                    h.kind
                )))
            }
            Err(StoreError::NotFound { .. }) => {
                commit_dir(&tmp, &self.dir(), Replace::Keep, |t| {
                    write_plain_group(t, plain_group("trajectory"))?;
                    write_plain_group(&t.join("checkpoints"), plain_group("checkpoints"))?;
                    write_plain_group(&t.join("series"), plain_group("series"))
                })?;
            }
            Err(StoreError::Corrupt(_)) => rewrite_metadata(&tmp, &self.dir(), "trajectory")?,
            Err(e) => return Err(e),
        }
        for sub in ["checkpoints", "series"] {
            let dir = self.dir().join(sub);
            match read_header(&dir) {
                Ok(h) if h.kind == sub => {}
                Err(StoreError::NotFound { .. }) => {
                    commit_dir(&tmp, &dir, Replace::Keep, |t| {
                        write_plain_group(t, plain_group(sub))
                    })?;
                }
                Ok(_) | Err(StoreError::Corrupt(_)) => rewrite_metadata(&tmp, &dir, sub)?,
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// The steps of the checkpoint folders present, ascending. Not verified: a listed step may be
    /// damaged (use [`Trajectory::load`] or [`Trajectory::latest_verified`]).
    pub fn steps(&self) -> Result<Vec<u64>, StoreError> {
        let mut steps: Vec<u64> = subdirs(&self.checkpoints_dir())?
            .into_iter()
            .filter_map(|(name, _)| parse_step_dir(&name))
            .collect();
        steps.sort_unstable();
        Ok(steps)
    }

    /// Loads and verifies the checkpoint at `step`: [`StoreError::NotFound`] if there is none,
    /// [`StoreError::Corrupt`] if it is damaged.
    pub fn load(&self, step: u64) -> Result<Checkpoint, StoreError> {
        let dir = self.checkpoint_dir(step)?;
        read_checkpoint(&dir).map_err(|e| match e {
            StoreError::NotFound { path, .. } => StoreError::NotFound {
                what: format!("checkpoint at step {step}"),
                path,
            },
            e => e,
        })
    }

    /// The latest checkpoint at or before `step` that verifies; damaged ones are passed over and
    /// listed. Loads (and so verifies) checkpoints newest first until one passes.
    pub fn latest_verified(&self, step: u64) -> Result<Latest, StoreError> {
        let mut damaged = Vec::new();
        for s in self.steps()?.into_iter().rev().filter(|&s| s <= step) {
            match self.load(s) {
                Ok(cp) => {
                    return Ok(Latest {
                        found: Some((s, cp)),
                        damaged,
                    })
                }
                Err(StoreError::Corrupt(d)) => damaged.push(*d),
                Err(StoreError::NotFound { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(Latest {
            found: None,
            damaged,
        })
    }

    /// Saves the checkpoint at `step` together with the series rows since the previous save.
    ///
    /// `rows` are the rows recorded since the last save (all with step <= `step`); rows at or
    /// before the stored series' end are dropped, since a replayed stretch reproduces them bit for
    /// bit. The rows are committed as a segment ending at `step` (also when there are none, to
    /// mark that the series is complete up to `step`), then the checkpoint is committed, replacing
    /// any checkpoint at the same step. The columns must be those of the stored series.
    pub fn save(
        &self,
        lock: &StoreLock,
        step: u64,
        cp: &Checkpoint,
        rows: &TimeSeries,
    ) -> Result<(), StoreError> {
        let cdir = self.checkpoint_dir(step)?;
        if let Some(last) = rows.last_step() {
            if last > step {
                return Err(StoreError::BadInput(format!(
                    "time-series rows reach step {last}, beyond the checkpoint's step {step}"
                )));
            }
        }
        self.create(lock)?;
        let chain = read_chain(&self.series_dir(), None, false)?;
        if let Some(d) = chain.damage {
            return Err(StoreError::corrupt(d));
        }
        if let Some(stored) = &chain.series {
            if stored.names() != rows.names() {
                return Err(StoreError::BadInput(format!(
                    "time-series columns {:?} differ from the stored series' {:?}",
                    rows.names(),
                    stored.names()
                )));
            }
        }
        if chain.good_end < Some(step) {
            let seg = rows
                .rows_after(chain.good_end)
                .to_segment(chain.good_end, step);
            let sdir = self.series_dir().join(step_dir_name(step)?);
            commit_dir(&self.store.tmp_dir(), &sdir, Replace::Replace, |t| {
                write_group(t, &seg, "series-segment")
            })?;
        }
        self.store.write_checkpoint(&cdir, cp)?;
        Ok(())
    }

    /// The stored series, verified, with rows up to `up_to` (all if `None`). Empty (no columns)
    /// if nothing is stored. Fails with [`StoreError::Corrupt`] if a segment needed is damaged or
    /// missing.
    pub fn series(&self, up_to: Option<u64>) -> Result<TimeSeries, StoreError> {
        let chain = read_chain(&self.series_dir(), up_to, true)?;
        if let Some(d) = chain.damage {
            return Err(StoreError::corrupt(d));
        }
        Ok(chain.series.unwrap_or_default())
    }

    /// The last step the stored series covers (from metadata, not verified).
    pub fn series_end(&self) -> Result<Option<u64>, StoreError> {
        let chain = read_chain(&self.series_dir(), None, false)?;
        Ok(chain.good_end)
    }

    /// Removes every checkpoint after `keep_through` and cuts the series back to it (`None`:
    /// removes all checkpoints and the whole series). Each removal is atomic; later items go
    /// first, so an interruption leaves a consistent prefix. Returns the folders removed.
    pub fn truncate_after(
        &self,
        lock: &StoreLock,
        keep_through: Option<u64>,
    ) -> Result<Vec<PathBuf>, StoreError> {
        self.check_lock(lock)?;
        let tmp = self.store.tmp_dir();
        let mut removed = Vec::new();
        for s in self.steps()?.into_iter().rev() {
            if Some(s) > keep_through {
                let dir = self.checkpoint_dir(s)?;
                if remove_dir_atomic(&tmp, &dir)? {
                    removed.push(dir);
                }
            }
        }
        let mut spanning = Vec::new();
        for (end, dir) in segment_dirs(&self.series_dir())?.into_iter().rev() {
            if Some(end) <= keep_through {
                continue;
            }
            match segment_info(&dir) {
                Ok(info) if info.after < keep_through => spanning.push(dir),
                Ok(_) | Err(StoreError::Corrupt(_)) => {
                    if remove_dir_atomic(&tmp, &dir)? {
                        removed.push(dir);
                    }
                }
                Err(e) => return Err(e),
            }
        }
        if let Some(n) = keep_through {
            for dir in spanning {
                if let Ok((info, mut rows)) = read_segment(&dir) {
                    rows.truncate_after(n);
                    let seg = rows.to_segment(info.after, n);
                    let sdir = self.series_dir().join(step_dir_name(n)?);
                    commit_dir(&tmp, &sdir, Replace::Replace, |t| {
                        write_group(t, &seg, "series-segment")
                    })?;
                }
                if remove_dir_atomic(&tmp, &dir)? {
                    removed.push(dir);
                }
            }
        }
        Ok(removed)
    }

    /// Decides where a run aiming at step `target` resumes, and prepares the entry for it.
    ///
    /// Picks the latest checkpoint at or before `target` that verifies and up to which the series
    /// chain is intact and verified. If no usable checkpoint lies beyond `target` (the run
    /// continues from the trajectory's tip), everything after the chosen step is removed with
    /// [`Trajectory::truncate_after`] (damaged checkpoints, series rows past it), so the run's
    /// saves append exactly what an uninterrupted run would. If the trajectory already extends
    /// beyond `target`, nothing is removed. Damaged groups met are listed in [`Resume::damaged`].
    pub fn resume(&self, lock: &StoreLock, target: u64) -> Result<Resume, StoreError> {
        self.check_lock(lock)?;
        let mut out = Resume {
            from: None,
            series: None,
            damaged: Vec::new(),
            removed: Vec::new(),
        };
        if !self.exists() {
            return Ok(out);
        }
        let chain = read_chain(&self.series_dir(), None, true)?;
        out.damaged.extend(chain.damage.clone());
        let steps = self.steps()?;
        let usable = |s: u64| Some(s) <= chain.good_end;
        let mut beyond = false;
        for &s in steps.iter().rev().filter(|&&s| s > target && usable(s)) {
            match self.load(s) {
                Ok(_) => {
                    beyond = true;
                    break;
                }
                Err(StoreError::Corrupt(d)) => out.damaged.push(*d),
                Err(StoreError::NotFound { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        for &s in steps.iter().rev().filter(|&&s| s <= target && usable(s)) {
            match self.load(s) {
                Ok(cp) => {
                    out.from = Some((s, cp));
                    break;
                }
                Err(StoreError::Corrupt(d)) => out.damaged.push(*d),
                Err(StoreError::NotFound { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        let from_step = out.from.as_ref().map(|(s, _)| *s);
        if !beyond {
            out.removed = self.truncate_after(lock, from_step)?;
        }
        out.series = match (from_step, chain.series) {
            (Some(n), Some(mut s)) => {
                s.truncate_after(n);
                Some(s)
            }
            _ => None,
        };
        Ok(out)
    }

    /// Rechecks every group of the entry: the root, every checkpoint, every series segment, and
    /// the chaining of the segments; each damage with what `whirl run` does about it.
    pub fn verify(&self) -> Result<EntryReport, StoreError> {
        self.check(None)
    }

    /// Checks the entry up to step `through` (everything if `None`): its three group metadata
    /// files, every checkpoint at or before `through`, the series chain up to it (and, with
    /// `None`, every segment). Each damaged group comes with its [`Remedy`], which is what
    /// [`Trajectory::create`], [`Trajectory::resume`] and a run to the damaged step do:
    ///
    /// - damaged metadata: [`Remedy::Rewrite`]; a missing `checkpoints/` or `series/` folder:
    ///   [`Remedy::ResumeFrom`] the start (nothing usable is left);
    /// - a broken series chain (a damaged or missing segment, or a series ending before the
    ///   latest checkpoint): [`Remedy::ResumeFrom`] the latest verified checkpoint it reaches;
    ///   damaged checkpoints after that step go with it;
    /// - any other damaged checkpoint: [`Remedy::Recompute`] from the latest verified one before.
    ///
    /// An entry that does not exist gives an empty report.
    pub fn check(&self, through: Option<u64>) -> Result<EntryReport, StoreError> {
        let mut report = EntryReport::new(self.key.clone(), EntryKind::Trajectory);
        let push = |r: &mut EntryReport, damage: Damage, remedy: Remedy| {
            if !r.damaged.iter().any(|x| x.damage.path == damage.path) {
                r.damaged.push(Repair { damage, remedy });
            }
        };
        match read_header(&self.dir()) {
            Ok(h) if h.kind == "trajectory" => report.groups += 1,
            Ok(h) => {
                report.kind = EntryKind::Other(h.kind);
                return Ok(report);
            }
            Err(StoreError::Corrupt(d)) => push(&mut report, *d, Remedy::Rewrite),
            Err(StoreError::NotFound { .. }) => return Ok(report),
            Err(e) => return Err(e),
        }
        for sub in ["checkpoints", "series"] {
            let dir = self.dir().join(sub);
            match read_header(&dir) {
                Ok(h) if h.kind == sub => report.groups += 1,
                Ok(h) => push(
                    &mut report,
                    Damage::group(
                        &dir,
                        Problem::Format(format!("kind `{}`, expected `{sub}`", h.kind)),
                    ),
                    Remedy::Rewrite,
                ),
                Err(StoreError::Corrupt(d)) => push(&mut report, *d, Remedy::Rewrite),
                Err(StoreError::NotFound { .. }) => push(
                    &mut report,
                    Damage::group(&dir, Problem::GroupMetadata("the folder is missing".into())),
                    Remedy::ResumeFrom(None),
                ),
                Err(e) => return Err(e),
            }
        }
        let chain = read_chain(&self.series_dir(), through, true)?;
        // Every checkpoint folder up to `through`, read and verified.
        let mut verified = Vec::new();
        let mut bad = Vec::new();
        let mut last_step = None;
        for (name, dir) in subdirs(&self.checkpoints_dir())? {
            let Some(step) = parse_step_dir(&name) else {
                report.unknown.push(dir);
                continue;
            };
            if through.is_some_and(|t| step > t) {
                continue;
            }
            last_step = last_step.max(Some(step));
            match read_checkpoint(&dir) {
                Ok(cp) => {
                    report.groups += 1;
                    report.arrays += cp.arrays.len();
                    verified.push(step);
                }
                Err(StoreError::Corrupt(d)) => bad.push((step, *d)),
                Err(e) => return Err(e),
            }
        }
        verified.sort_unstable();
        bad.sort_by_key(|(s, _)| *s);
        // Where a run resumes if the series is broken: the latest verified checkpoint it reaches.
        let resume_from = verified
            .iter()
            .rev()
            .copied()
            .find(|&s| Some(s) <= chain.good_end);
        let series_damage = match chain.damage {
            Some(d) => Some(d),
            None if last_step > chain.good_end => Some(Damage::group(
                &self.series_dir(),
                Problem::Series(format!(
                    "the series ends at step {}, before the checkpoint at step {}; its \
                     segments after that step are missing",
                    chain.good_end.map_or("(none)".into(), |e| e.to_string()),
                    last_step.unwrap_or_default()
                )),
            )),
            None => None,
        };
        let broken = series_damage.is_some();
        if let Some(d) = series_damage {
            push(&mut report, d, Remedy::ResumeFrom(resume_from));
        }
        if through.is_none() {
            for (name, dir) in subdirs(&self.series_dir())? {
                if parse_step_dir(&name).is_none() {
                    report.unknown.push(dir);
                    continue;
                }
                match read_segment(&dir) {
                    Ok((_, ts)) => {
                        report.groups += 1;
                        report.arrays += ts.names().len() + 2;
                    }
                    Err(StoreError::Corrupt(d)) => {
                        push(&mut report, *d, Remedy::ResumeFrom(resume_from))
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        for (step, d) in bad {
            let remedy = if broken && Some(step) > resume_from {
                Remedy::ResumeFrom(resume_from)
            } else {
                Remedy::Recompute {
                    step,
                    from: verified.iter().rev().copied().find(|&s| s < step),
                }
            };
            push(&mut report, d, remedy);
        }
        Ok(report)
    }
}

/// Whether the entry folder `dir` holds a trajectory's `checkpoints/` or `series/` folder (so its
/// damaged root metadata is a trajectory's, to rewrite).
pub(crate) fn looks_like_trajectory(dir: &Path) -> bool {
    dir.join("checkpoints").is_dir() || dir.join("series").is_dir()
}

/// The metadata of a group of `kind` with no attributes of its own (a trajectory's root,
/// `checkpoints/`, `series/`).
fn plain_group(kind: &str) -> Map<String, serde_json::Value> {
    let mut m = Map::new();
    m.insert("whirl".into(), group_tag(kind));
    m
}

/// Replaces the `zarr.json` of the existing folder `dir` with that of a plain group of `kind`,
/// atomically (staged in `tmp`), leaving the rest of the folder alone.
fn rewrite_metadata(tmp: &Path, dir: &Path, kind: &str) -> Result<(), StoreError> {
    let staged = tmp.join(unique_name());
    let bytes = write_plain_group(&staged, plain_group(kind)).and_then(|()| {
        let path = staged.join("zarr.json");
        fs::read(&path).map_err(io_err("cannot read", &path))
    });
    let _ = fs::remove_dir_all(&staged);
    write_file_atomic(tmp, &dir.join("zarr.json"), &bytes?)
}

impl EntryReport {
    /// Counts a verified group of `arrays` arrays, or records its damage with `remedy`.
    pub(crate) fn check(
        &mut self,
        read: Result<usize, StoreError>,
        remedy: Remedy,
    ) -> Result<(), StoreError> {
        match read {
            Ok(n) => {
                self.groups += 1;
                self.arrays += n;
                Ok(())
            }
            Err(StoreError::Corrupt(d)) => {
                self.damaged.push(Repair { damage: *d, remedy });
                Ok(())
            }
            Err(e) => Err(e),
        }
    }
}
