//! Where runs end: a run's last step as far as the store knows and why it ends there, its
//! series up to that step, and the analysis of a run that ended.

use crate::store::{Key, Store, StoreError, TimeSeries};
use crate::workflow::stages::{self, RunAnalysis};
use crate::workflow::study::{Ending, RunEnd};
use crate::Error;

/// Where a run ending by `end` on the trajectory `key` ends, as far as the store knows, and why
/// ([`RunEnd::end_of`] on its stored series): without a series to look at (none yet, or a
/// damaged one, which resuming repairs), [`RunEnd::last_step`].
pub(super) fn run_end(store: &Store, key: &Key, end: &RunEnd) -> Result<(u64, Ending), Error> {
    if !end.ends_at_overwhirling() {
        return Ok((end.steps, Ending::Duration));
    }
    match store.trajectory(key).series(Some(end.last_step())) {
        Ok(series) => Ok(end.end_of(&series)),
        // A damaged series tells nothing; resuming repairs it and meets the end again.
        Err(StoreError::Corrupt(_)) => Ok(end.end_of(&TimeSeries::new(stages::series_names())?)),
        Err(e) => Err(e.into()),
    }
}

/// Where a finished run ending by `end` (trajectory `key`) ends, why, and its stored series up
/// to there, read once: what the stages that read a finished run (analyze, a bisection's
/// probes) need. Fails with [`StoreError::Corrupt`] if the series is damaged.
pub(super) fn ended_series(
    store: &Store,
    key: &Key,
    end: &RunEnd,
) -> Result<(u64, Ending, TimeSeries), Error> {
    let mut series = store.trajectory(key).series(Some(end.last_step()))?;
    let (last, ending) = end.end_of(&series);
    series.truncate_after(last);
    Ok((last, ending, series))
}

/// The analysis of a run that ended as `ending` ([`stages::analyze`]), with why it ended there.
pub(super) fn run_analysis(
    series: &TimeSeries,
    window_s: [f64; 2],
    ending: Ending,
) -> Result<RunAnalysis, Error> {
    Ok(RunAnalysis {
        analysis: stages::analyze(series, window_s)?,
        ending,
        flow_states: None,
        units: None,
    })
}
