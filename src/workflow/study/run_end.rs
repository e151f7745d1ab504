//! Where a run ends: at its duration, at its first overwhirled sample, or, for a run that lasts
//! until it is decided, at the first decision point where its outcome is decided
//! ([`crate::physics::analysis::classify`]) or, for a growth-rate bisection's probe, where its
//! window fixes the sign of the bend's growth rate ([`analysis::window_grows`]), or at its
//! longest duration. The end is a function of the
//! trajectory's stored series, never of how the run was interrupted or resumed, so a run that
//! continues another (the same key, a longer duration) ends where a run made in one go would.

use crate::physics::analysis::{self, Motion, Outcome};
use crate::store::TimeSeries;

/// How a run stage (or a bisection's probe) ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunEnd {
    /// Steps from the start of the trajectory (`duration_s`): the end, or with `until_decided`
    /// the earliest end.
    pub steps: u64,
    /// End at the first sample where the tip is below the top of the motor part
    /// ([`analysis::overwhirled`]) instead of at `steps`.
    pub end_at_overwhirling: bool,
    /// Go on past `steps` until the outcome is decided (`until_decided`).
    pub until_decided: Option<UntilDecided>,
}

/// The decision points of a run that lasts until it is decided: every `every` steps (its
/// checkpoint cadence) from `steps` on, and `longest_steps`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UntilDecided {
    /// The longest run (`longest_duration_s`), in steps.
    pub longest_steps: u64,
    /// Steps between decision points: the run's checkpoint cadence, so that the run can end at
    /// each of them with a checkpoint there.
    pub every: u64,
    /// What decides it (absent from keys for [`Decides::Outcome`], so that those keep theirs).
    #[serde(skip_serializing_if = "Decides::is_outcome")]
    pub decides: Decides,
}

/// What decides a run that lasts until it is decided.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decides {
    /// Its outcome ([`analysis::classify`]).
    Outcome,
    /// A growth-rate bisection's probe: the sign of its bend's growth rate over the window from
    /// `window_start_s` to the decision point, once the rate over the window and over both its
    /// halves share it ([`analysis::window_grows`]). The window's end follows the run.
    GrowthSign {
        /// The window's start (s): `window_s`'s.
        window_start_s: f64,
    },
}

impl Decides {
    /// Whether the outcome decides (the default).
    pub fn is_outcome(&self) -> bool {
        *self == Decides::Outcome
    }
}

/// Why a run ended where it did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Ending {
    /// It ran its duration.
    Duration,
    /// Its tip fell below the top of the motor part (`end_at_overwhirling`, or `until_decided`).
    Overwhirled,
    /// `until_decided`: its outcome was decided at this decision point.
    Decided {
        /// The outcome: twirling or a steady whirl.
        outcome: Outcome,
    },
    /// `until_decided` (a growth-rate probe): its window, ending at this decision point, fixed
    /// the sign of the bend's growth rate.
    SignFixed {
        /// Growing (true) or relaxing.
        grows: bool,
    },
    /// `until_decided`: still undecided at its longest duration.
    Longest,
}

impl Ending {
    /// Why a run stopped, in a few words (the report's probe tables; [`RunEnd::why`] says
    /// where).
    pub fn short(&self) -> String {
        match self {
            Ending::Duration => "its duration".to_string(),
            Ending::Overwhirled => "overwhirled".to_string(),
            Ending::Decided { outcome } => format!("decided {}", outcome.name()),
            Ending::SignFixed { grows } => {
                format!("its window fixed the sign: {}", grows_name(*grows))
            }
            Ending::Longest => "undecided at its longest duration".to_string(),
        }
    }
}

impl RunEnd {
    /// Whether the run ends at its first overwhirled sample: an overwhirl is a decided outcome,
    /// so a run that lasts until it is decided ends there too.
    pub fn ends_at_overwhirling(&self) -> bool {
        self.end_at_overwhirling || self.until_decided.is_some()
    }

    /// The last step the run can reach: `steps`, or its longest duration.
    pub fn last_step(&self) -> u64 {
        self.until_decided.map_or(self.steps, |u| u.longest_steps)
    }

    /// Whether the run may end before [`RunEnd::last_step`]: at an overwhirl, or once decided.
    pub fn may_end_sooner(&self) -> bool {
        self.end_at_overwhirling || self.until_decided.is_some()
    }

    /// Whether the outcome is looked at after `step`: a multiple of the decision cadence at or
    /// past `steps` (or the earliest end itself), before the longest duration.
    fn is_decision_point(&self, step: u64) -> bool {
        self.until_decided.is_some_and(|u| {
            step >= self.steps
                && step < u.longest_steps
                && (step == self.steps || step % u.every == 0)
        })
    }

    /// Where a run with the stored (or computed so far) samples `series` ends, and why: the
    /// first overwhirled sample (if it ends there), the first decision point whose series up to
    /// it is decided, or else [`RunEnd::last_step`]. A series that does not reach the end yet
    /// gives the step to integrate to (with [`Ending::Duration`] or [`Ending::Longest`]), which
    /// integrating may bring closer; decision points the series does not reach are not judged.
    pub fn end_of(&self, series: &TimeSeries) -> (u64, Ending) {
        let steps = series.steps();
        let height = series.column("tip_height_nm").unwrap_or(&[]);
        let bend = series.column("bend_angle_deg").unwrap_or(&[]);
        let distance = series.column("tip_distance_from_axis_nm").unwrap_or(&[]);
        let time = series.times();
        for (n, (&step, &h)) in steps.iter().zip(height).enumerate() {
            if step > self.last_step() {
                break;
            }
            if self.ends_at_overwhirling() && analysis::overwhirled(h) {
                return (step, Ending::Overwhirled);
            }
            let motion = Motion {
                time_s: &time[..=n],
                tip_height_nm: &height[..=n],
                bend_angle_deg: &bend[..=n],
                tip_distance_nm: &distance[..=n],
            };
            if let Some(ending) = self.decide(step, &motion) {
                return (step, ending);
            }
        }
        let ending = match self.until_decided {
            Some(_) => Ending::Longest,
            None => Ending::Duration,
        };
        (self.last_step(), ending)
    }

    /// At decision point `step`, with the samples up to it (none overwhirled): the decided
    /// outcome, if any ([`analysis::classify`], the criterion the analysis applies), or for a
    /// growth-rate probe the sign its window up to `step` fixes ([`analysis::window_grows`]).
    pub fn decide(&self, step: u64, motion: &Motion) -> Option<Ending> {
        if !self.is_decision_point(step) {
            return None;
        }
        match self.until_decided?.decides {
            Decides::Outcome => match analysis::classify(motion) {
                Outcome::Undecided => None,
                outcome => Some(Ending::Decided { outcome }),
            },
            Decides::GrowthSign { window_start_s } => {
                let end_s = *motion.time_s.last()?;
                analysis::window_grows(motion, [window_start_s, end_s])
                    .map(|grows| Ending::SignFixed { grows })
            }
        }
    }

    /// The analysis window of a run that ended at `end_s` (s), asked for as `window_s`: for a
    /// growth-rate probe that runs until its window fixes the sign, `window_s` with its end moved
    /// to the run's end once the run has passed it; else `window_s`.
    pub fn window_at(&self, window_s: [f64; 2], end_s: f64) -> [f64; 2] {
        match self.until_decided.map(|u| u.decides) {
            Some(Decides::GrowthSign { .. }) => [window_s[0], window_s[1].max(end_s)],
            _ => window_s,
        }
    }

    /// Why a run that ended at `end` (dt `dt_s`) stopped there, for `whirl plan` and the report.
    pub fn why(&self, end: u64, ending: Ending, dt_s: f64) -> String {
        let t = |s: u64| format!("{:.2} s", s as f64 * dt_s);
        match ending {
            Ending::Duration => format!("ran its duration, {}", t(end)),
            Ending::Overwhirled => format!(
                "overwhirled at {} (step {end}): the tip fell below the top of the motor part",
                t(end)
            ),
            Ending::Decided { outcome } => format!(
                "decided {} at {} (step {end}; until_decided, from {} to at most {})",
                outcome.name(),
                t(end),
                t(self.steps),
                t(self.last_step())
            ),
            Ending::SignFixed { grows } => format!(
                "its window's growth rate and both halves {} at {} (step {end}; until_decided, from {} to at most {})",
                grows_name(grows),
                t(end),
                t(self.steps),
                t(self.last_step())
            ),
            Ending::Longest => format!(
                "undecided at its longest duration, {} (until_decided from {})",
                t(end),
                t(self.steps)
            ),
        }
    }
}

/// "growing" or "relaxing".
fn grows_name(grows: bool) -> &'static str {
    if grows {
        "growing"
    } else {
        "relaxing"
    }
}
