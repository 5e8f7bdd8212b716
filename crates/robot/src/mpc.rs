//! The model-predictive position controller in the loop (issue 9): the
//! `[mpc]` config section, the planner built from the model, and the loop's
//! side, which tracks the newest plan with the LQR.
//!
//! The planner ([`bbr_core::mpc::MpcPlanner`]) runs either inline, stepped
//! on the loop's clock every `loop_rate / rate_hz` ticks (`bbr sim`:
//! deterministic), or on its own thread ([`super::mpc_thread`], `bbr run`).
//! Each tick the loop hands it the estimate, the time and the reference
//! preview, takes the newest plan, and runs the LQR about the plan's state at
//! the current time with the plan's torques fed forward. With no plan, or a
//! plan older than `max_plan_age_s`, it falls back to the LQR on the loop's
//! own reference, and counts it.

use bbr_core::control::{ControlLaw, LqrLaw, Reference, StateVector};
use bbr_core::mpc::{
    MpcError, MpcModel, MpcPlanner, MpcSettings, MpcSettingsError, MpcWeights, Plan,
    ReferencePreview,
};
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, LinearModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The `[mpc]` config section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Steps in the horizon (at most 128).
    pub horizon_steps: usize,
    /// The planner's model step \[s\].
    pub step_s: f64,
    /// How often a plan is made \[Hz\].
    pub rate_hz: f64,
    /// Bryson weight: the acceptable position error \[m\].
    pub max_position_error_m: f64,
    /// Bryson weight: the acceptable velocity error \[m/s\].
    pub max_velocity_error_m_s: f64,
    /// Bryson weight: the acceptable tilt \[deg\].
    pub max_tilt_error_deg: f64,
    /// Bryson weight: the acceptable tilt rate \[deg/s\].
    pub max_tilt_rate_error_deg_s: f64,
    /// Bryson weight: the acceptable virtual torque \[N m\].
    pub max_torque_nm: f64,
    /// The bound on the tilt from upright \[deg\].
    pub tilt_limit_deg: f64,
    /// Tilt left to the tracking LQR: the plan's tilt stays within
    /// `tilt_limit_deg − tilt_margin_deg` \[deg\].
    pub tilt_margin_deg: f64,
    /// The bound on the ball's speed \[m/s\].
    pub speed_limit_m_s: f64,
    /// The motors' limit \[N m\].
    pub torque_limit_nm: f64,
    /// Torque left to yaw and to the tracking LQR: the plan's wheel torques
    /// stay within `torque_limit_nm − torque_margin_nm` \[N m\].
    pub torque_margin_nm: f64,
    /// A plan older than this is not used: the loop falls back to the LQR \[s\].
    pub max_plan_age_s: f64,
    /// The solver's iteration limit per plan.
    pub max_iterations: u32,
    /// The solver's time limit per plan \[s\] (clarabel only: the
    /// Riccati solver is bounded by its iteration limit).
    pub time_limit_s: f64,
    /// The QP solver: `riccati` (default: bbr's own, allocation-free) or
    /// `clarabel` (allocates: only with `planner = "thread"`).
    pub solver: bbr_core::mpc::MpcSolverKind,
    /// Where plans are solved: `tick` (default: in the 200 Hz loop, spread
    /// over the ticks between plans) or `thread` (a planner thread of its
    /// own, for problems whose solve does not fit the ticks).
    pub planner: MpcPlacement,
    /// With `planner = "tick"`: the solver iterations one tick may run. A
    /// plan has the ticks up to the next (`loop_rate_hz / rate_hz`) to end;
    /// `max_iterations` must fit in them.
    pub iterations_per_tick: u32,
}

/// Where the MPC's plans are solved (`[mpc] planner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MpcPlacement {
    /// In the loop's own tick, a bounded number of solver iterations per
    /// tick on a fixed schedule: deterministic (`bbr replay` reproduces the
    /// run), allocation-free with the Riccati solver.
    #[default]
    Tick,
    /// On a thread of its own at `rate_hz`, handing plans to the loop
    /// through lock-free buffers (`bbr run`; `bbr sim` makes each plan in
    /// its tick instead).
    Thread,
}

/// The solver iterations a tick may run by default: the default
/// `max_iterations` (50) fits in the four ticks per plan of the default
/// rates (200 Hz loop, 50 Hz plans). README's Speed gives what a tick's
/// share costs.
pub const DEFAULT_ITERATIONS_PER_TICK: u32 = 13;

impl Default for MpcConfig {
    fn default() -> Self {
        let s = MpcSettings::default();
        let w = MpcWeights::default();
        Self {
            horizon_steps: s.horizon_steps,
            step_s: s.step_s,
            rate_hz: 50.0,
            max_position_error_m: w.position_m,
            max_velocity_error_m_s: w.velocity_m_s,
            max_tilt_error_deg: 10.0,
            max_tilt_rate_error_deg_s: 120.0,
            max_torque_nm: w.torque_nm,
            tilt_limit_deg: 10.0,
            tilt_margin_deg: 0.5,
            speed_limit_m_s: s.speed_limit_m_s,
            torque_limit_nm: s.torque_limit_nm,
            torque_margin_nm: s.torque_margin_nm,
            max_plan_age_s: 0.2,
            max_iterations: s.max_iterations,
            time_limit_s: s.time_limit_s,
            solver: s.solver,
            planner: MpcPlacement::default(),
            iterations_per_tick: DEFAULT_ITERATIONS_PER_TICK,
        }
    }
}

/// A value of the `[mpc]` section breaks a rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("mpc.{field} = {value}: {rule}")]
pub struct MpcConfigError {
    /// The field (below `mpc.`).
    pub field: &'static str,
    /// Its value, as the config spells it.
    pub value: String,
    /// The rule.
    pub rule: &'static str,
}

impl From<MpcSettingsError> for MpcConfigError {
    fn from(e: MpcSettingsError) -> Self {
        // The core's names, in the config's terms.
        let field = match e.field {
            "weights.position_m" => "max_position_error_m",
            "weights.velocity_m_s" => "max_velocity_error_m_s",
            "weights.tilt_rad" => "max_tilt_error_deg",
            "weights.tilt_rate_rad_s" => "max_tilt_rate_error_deg_s",
            "weights.torque_nm" => "max_torque_nm",
            "tilt_limit_rad" => "tilt_limit_deg",
            f => f,
        };
        let value = match e.field {
            "weights.tilt_rad" | "weights.tilt_rate_rad_s" | "tilt_limit_rad" => {
                e.value.to_degrees()
            }
            _ => e.value,
        };
        Self {
            field,
            value: value.to_string(),
            rule: e.rule,
        }
    }
}

impl MpcConfig {
    /// The planner's settings, or the first value that is unusable.
    pub fn settings(&self) -> Result<MpcSettings, MpcConfigError> {
        if !(self.tilt_margin_deg.is_finite()
            && self.tilt_margin_deg >= 0.0
            && self.tilt_margin_deg < self.tilt_limit_deg)
        {
            return Err(MpcConfigError {
                field: "tilt_margin_deg",
                value: self.tilt_margin_deg.to_string(),
                rule: "must be at least 0 and below tilt_limit_deg",
            });
        }
        let s = MpcSettings {
            horizon_steps: self.horizon_steps,
            step_s: self.step_s,
            weights: MpcWeights {
                position_m: self.max_position_error_m,
                velocity_m_s: self.max_velocity_error_m_s,
                tilt_rad: self.max_tilt_error_deg.to_radians(),
                tilt_rate_rad_s: self.max_tilt_rate_error_deg_s.to_radians(),
                torque_nm: self.max_torque_nm,
            },
            tilt_limit_rad: (self.tilt_limit_deg - self.tilt_margin_deg).to_radians(),
            speed_limit_m_s: self.speed_limit_m_s,
            torque_limit_nm: self.torque_limit_nm,
            torque_margin_nm: self.torque_margin_nm,
            max_iterations: self.max_iterations,
            time_limit_s: self.time_limit_s,
            solver: self.solver,
            ..MpcSettings::default()
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks every value (`loop_rate_hz`: the loop's, which the plan rate
    /// must not exceed).
    pub fn validate(&self, loop_rate_hz: f64) -> Result<(), MpcConfigError> {
        let s = self.settings()?;
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return Err(MpcConfigError {
                field: "time_limit_s",
                value: self.time_limit_s.to_string(),
                rule: "must be positive and finite",
            });
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= loop_rate_hz) {
            return Err(MpcConfigError {
                field: "rate_hz",
                value: self.rate_hz.to_string(),
                rule: "must be positive and at most the loop's rate",
            });
        }
        if self.planner == MpcPlacement::Tick {
            if self.solver != bbr_core::mpc::MpcSolverKind::Riccati {
                return Err(MpcConfigError {
                    field: "solver",
                    value: format!("{:?}", self.solver).to_lowercase(),
                    rule: "planner = \"tick\" needs solver = \"riccati\" (clarabel allocates and \
                           solves a plan in one call; use planner = \"thread\" with it)",
                });
            }
            let ticks = self.ticks_per_plan(loop_rate_hz);
            let budget = u64::from(self.iterations_per_tick) * ticks;
            if self.iterations_per_tick == 0 || u64::from(self.max_iterations) > budget {
                return Err(MpcConfigError {
                    field: "iterations_per_tick",
                    value: self.iterations_per_tick.to_string(),
                    rule: "with planner = \"tick\", iterations_per_tick × the ticks per plan \
                           (loop_rate_hz / rate_hz) must be at least max_iterations",
                });
            }
        }
        if !(self.max_plan_age_s.is_finite()
            && self.max_plan_age_s >= 1.0 / self.rate_hz
            && self.max_plan_age_s <= s.horizon_s())
        {
            return Err(MpcConfigError {
                field: "max_plan_age_s",
                value: self.max_plan_age_s.to_string(),
                rule: "must be at least one plan period and at most the horizon",
            });
        }
        Ok(())
    }

    /// Loop ticks per plan when the planner runs inline (at least 1).
    pub fn ticks_per_plan(&self, loop_rate_hz: f64) -> u64 {
        ((loop_rate_hz / self.rate_hz).round() as u64).max(1)
    }
}

/// The planner for `model` (its upright linearization and decoupling matrix).
pub fn planner_for(model: &BallBot, config: &MpcConfig) -> anyhow::Result<MpcPlanner> {
    let p = model.params();
    let lin = LinearModel::upright(model)?;
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let settings = config.settings()?;
    Ok(MpcPlanner::new(
        &MpcModel {
            a: lin.a,
            b_virtual: lin.b * m,
            wheel_from_virtual: m,
        },
        &settings,
    )?)
}

/// What the loop hands the planner: the time, the estimate and the reference
/// over the horizon. Fixed size and `Copy`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannerInput {
    /// Increases with every input written (0: none yet).
    pub seq: u64,
    /// The estimate's time on the loop's clock \[s\].
    pub t_s: f64,
    /// The estimate (world frame).
    pub estimate: StateVector,
    /// The reference at t + k·step, k = 1..N.
    pub preview: ReferencePreview,
}

/// Anything that makes plans from planner inputs (the planner, or in tests a
/// wrapper that slows it down): a plan is begun, then advanced a bounded
/// number of solver iterations at a time until it ends.
pub trait PlanSolver: Send + 'static {
    /// Begins a plan from `input` (replacing one under way).
    fn begin(&mut self, input: &PlannerInput) -> Result<(), MpcError>;
    /// At most `max_iterations` more iterations of the plan begun: the
    /// plan (or why there is none) once it has ended, `None` while it goes
    /// on.
    fn advance(&mut self, max_iterations: u32) -> Option<Result<Plan, MpcError>>;
    /// Whether a plan begun has not ended.
    fn is_solving(&self) -> bool;
    /// The planner's settings.
    fn settings(&self) -> &MpcSettings;
    /// One whole plan.
    fn solve(&mut self, input: &PlannerInput) -> Result<Plan, MpcError> {
        self.begin(input)?;
        self.advance(u32::MAX)
            .unwrap_or(Err(MpcError::Numerical("the solve did not end")))
    }
}

impl PlanSolver for MpcPlanner {
    fn begin(&mut self, input: &PlannerInput) -> Result<(), MpcError> {
        MpcPlanner::begin(self, input.t_s, &input.estimate, &input.preview)
    }
    fn advance(&mut self, max_iterations: u32) -> Option<Result<Plan, MpcError>> {
        MpcPlanner::advance(self, max_iterations)
    }
    fn is_solving(&self) -> bool {
        MpcPlanner::is_solving(self)
    }
    fn settings(&self) -> &MpcSettings {
        MpcPlanner::settings(self)
    }
}

/// The planner stepped in the loop's own thread on the loop's clock: a plan
/// begun every `ticks_per_plan` ticks and, with a per-tick budget, solved
/// over the ticks up to the next one (`[mpc] planner = "tick"`: the robot's
/// loop, deterministic, so `bbr replay` reproduces it); without a budget
/// the whole plan in its tick (`bbr sim`'s stand-in for the planner
/// thread).
pub struct InlinePlanner {
    planner: Box<dyn PlanSolver>,
    ticks_per_plan: u64,
    iterations_per_tick: Option<u32>,
    tick: u64,
}

impl InlinePlanner {
    /// Plans every `ticks_per_plan` ticks (the first on the first tick),
    /// each solved in its own tick.
    pub fn new(planner: Box<dyn PlanSolver>, ticks_per_plan: u64) -> Self {
        Self {
            planner,
            ticks_per_plan: ticks_per_plan.max(1),
            iterations_per_tick: None,
            tick: 0,
        }
    }

    /// Plans every `ticks_per_plan` ticks, each solved at most
    /// `iterations_per_tick` solver iterations per tick (at least 1).
    pub fn spread(
        planner: Box<dyn PlanSolver>,
        ticks_per_plan: u64,
        iterations_per_tick: u32,
    ) -> Self {
        Self {
            iterations_per_tick: Some(iterations_per_tick.max(1)),
            ..Self::new(planner, ticks_per_plan)
        }
    }
}

/// Where the plans come from.
pub enum PlanSource {
    /// Stepped in the loop (`[mpc] planner = "tick"`, and `bbr sim`).
    Inline(InlinePlanner),
    /// A planner on another thread (`bbr run`), through lock-free buffers
    /// (the daemon's `mpc_thread`).
    Thread(Box<dyn PlanChannel>),
}

/// The loop's end of a planner that runs elsewhere: each call is
/// lock-free, non-blocking and allocation-free.
pub trait PlanChannel: Send {
    /// Hands the planner the newest input (overwrites an unread one).
    fn publish(&mut self, input: &PlannerInput);
    /// The plan written since the last call, if any.
    fn newest_plan(&mut self) -> Option<&Plan>;
    /// The planner thread's figures, when this end owns the thread.
    fn thread_counts(&self) -> Option<MpcThreadCounts> {
        None
    }
}

/// A snapshot of [`MpcThreadStats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct MpcThreadCounts {
    /// Plans made.
    pub solves: u64,
    /// Solves that failed.
    pub failures: u64,
    /// Solves longer than a period.
    pub late: u64,
    /// The longest solve \[ns\].
    pub max_solve_ns: u64,
}

/// The loop's MPC events, for the daemon to log and report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MpcCounters {
    /// Plans received.
    pub plans: u64,
    /// Inline solves that failed (a thread counts its own).
    pub solve_failures: u64,
    /// Inline solves stopped by the iteration limit (no plan from them: the
    /// loop goes on with the last plan, then falls back).
    pub capped_solves: u64,
    /// Ticks that tracked a plan.
    pub tracking_ticks: u64,
    /// Ticks that fell back to the LQR set point (no plan, or too old).
    pub fallback_ticks: u64,
    /// Times the loop went from tracking a plan to the fallback.
    pub fallback_events: u64,
}

/// The loop's side of the MPC: the tracking LQR and the plan source.
pub struct MpcTracker {
    lqr: LqrLaw,
    source: PlanSource,
    max_plan_age_s: f64,
    horizon_len: usize,
    plan: Option<Plan>,
    counters: MpcCounters,
    tracking: bool,
    seq: u64,
}

impl MpcTracker {
    /// A tracker: `lqr` tracks the plan and is the fallback (its feedforward,
    /// if any, acts only in the fallback); plans older than `max_plan_age_s`
    /// are not used; previews hold `horizon_len` samples.
    pub fn new(lqr: LqrLaw, source: PlanSource, max_plan_age_s: f64, horizon_len: usize) -> Self {
        Self {
            lqr,
            source,
            max_plan_age_s,
            horizon_len,
            plan: None,
            counters: MpcCounters::default(),
            tracking: false,
            seq: 0,
        }
    }

    /// The counters.
    pub fn counters(&self) -> MpcCounters {
        self.counters
    }

    /// The plan in use, if any.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The planner thread's figures, when this tracker owns the thread.
    pub fn thread_counts(&self) -> Option<MpcThreadCounts> {
        match &self.source {
            PlanSource::Thread(channel) => channel.thread_counts(),
            PlanSource::Inline(_) => None,
        }
    }

    /// Whether the last tick tracked a plan (not the fallback).
    pub fn is_tracking(&self) -> bool {
        self.tracking
    }

    /// Samples in a preview.
    pub fn horizon_len(&self) -> usize {
        self.horizon_len
    }

    /// Hands the planner the estimate (world frame) at `t_s` and the
    /// preview (or, without one, `reference` held), and takes the newest
    /// plan. Allocation-free with a thread; inline it solves.
    pub fn exchange(
        &mut self,
        t_s: f64,
        estimate: &StateVector,
        reference: &Reference,
        preview: Option<&ReferencePreview>,
    ) {
        self.seq += 1;
        let make_input = |seq: u64| PlannerInput {
            seq,
            t_s,
            estimate: *estimate,
            preview: match preview {
                Some(p) => *p,
                None => ReferencePreview::hold(
                    self.horizon_len,
                    [reference.state[0], reference.state[1]],
                ),
            },
        };
        match &mut self.source {
            PlanSource::Inline(inline) => {
                let due = inline.tick % inline.ticks_per_plan == 0;
                inline.tick += 1;
                if due {
                    if inline.planner.is_solving() {
                        // Not ended by its next plan's tick (the iteration
                        // limit is above the ticks' budget): given up.
                        self.counters.capped_solves += 1;
                    }
                    if inline.planner.begin(&make_input(self.seq)).is_err() {
                        self.counters.solve_failures += 1;
                    }
                }
                if inline.planner.is_solving() {
                    // The first plan is made whole in its tick: on the robot
                    // the loop ticks in idle before it is armed, and a run
                    // released at once (`bbr sim`, `--virtual`) has a plan
                    // from its first tick, not a tick late on the LQR.
                    let budget = match (&self.plan, inline.iterations_per_tick) {
                        (Some(_), Some(per_tick)) => per_tick,
                        _ => u32::MAX,
                    };
                    match inline.planner.advance(budget) {
                        None => {}
                        Some(Ok(plan)) => {
                            self.plan = Some(plan);
                            self.counters.plans += 1;
                        }
                        Some(Err(e)) if e.is_capped() => self.counters.capped_solves += 1,
                        Some(Err(_)) => self.counters.solve_failures += 1,
                    }
                }
            }
            PlanSource::Thread(channel) => {
                channel.publish(&make_input(self.seq));
                if let Some(plan) = channel.newest_plan() {
                    self.plan = Some(*plan);
                    self.counters.plans += 1;
                }
            }
        }
    }

    /// The reference the LQR tracks at `t_s` (world frame) and the plan's
    /// virtual torques (τx, τy) to feed forward; the loop's `reference`
    /// (and no torque) when there is no usable plan.
    pub fn reference_at(&mut self, t_s: f64, reference: &Reference) -> (Reference, [f64; 2]) {
        let sample = self
            .plan
            .as_ref()
            .filter(|p| t_s - p.t0_s <= self.max_plan_age_s)
            .and_then(|p| p.sample(t_s));
        match sample {
            Some(s) => {
                self.counters.tracking_ticks += 1;
                self.tracking = true;
                let mut state = s.state;
                state[4] = reference.state[4];
                state[9] = reference.state[9];
                (
                    Reference {
                        state,
                        accel_m_s2: [0.0; 2],
                    },
                    s.tau_nm,
                )
            }
            None => {
                self.counters.fallback_ticks += 1;
                if self.tracking {
                    self.counters.fallback_events += 1;
                }
                self.tracking = false;
                (*reference, [0.0; 2])
            }
        }
    }

    /// The virtual torques: the LQR about `reference` (heading frame) plus
    /// the plan's torques.
    pub fn control(
        &mut self,
        estimate: &StateVector,
        reference: &Reference,
        tau_ff_nm: [f64; 2],
    ) -> Vector3<f64> {
        self.lqr.update(estimate, reference) + Vector3::new(tau_ff_nm[0], tau_ff_nm[1], 0.0)
    }
}
