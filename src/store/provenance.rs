//! Who wrote a stored group: the whirl build (its version, source commit and whether the sources
//! differed from that commit) and the invocation (host, solver threads, command line, date).
//!
//! Every group the store writes records it in `whirl.provenance` ([`super::checkpoint`]): inside
//! the attribute digest, so an edit is detected as damage, and outside every key and content
//! digest, so a rebuild of whirl reuses the results of the one before. A group keeps the
//! provenance of the process that wrote it: a run resumed by another build has checkpoints of
//! both, which `whirl show` and `whirl report` list ([`Build`]).
//!
//! The commit and the tree state come from `build.rs` (git at build time, `unknown` without it).

use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::host::hostname;

/// The source commit whirl was built from (40 hex digits), or `unknown`.
pub const COMMIT: &str = env!("WHIRL_GIT_COMMIT");

/// `clean`, `modified` (the compiled sources differ from [`COMMIT`]) or `unknown`.
pub const TREE: &str = env!("WHIRL_GIT_TREE");

/// The solver threads this process declared ([`set_threads`]); 0 until then.
static THREADS: AtomicUsize = AtomicUsize::new(0);

/// Declares the fluid solve's thread count of this process, recorded in the provenance of what it
/// writes from now on. The commands that run scenes call it with their `--threads`.
pub fn set_threads(threads: usize) {
    THREADS.store(threads, Ordering::Relaxed);
}

/// The provenance of a group, as stored in its `whirl.provenance` attribute.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Provenance {
    /// whirl's version (`Cargo.toml`).
    pub version: String,
    /// The source commit of the build (40 hex digits), or `unknown` (built without git).
    pub commit: String,
    /// `clean`, `modified` (the compiled sources differed from `commit`) or `unknown`.
    pub tree: String,
    /// The host the group was written on.
    pub host: String,
    /// The fluid solve's threads of the writing command; `null` when the writer did not declare
    /// them (a program using whirl as a library). Results do not depend on it, bit for bit.
    pub threads: Option<u64>,
    /// The writing process's command line.
    pub command: Vec<String>,
    /// When the group was written: UTC, ISO 8601 (`2025-06-01T12:34:56Z`).
    pub date: String,
}

impl Provenance {
    /// The provenance of a group this process writes now.
    pub fn current() -> Provenance {
        let threads = THREADS.load(Ordering::Relaxed);
        Provenance {
            version: env!("CARGO_PKG_VERSION").to_string(),
            commit: COMMIT.to_string(),
            tree: TREE.to_string(),
            host: hostname(),
            threads: (threads > 0).then_some(threads as u64),
            command: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            date: iso8601_utc(
                SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs()),
            ),
        }
    }

    /// The build that wrote the group.
    pub fn build(&self) -> Build {
        Build {
            version: self.version.clone(),
            commit: self.commit.clone(),
            tree: self.tree.clone(),
        }
    }
}

/// A whirl build: what decides the numbers a group holds (the host, threads and date do not).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Build {
    /// whirl's version.
    pub version: String,
    /// The source commit, or `unknown`.
    pub commit: String,
    /// `clean`, `modified` or `unknown`.
    pub tree: String,
}

impl fmt::Display for Build {
    /// `whirl 0.1.0, commit 75e0281c2f3a (clean)`; `whirl 0.1.0, commit unknown`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let short = self.commit.get(..12).unwrap_or(&self.commit);
        write!(f, "whirl {}, commit {short}", self.version)?;
        match self.tree.as_str() {
            "unknown" => Ok(()),
            tree => write!(f, " ({tree})"),
        }
    }
}

/// The groups one build wrote among a set of groups: how many, and the dates of the first and the
/// last.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct BuildTally {
    /// The build; `None` for groups of a whirl before provenance.
    pub build: Option<Build>,
    /// How many of the groups it wrote.
    pub groups: usize,
    /// The earliest date among them (`None` without a record).
    pub first: Option<String>,
    /// The latest date among them.
    pub last: Option<String>,
}

/// The builds that wrote the groups whose provenance records are `records` (`None`: not
/// recorded), in the order they first wrote (unrecorded first).
pub fn tally<'a>(records: impl IntoIterator<Item = &'a Option<Provenance>>) -> Vec<BuildTally> {
    let mut out: Vec<BuildTally> = Vec::new();
    for p in records {
        let build = p.as_ref().map(Provenance::build);
        let date = p.as_ref().map(|p| p.date.clone());
        match out.iter_mut().find(|t| t.build == build) {
            Some(t) => {
                t.groups += 1;
                t.first = t.first.clone().min(date.clone());
                t.last = t.last.clone().max(date);
            }
            None => out.push(BuildTally {
                build,
                groups: 1,
                first: date.clone(),
                last: date,
            }),
        }
    }
    out.sort_by(|a, b| (&a.first, &a.build).cmp(&(&b.first, &b.build)));
    out
}

/// `secs` seconds after the Unix epoch as UTC ISO 8601, `1970-01-01T00:00:00Z`: the civil date of
/// the day count by the proleptic Gregorian calendar (H. Hinnant's `civil_from_days`).
pub fn iso8601_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3_600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_utc_iso_8601() {
        // Checked against `date -u -d @SECS +%FT%TZ`.
        for (secs, want) in [
            (0, "1970-01-01T00:00:00Z"),
            (951_782_400, "2000-02-29T00:00:00Z"),
            (1_709_210_096, "2024-02-29T12:34:56Z"),
            (4_102_444_799, "2099-12-31T23:59:59Z"),
        ] {
            assert_eq!(iso8601_utc(secs), want, "{secs}");
        }
    }

    #[test]
    fn the_current_provenance_names_this_build_and_process() {
        set_threads(2);
        let p = Provenance::current();
        assert_eq!(p.threads, Some(2));
        assert_eq!(p.version, env!("CARGO_PKG_VERSION"));
        assert!(
            p.commit == "unknown"
                || (p.commit.len() == 40 && p.commit.bytes().all(|b| b.is_ascii_hexdigit())),
            "{p:?}"
        );
        assert!(
            ["clean", "modified", "unknown"].contains(&p.tree.as_str()),
            "{p:?}"
        );
        assert!(!p.host.is_empty() && !p.command.is_empty(), "{p:?}");
        assert_eq!(p.date.len(), 20, "{p:?}");
        let b = p.build().to_string();
        assert!(
            b.starts_with(&format!("whirl {}, commit ", p.version)),
            "{b}"
        );
    }

    #[test]
    fn a_tally_counts_the_groups_of_each_build_in_the_order_they_wrote() {
        let at = |commit: &str, date: &str| {
            Some(Provenance {
                commit: commit.into(),
                date: date.into(),
                ..Provenance::current()
            })
        };
        let records = [
            at("b", "2025-01-03T00:00:00Z"),
            at("a", "2025-01-02T00:00:00Z"),
            None,
            at("a", "2025-01-01T00:00:00Z"),
        ];
        let t = tally(&records);
        let summary: Vec<_> = t
            .iter()
            .map(|t| {
                (
                    t.build.as_ref().map(|b| b.commit.as_str()),
                    t.groups,
                    t.first.as_deref(),
                    t.last.as_deref(),
                )
            })
            .collect();
        assert_eq!(
            summary,
            [
                (None, 1, None, None),
                (
                    Some("a"),
                    2,
                    Some("2025-01-01T00:00:00Z"),
                    Some("2025-01-02T00:00:00Z")
                ),
                (
                    Some("b"),
                    1,
                    Some("2025-01-03T00:00:00Z"),
                    Some("2025-01-03T00:00:00Z")
                ),
            ]
        );
    }
}
