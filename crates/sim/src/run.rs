//! Runs a scenario: the robot's supervised tick (the same [`Supervisor`]
//! and [`run_loop`] as `bbr run`) against the simulated robot on the
//! simulated pacer, released at t = 0 with the controller on, one record
//! per tick.
//!
//! The safety state machine judges the run as it judges the robot: a tilt
//! beyond `[safety] max_tilt_deg` (at the start or after a push), a NaN, a
//! current the motors do not follow, is a fault with zero torque from that
//! tick, and the summary lists it with its tick.

use crate::record::TickRecord;
use crate::robot::SimRobot;
use crate::scenario::{Scenario, ScenarioKind};
use crate::summary::{LoopJudge, Summary};
use crate::virtual_link::VirtualLink;
use bbr_core::reference::ReferenceLimits;
use bbr_plant::effects::PlantEffects;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::{BallBot, Kinematics, ModelParams};
use bbr_robot::assemble::{LoopChoices, build_loop, supervise};
use bbr_robot::driver::{LoopSettings, NoPort, Ports, run_loop};
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::lqr_design::LqrConfig;
use bbr_robot::pacer::SimPacer;
use bbr_robot::safety::SafetyLimits;
use bbr_robot::supervisor::{DaemonCommand, Supervisor, TimedReference, Verdict};
use bbr_robot::timing_stats::TimingStats;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Stop integrating once the body lies this far over \[rad\]: it has long
/// fallen (the floor is not modelled).
const STOP_TILT_RAD: f64 = 1.2;

/// What a run needs.
#[derive(Debug, Clone)]
pub struct SimSetup {
    /// The robot's parameters.
    pub params: ModelParams,
    /// The model's kinematics (the plant's and the controller design's).
    pub kinematics: Kinematics,
    /// The LQR weights and the loop rate.
    pub lqr: LqrConfig,
    /// The loop's choices.
    pub choices: LoopChoices,
    /// The sensors' noise profile and its name.
    pub profile: SensorProfile,
    /// The profile's name, for the summary.
    pub noise_name: String,
    /// The noise seed.
    pub seed: u64,
    /// The safety state machine's limits (`[safety]`).
    pub safety: SafetyLimits,
    /// The reference generator's limits (`[reference]`), for commanded moves.
    pub reference: ReferenceLimits,
    /// The plant's unmodelled effects (`[plant]`; all off: the ideal plant).
    pub effects: PlantEffects,
    /// The simulated robot's parameters where they differ from `params`,
    /// which the controller is designed on (`bbr sim --plant-config`: a
    /// robot that is not what its config believes); `None`: the same.
    pub plant_params: Option<ModelParams>,
}

impl TimedReference for Scenario {
    fn reference(&self, t_s: f64) -> bbr_core::control::Reference {
        Scenario::reference(self, t_s)
    }

    fn measurement_offset(&self, t_s: f64) -> bbr_core::control::StateVector {
        Scenario::measurement_offset(self, t_s)
    }
}

/// The supervised tick of `setup` following `scenario`'s reference, in
/// idle (the MPC's planner inline, on the loop's clock).
pub fn build_supervisor(setup: &SimSetup, scenario: &Scenario) -> anyhow::Result<Supervisor> {
    let model = BallBot::new(setup.params, setup.kinematics);
    // The MPC's planner is stepped on the simulated clock: deterministic.
    let control = build_loop(&model, &setup.lqr, &setup.choices, &setup.profile)?;
    let mut supervisor = supervise(
        control,
        &model,
        &setup.lqr,
        &setup.choices,
        setup.safety,
        setup.reference,
        &[],
    )?;
    supervisor.set_excitation(scenario.excitation);
    Ok(supervisor.with_timed_reference(Box::new(scenario.clone()), setup.choices.mpc.step_s))
}

/// The simulated robot of `setup` at `scenario`'s initial state, under its
/// disturbances.
pub fn build_link(setup: &SimSetup, scenario: &Scenario) -> anyhow::Result<VirtualLink> {
    let robot = SimRobot::new(
        setup.plant_params.unwrap_or(setup.params),
        setup.kinematics,
        &setup.profile,
        setup.seed,
        scenario.initial_state(),
        setup.lqr.loop_rate_hz,
    )?
    .with_effects(&setup.effects, &setup.profile, setup.seed)?;
    Ok(VirtualLink::new(
        robot,
        setup.profile.motor.wheel_torque_constant_nm_a,
        followed_delay_samples(&setup.profile, &setup.effects),
    )
    .with_scenario(scenario.clone()))
}

/// The ticks by which the motor drivers' measured current follows the
/// command: the sensor profile's delay, or none when the plant's drive
/// (`[plant.motor]`) models the delay and lag itself (the drivers measure
/// the current they are commanded at once, the wheels get it late).
pub fn followed_delay_samples(profile: &SensorProfile, effects: &PlantEffects) -> usize {
    if effects.motor.enabled {
        0
    } else {
        profile.motor.delay_samples
    }
}

/// Runs `scenario`; `on_tick` sees every tick as judged (the truth, the
/// estimate, the torques). Deterministic: the same setup gives the same
/// ticks.
pub fn run(
    setup: &SimSetup,
    scenario: &Scenario,
    mut on_tick: impl FnMut(&TickRecord),
) -> anyhow::Result<Summary> {
    run_records(setup, scenario, |_, tick| on_tick(tick))
}

/// Runs `scenario`; `on_record` sees every tick's loop record (what the log
/// holds) and the tick as judged (for the pictures).
pub fn run_records(
    setup: &SimSetup,
    scenario: &Scenario,
    mut on_record: impl FnMut(&LoopRecord, &TickRecord),
) -> anyhow::Result<Summary> {
    let mut supervisor = build_supervisor(setup, scenario)?;
    if let Verdict::Refused(why) = supervisor.command(DaemonCommand::Release) {
        anyhow::bail!("cannot start balancing: {why}");
    }
    let mut link = build_link(setup, scenario)?;
    let rate_hz = setup.lqr.loop_rate_hz;
    let dt_s = 1.0 / rate_hz;
    let period_ns = (dt_s * 1e9).round() as u64;
    let ticks = (scenario.duration_s / dt_s).round() as u64;
    let stop = AtomicBool::new(false);
    let settings = LoopSettings {
        period_ns,
        max_ticks: Some(ticks),
        stop: &stop,
        phase_lock: false,
    };
    let mut judge = LoopJudge::new(dt_s, true, scenario.setpoint_m(), scenario.move_start_s());
    let mut stats = TimingStats::default();
    let (mut telemetry, mut log, mut commands) = (NoPort, NoPort, NoPort);
    let ports = Ports {
        telemetry: &mut telemetry,
        log: &mut log,
        commands: &mut commands,
    };
    let wall = Instant::now();
    run_loop(
        &mut supervisor,
        &mut link,
        &mut SimPacer::new(),
        ports,
        &settings,
        &mut stats,
        |record| {
            let tick = judge.add(record);
            on_record(record, &tick);
            if tick.tilt_rad > STOP_TILT_RAD {
                stop.store(true, Ordering::Relaxed);
            }
        },
    );
    let elapsed = wall.elapsed().as_secs_f64();
    let simulated = judge.builder().ticks() as f64 * dt_s;
    let is_move = matches!(scenario.kind, ScenarioKind::Move | ScenarioKind::Demo);
    let mut summary = judge.builder().finish(
        scenario.kind.name(),
        supervisor.controller().name(),
        setup.choices.estimator.name(),
        &setup.noise_name,
        setup.kinematics.name(),
        setup.seed,
        scenario.setpoint_m(),
        is_move,
        if elapsed > 0.0 {
            simulated / elapsed
        } else {
            f64::INFINITY
        },
    );
    summary.mpc = supervisor.control().mpc_counters();
    summary.faults = judge.faults();
    Ok(summary)
}
