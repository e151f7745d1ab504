//! Time series of a trajectory: rows of (step, time, one value per diagnostic), stored as
//! append-only segments.
//!
//! # Storage: append-only segments, each committed atomically
//!
//! A trajectory's `series/` folder holds one Zarr group per segment, `series/<end>/` (`<end>` the
//! last step the segment covers, 12 digits). A segment covers the steps `after < step <= end`,
//! where `after` is the previous segment's `end` (`null` for the first). Its attributes are
//! `{"after": .., "end": .., "columns": [names]}` (plus the usual `whirl` and `digests`), its
//! arrays `step` (uint64), `time` (float64) and one float64 array per column.
//!
//! Why segments: zarrs writes in place, so appending to one array could tear it. A segment is
//! written once, in `tmp/`, and renamed into place, like a checkpoint; appending costs only the new
//! rows, and an old segment is never modified.
//!
//! Reading walks the segments in order of `end` and chains them by `after`:
//! - a segment whose `after` equals the running end is appended;
//! - a segment whose `after` is before the running end overlaps what is already read: it is the
//!   remainder of an interrupted cut-back and is skipped;
//! - a segment whose `after` is beyond the running end means a segment is missing: a gap, reported
//!   as damage.
//!
//! Cutting back to step N (when a run resumes from checkpoint N) removes every segment with
//! `after >= N`, latest first, so that an interrupted cut-back always leaves a chain prefix; a
//! segment with `after < N < end` is split: the rows up to N are committed as segment `<N>`, then
//! the old one is removed (if a crash comes between, the old one is skipped by the overlap rule
//! above). So a resumed run's series equals an uninterrupted run's.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::checkpoint::{check_name, read_group, read_header, ArrayData, Checkpoint};
use super::error::{Damage, Problem, StoreError};
use super::fsio::subdirs;
use super::step_dir_name;

/// Rows of named diagnostics indexed by step and time.
///
/// Equality is bitwise on the values (see [`ArrayData`]).
#[derive(Debug, Clone, Default)]
pub struct TimeSeries {
    names: Vec<String>,
    step: Vec<u64>,
    time: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

impl PartialEq for TimeSeries {
    fn eq(&self, other: &Self) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.names == other.names
            && self.step == other.step
            && bits(&self.time) == bits(&other.time)
            && self.columns.len() == other.columns.len()
            && self
                .columns
                .iter()
                .zip(&other.columns)
                .all(|(a, b)| bits(a) == bits(b))
    }
}

impl TimeSeries {
    /// An empty series with these column names (valid array names, unique, not `step`/`time`).
    pub fn new<S: AsRef<str>>(names: &[S]) -> Result<TimeSeries, StoreError> {
        let names: Vec<String> = names.iter().map(|s| s.as_ref().to_string()).collect();
        for (i, n) in names.iter().enumerate() {
            check_name(n)?;
            if n == "step" || n == "time" {
                return Err(StoreError::BadInput(format!(
                    "time-series column `{n}` is reserved (step and time are always recorded)"
                )));
            }
            if names[..i].contains(n) {
                return Err(StoreError::BadInput(format!(
                    "time-series column `{n}` appears twice"
                )));
            }
        }
        let columns = vec![Vec::new(); names.len()];
        Ok(TimeSeries {
            names,
            step: Vec::new(),
            time: Vec::new(),
            columns,
        })
    }

    /// The column names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.step.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.step.is_empty()
    }

    /// The step of each row.
    pub fn steps(&self) -> &[u64] {
        &self.step
    }

    /// The time of each row.
    pub fn times(&self) -> &[f64] {
        &self.time
    }

    /// The values of column `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.columns[i])
    }

    /// The step of the last row.
    pub fn last_step(&self) -> Option<u64> {
        self.step.last().copied()
    }

    /// Appends a row. Steps must increase strictly; `values` has one value per column.
    pub fn push(&mut self, step: u64, time: f64, values: &[f64]) -> Result<(), StoreError> {
        if values.len() != self.names.len() {
            return Err(StoreError::BadInput(format!(
                "time-series row at step {step} has {} values for {} columns",
                values.len(),
                self.names.len()
            )));
        }
        if let Some(last) = self.last_step() {
            if step <= last {
                return Err(StoreError::BadInput(format!(
                    "time-series row at step {step} does not follow the last row's step {last}"
                )));
            }
        }
        self.step.push(step);
        self.time.push(time);
        for (c, &v) in self.columns.iter_mut().zip(values) {
            c.push(v);
        }
        Ok(())
    }

    /// Appends all rows of `other` (same columns, steps continuing strictly).
    pub fn append(&mut self, other: &TimeSeries) -> Result<(), StoreError> {
        if other.names != self.names {
            return Err(StoreError::BadInput(format!(
                "time-series columns {:?} differ from {:?}",
                other.names, self.names
            )));
        }
        if let (Some(last), Some(&first)) = (self.last_step(), other.step.first()) {
            if first <= last {
                return Err(StoreError::BadInput(format!(
                    "time-series rows from step {first} do not follow step {last}"
                )));
            }
        }
        self.step.extend_from_slice(&other.step);
        self.time.extend_from_slice(&other.time);
        for (c, o) in self.columns.iter_mut().zip(&other.columns) {
            c.extend_from_slice(o);
        }
        Ok(())
    }

    /// Keeps only rows with `step <= last`.
    pub fn truncate_after(&mut self, last: u64) {
        let n = self.step.partition_point(|&s| s <= last);
        self.step.truncate(n);
        self.time.truncate(n);
        for c in &mut self.columns {
            c.truncate(n);
        }
    }

    /// Removes all rows, keeping the columns.
    pub fn clear(&mut self) {
        self.truncate_rows(0);
    }

    fn truncate_rows(&mut self, n: usize) {
        self.step.truncate(n);
        self.time.truncate(n);
        for c in &mut self.columns {
            c.truncate(n);
        }
    }

    /// The rows with `step > after` (all rows if `after` is `None`).
    pub fn rows_after(&self, after: Option<u64>) -> TimeSeries {
        let from = match after {
            None => 0,
            Some(a) => self.step.partition_point(|&s| s <= a),
        };
        TimeSeries {
            names: self.names.clone(),
            step: self.step[from..].to_vec(),
            time: self.time[from..].to_vec(),
            columns: self.columns.iter().map(|c| c[from..].to_vec()).collect(),
        }
    }

    /// The segment checkpoint covering `(after, end]` with these rows.
    pub(crate) fn to_segment(&self, after: Option<u64>, end: u64) -> Checkpoint {
        let mut cp = Checkpoint::new(json!({
            "after": after,
            "end": end,
            "columns": self.names,
        }))
        .with("step", ArrayData::u64_1d(self.step.clone()))
        .with("time", ArrayData::f64_1d(self.time.clone()));
        for (n, c) in self.names.iter().zip(&self.columns) {
            cp = cp.with(n.clone(), ArrayData::f64_1d(c.clone()));
        }
        cp
    }
}

/// A segment's bounds and columns, from its attributes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentInfo {
    /// The segment folder.
    pub dir: PathBuf,
    /// The previous segment's end (`None` for the first).
    pub after: Option<u64>,
    /// The last step covered.
    pub end: u64,
    /// The column names.
    pub columns: Vec<String>,
}

fn parse_bounds(
    dir: &Path,
    attrs: &serde_json::Map<String, Value>,
) -> Result<SegmentInfo, StoreError> {
    let bad = |m: &str| StoreError::corrupt(Damage::group(dir, Problem::Series(m.into())));
    let after = match attrs.get("after") {
        Some(Value::Null) => None,
        Some(v) => Some(v.as_u64().ok_or_else(|| bad("`after` is not a step"))?),
        None => return Err(bad("no `after` attribute")),
    };
    let end = attrs
        .get("end")
        .and_then(Value::as_u64)
        .ok_or_else(|| bad("no `end` attribute"))?;
    let columns: Vec<String> = attrs
        .get("columns")
        .cloned()
        .and_then(|v| serde_json::from_value(v).ok())
        .ok_or_else(|| bad("no `columns` attribute"))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if step_dir_name(end).ok().as_deref() != Some(name.as_str()) {
        return Err(bad(&format!("`end` {end} does not match the folder name")));
    }
    if after.is_some_and(|a| a >= end) {
        return Err(bad("`after` is not before `end`"));
    }
    Ok(SegmentInfo {
        dir: dir.to_path_buf(),
        after,
        end,
        columns,
    })
}

/// The segment folders of `series_dir` (names of 12 digits), sorted by end.
pub(crate) fn segment_dirs(series_dir: &Path) -> Result<Vec<(u64, PathBuf)>, StoreError> {
    Ok(subdirs(series_dir)?
        .into_iter()
        .filter_map(|(name, path)| super::parse_step_dir(&name).map(|s| (s, path)))
        .collect())
}

/// Reads a segment's bounds from its metadata only (no array data).
pub fn segment_info(dir: &Path) -> Result<SegmentInfo, StoreError> {
    let header = read_header(dir)?;
    parse_bounds(dir, &header.attrs)
}

/// Reads and verifies a segment: its bounds and its rows.
pub fn read_segment(dir: &Path) -> Result<(SegmentInfo, TimeSeries), StoreError> {
    let (_, cp) = read_group(dir)?;
    let attrs = cp.attrs.as_object().cloned().unwrap_or_default();
    let info = parse_bounds(dir, &attrs)?;
    let bad = |m: String| StoreError::corrupt(Damage::group(dir, Problem::Series(m)));
    let mut ts = TimeSeries::new(&info.columns).map_err(|e| bad(e.to_string()))?;
    let step = cp
        .array("step")
        .and_then(ArrayData::as_slice::<u64>)
        .ok_or_else(|| bad("no uint64 `step` array".into()))?;
    let time = cp
        .array("time")
        .and_then(ArrayData::as_f64)
        .ok_or_else(|| bad("no float64 `time` array".into()))?;
    let mut cols = Vec::new();
    for n in &info.columns {
        let c = cp
            .array(n)
            .and_then(ArrayData::as_f64)
            .ok_or_else(|| bad(format!("no float64 column `{n}`")))?;
        if c.len() != step.len() {
            return Err(bad(format!("column `{n}` length differs from `step`")));
        }
        cols.push(c);
    }
    if time.len() != step.len() || cp.arrays.len() != info.columns.len() + 2 {
        return Err(bad("arrays do not match the listed columns".into()));
    }
    let mut row = vec![0.0; cols.len()];
    for i in 0..step.len() {
        if step[i] > info.end || info.after.is_some_and(|a| step[i] <= a) {
            return Err(bad(format!(
                "row step {} outside the segment's range",
                step[i]
            )));
        }
        for (r, c) in row.iter_mut().zip(&cols) {
            *r = c[i];
        }
        ts.push(step[i], time[i], &row)
            .map_err(|e| bad(e.to_string()))?;
    }
    Ok((info, ts))
}

/// The result of reading a series chain.
#[derive(Debug, Clone)]
pub struct ChainRead {
    /// The verified rows of the chain's good prefix (rows with step <= `up_to` if given).
    pub series: Option<TimeSeries>,
    /// The end of the verified, gap-free chain prefix (`None`: no segment).
    pub good_end: Option<u64>,
    /// Where the chain broke (a damaged segment or a gap), if it did.
    pub damage: Option<Damage>,
    /// Segments skipped as overlapping leftovers of an interrupted cut-back.
    pub skipped: Vec<PathBuf>,
}

/// Reads (and verifies, if `verify`) the chain of segments in `series_dir`, stopping after the
/// segment that reaches `up_to` (if given) or at the first damage.
pub(crate) fn read_chain(
    series_dir: &Path,
    up_to: Option<u64>,
    verify: bool,
) -> Result<ChainRead, StoreError> {
    let mut out = ChainRead {
        series: None,
        good_end: None,
        damage: None,
        skipped: Vec::new(),
    };
    for (_, dir) in segment_dirs(series_dir)? {
        if let (Some(u), Some(e)) = (up_to, out.good_end) {
            if e >= u {
                break;
            }
        }
        let read = if verify {
            read_segment(&dir).map(|(i, t)| (i, Some(t)))
        } else {
            segment_info(&dir).map(|i| (i, None))
        };
        let (info, rows) = match read {
            Ok(x) => x,
            Err(StoreError::Corrupt(d)) => {
                out.damage = Some(*d);
                break;
            }
            Err(e) => return Err(e),
        };
        if info.after < out.good_end {
            out.skipped.push(dir);
            continue;
        }
        if info.after > out.good_end {
            out.damage = Some(Damage::group(
                &dir,
                Problem::Series(format!(
                    "segment starts after step {} but the previous segment ends at {}; a \
                     segment is missing",
                    info.after.map_or("(start)".into(), |a| a.to_string()),
                    out.good_end.map_or("(start)".into(), |a| a.to_string())
                )),
            ));
            break;
        }
        if let Some(prev) = &out.series {
            if prev.names() != info.columns.as_slice() {
                out.damage = Some(Damage::group(
                    &dir,
                    Problem::Series(format!(
                        "columns {:?} differ from the previous segments' {:?}",
                        info.columns,
                        prev.names()
                    )),
                ));
                break;
            }
        }
        match (&mut out.series, rows) {
            (Some(s), Some(r)) => s.append(&r).map_err(|e| {
                StoreError::corrupt(Damage::group(&dir, Problem::Series(e.to_string())))
            })?,
            (None, Some(r)) => out.series = Some(r),
            (None, None) => out.series = Some(TimeSeries::new(&info.columns)?),
            (Some(_), None) => {}
        }
        out.good_end = Some(info.end);
    }
    if let (Some(u), Some(s)) = (up_to, &mut out.series) {
        s.truncate_after(u);
    }
    Ok(out)
}
