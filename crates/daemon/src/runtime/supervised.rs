//! The daemon's supervised tick: `bbr-robot`'s [`supervise`] over the loop
//! of [`build_threaded_loop`] (the MPC's planner, if it runs, on a thread of
//! its own). What `bbr run` ticks and what the tick benchmark measures.

use super::mpc_thread::build_threaded_loop;
use bbr_core::reference::ReferenceLimits;
use bbr_plant::BallBot;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::{LoopChoices, supervise};
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::lqr_design::LqrConfig;
use bbr_robot::safety::SafetyLimits;
use bbr_robot::supervisor::Supervisor;

/// The supervised tick of `model` with `choices`, in idle, without the
/// controllers `excluded` to switch to.
pub fn build_supervisor(
    model: &BallBot,
    lqr: &LqrConfig,
    choices: &LoopChoices,
    profile: &SensorProfile,
    safety: SafetyLimits,
    reference: ReferenceLimits,
    excluded: &[ControllerKind],
) -> anyhow::Result<Supervisor> {
    let control = build_threaded_loop(model, lqr, choices, profile)?;
    supervise(control, model, lqr, choices, safety, reference, excluded)
}
