//! The one time loop, of `whirl simulate` and of a study's runs: a [`Simulation`] owns a model
//! and its state and steps them to a target step, sampling the diagnostics every
//! [`Scene::sample_every`](crate::physics::scene::Scene::sample_every) steps, and its caller's
//! [`Callbacks`] act around each step: the interrupt check before it; the sample's use, the
//! checkpoint, the heartbeat and the stop condition after it. After Oceananigans.jl's
//! `Simulation(model, Δt, stop_time)` with callbacks on schedules; the schedules here are the
//! caller's (a sample step, a checkpoint step), since what a run stores is its key's business.

use crate::physics::diagnostics::{self, Sample};
use crate::physics::model::{Model, State, StepError};

/// What a callback says after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Go on to the target.
    Continue,
    /// End the run at this step (its outcome is decided).
    End,
}

/// What the caller does around each step. An error of its own type ends the loop at once (an
/// interrupt request, a failed write).
pub trait Callbacks {
    /// The caller's error.
    type Error;

    /// Before each step, at the state about to be stepped: an error ends the loop there.
    fn before_step(&mut self, state: &State) -> Result<(), Self::Error>;

    /// After each step, with its diagnostics on the sample steps ([`Simulation::sample_every`]):
    /// [`Control::End`] ends the run at this step.
    fn after_step(
        &mut self,
        state: &State,
        sample: Option<&Sample>,
    ) -> Result<Control, Self::Error>;
}

/// How [`Simulation::run_until`] ended, at the state's step.
#[derive(Debug)]
pub enum Ended {
    /// At the target step.
    Target,
    /// Before the target, where a callback said [`Control::End`].
    Early,
    /// The guard stopped a step; the state is the last good one.
    Failed(StepError),
}

/// A model and its state, stepped by [`Simulation::run_until`].
pub struct Simulation {
    /// The assembled scene.
    pub model: Model,
    /// The state at the current step.
    pub state: State,
}

impl Simulation {
    /// A simulation of `model` from `state`.
    pub fn new(model: Model, state: State) -> Simulation {
        Simulation { model, state }
    }

    /// Steps between diagnostic samples: the scene's.
    pub fn sample_every(&self) -> u64 {
        self.model.scene.sample_every()
    }

    /// The diagnostics of the current state.
    pub fn sample(&mut self) -> Sample {
        diagnostics::sample(&self.model, &mut self.state)
    }

    /// Steps until `target` (a step number), the guard, or a callback ends it, calling
    /// `callbacks` before and after each step.
    pub fn run_until<C: Callbacks>(
        &mut self,
        target: u64,
        callbacks: &mut C,
    ) -> Result<Ended, C::Error> {
        let every = self.sample_every();
        while self.state.step < target {
            callbacks.before_step(&self.state)?;
            if let Err(e) = self.model.step(&mut self.state) {
                return Ok(Ended::Failed(e));
            }
            let sample = (self.state.step % every == 0).then(|| self.sample());
            if callbacks.after_step(&self.state, sample.as_ref())? == Control::End
                && self.state.step < target
            {
                return Ok(Ended::Early);
            }
        }
        Ok(Ended::Target)
    }
}
