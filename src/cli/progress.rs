//! Progress of long computations: an indicatif bar (steps, simulated time, steps per second,
//! time left) on a terminal, plain lines at every tenth of the work otherwise.

use std::io::IsTerminal;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

/// Progress over a known number of steps.
pub struct Progress {
    bar: Option<ProgressBar>,
    label: String,
    first: u64,
    total: u64,
    start: Instant,
    next_line: u64,
}

impl Progress {
    /// Progress of `label` from step `first` to `total`.
    pub fn new(label: &str, first: u64, total: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} steps  {msg}  {per_sec}  eta {eta}",
                )
                .expect("the template is valid")
                .progress_chars("=> "),
            );
            bar.set_prefix(label.to_string());
            bar.set_position(first);
            bar
        });
        Progress {
            bar,
            label: label.to_string(),
            first,
            total,
            start: Instant::now(),
            next_line: first + total.div_ceil(10),
        }
    }

    /// Reports that `step` steps are done at simulated time `time` (s).
    pub fn update(&mut self, step: u64, time: f64) {
        match &self.bar {
            Some(bar) => {
                bar.set_position(step);
                bar.set_message(format!("t = {time:.4e} s"));
            }
            None if step >= self.next_line || step == self.total => {
                let rate =
                    (step - self.first) as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
                eprintln!(
                    "{}: step {step}/{} (t = {time:.4e} s), {rate:.0} steps/s",
                    self.label, self.total
                );
                self.next_line = step + self.total.div_ceil(10);
            }
            None => {}
        }
    }

    /// Ends the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
