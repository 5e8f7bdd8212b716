//! Replaying a logged run: the loop rebuilt from the log's header exactly
//! as the daemon built it ([`build_loop`] with the logged configuration,
//! kinematics, sensor profile and choices), fed each logged tick's sensor
//! frame, reference and test signal (`--excite`; no measurement offset:
//! the daemon uses none),
//! switching the controller in place where the log shows a switch, and its
//! outputs compared with the logged ones bit for bit.
//!
//! Compared per tick: the estimate, the virtual torques, the allocated
//! wheel torques, `saturated`, `non_finite`, and the command after the
//! safety state machine, which is the wheel torques × the logged ramp while
//! balancing and zero otherwise. A logged `null` (a non-finite value) reads
//! as NaN and matches any non-finite replayed value.

use crate::config::Config;
use bbr_log::header::LogClock;
use bbr_log::json_schema::STATE_FIELDS;
use bbr_log::{LogFile, LogHeader, ReadError, Recovery};
use bbr_plant::BallBot;
use bbr_robot::assemble::build_law;
use bbr_robot::assemble::{LoopChoices, build_loop};
use bbr_robot::control_loop::{ControlLoop, ControllerKind, TickOutput};
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::lqr_design::LqrConfig;
use bbr_robot::mpc::MpcPlacement;
use bbr_robot::safety::Mode;
use nalgebra::Vector3;
use serde::Serialize;

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log does not read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The logged configuration does not load.
    #[error("the configuration logged in {path} does not load: {message}")]
    Config {
        /// The log.
        path: String,
        /// Why.
        message: String,
    },
    /// The loop cannot be built from the logged choices.
    #[error("cannot rebuild the loop logged in {path}: {message}")]
    Build {
        /// The log.
        path: String,
        /// Why.
        message: String,
    },
}

/// The first difference between the log and the replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mismatch {
    /// The tick.
    pub tick: u64,
    /// The field, e.g. `estimate.psi_x`, `wheel_2`, `saturated`.
    pub field: String,
    /// The logged value (shortest round-trip decimal).
    pub logged: String,
    /// The replayed value.
    pub replayed: String,
}

/// A gap in the logged ticks (the log's queue dropped records, or the log
/// does not start at tick 0): the estimator's state past it is unknown.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Gap {
    /// The tick expected.
    pub expected: u64,
    /// The tick found.
    pub found: u64,
}

/// A replay's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Ticks compared.
    pub ticks_compared: u64,
    /// Ticks with at least one field different.
    pub ticks_mismatched: u64,
    /// The first difference.
    pub first_mismatch: Option<Mismatch>,
    /// Where the replay stopped at a gap in the ticks.
    pub gap: Option<Gap>,
    /// Controller switches replayed.
    pub controller_switches: u64,
}

impl ReplayReport {
    /// Whether every tick came out identical (and none was missing).
    pub fn identical(&self) -> bool {
        self.ticks_mismatched == 0 && self.gap.is_none()
    }
}

/// Replays records one by one against a loop rebuilt from a header.
pub struct Replayer {
    origin: String,
    model: BallBot,
    lqr: LqrConfig,
    choices: LoopChoices,
    control: ControlLoop,
    /// The filters as built: what the daemon's reset restores.
    pristine: bbr_robot::control_loop::LoopFilters,
    /// The MPC law while another controller runs: the daemon keeps it, with
    /// its planner's state, to switch back to.
    spare_mpc: Option<bbr_robot::control_loop::Law>,
    controller: ControllerKind,
    /// The mode after the tick before (a reset shows as fault → not fault).
    last_mode: Option<bbr_robot::safety::Mode>,
    next_tick: u64,
    report: ReplayReport,
}

impl std::fmt::Debug for Replayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replayer")
            .field("controller", &self.controller)
            .field("next_tick", &self.next_tick)
            .field("report", &self.report)
            .finish_non_exhaustive()
    }
}

/// `v` as its shortest round-trip decimal (`null` when not finite, as
/// logged).
fn show(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        format!("{v} (null in the log)")
    }
}

/// Whether the logged `a` and the replayed `b` agree: the same bits, or
/// both non-finite (the log holds no more than `null`).
fn same(logged: f64, replayed: f64) -> bool {
    logged.to_bits() == replayed.to_bits() || (logged.is_nan() && !replayed.is_finite())
}

/// Why an MPC run on `clock` with `planner` cannot be replayed, if it
/// cannot: the daemon's plans are made in its ticks from what the log holds
/// (`planner = "tick"`), but not on a planner thread, and `bbr sim`'s plans
/// see the scenario's reference over the horizon, which the log does not
/// hold.
fn mpc_unreplayable(clock: LogClock, planner: MpcPlacement) -> Option<&'static str> {
    match (clock, planner) {
        (LogClock::Wall, MpcPlacement::Tick) => None,
        (LogClock::Wall, MpcPlacement::Thread) => Some(
            "an MPC run of the daemon with planner = \"thread\": its plans came from a solver \
             thread in real time, which a replay cannot reproduce (with the default planner = \
             \"tick\" the plans are made in the loop's ticks and replay bit for bit)",
        ),
        (LogClock::Simulated, _) => Some(
            "an MPC run of bbr sim: its plans previewed the scenario's reference over the \
             horizon, which the log does not hold (the daemon's MPC runs, which plan from the \
             logged reference, replay bit for bit)",
        ),
    }
}

impl Replayer {
    /// The loop of `header`, named `origin` in errors.
    pub fn new(header: &LogHeader, origin: &str) -> Result<Self, ReplayError> {
        let config =
            Config::from_toml(&header.config_toml, &header.config_origin).map_err(|e| {
                ReplayError::Config {
                    path: origin.to_string(),
                    message: e.to_string(),
                }
            })?;
        let params = config.robot_params().map_err(|e| ReplayError::Config {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        if config.lqr.loop_rate_hz.to_bits() != header.loop_rate_hz.to_bits() {
            return Err(ReplayError::Config {
                path: origin.to_string(),
                message: format!(
                    "the header's loop rate {} Hz is not the config's {} Hz",
                    header.loop_rate_hz, config.lqr.loop_rate_hz
                ),
            });
        }
        // The MPC's settings are the config's `[mpc]` (the header's choices
        // leave them out).
        let choices = LoopChoices {
            mpc: config.mpc.clone(),
            ..header.choices.clone()
        };
        if choices.controller == ControllerKind::Mpc
            && let Some(why) = mpc_unreplayable(header.clock, choices.mpc.planner)
        {
            return Err(ReplayError::Build {
                path: origin.to_string(),
                message: why.into(),
            });
        }
        let model = BallBot::new(params.model, header.kinematics);
        let build = |e: anyhow::Error| ReplayError::Build {
            path: origin.to_string(),
            message: format!("{e:#}"),
        };
        let control =
            build_loop(&model, &config.lqr, &choices, &header.sensor_profile).map_err(build)?;
        Ok(Self {
            origin: origin.to_string(),
            model,
            lqr: config.lqr,
            choices,
            pristine: control.filters(),
            spare_mpc: None,
            control,
            last_mode: None,
            controller: header.choices.controller,
            next_tick: 0,
            report: ReplayReport {
                ticks_compared: 0,
                ticks_mismatched: 0,
                first_mismatch: None,
                gap: None,
                controller_switches: 0,
            },
        })
    }

    /// Switches the controller in place, keeping the estimator (what the
    /// daemon does on a switch request).
    pub fn switch_controller(&mut self, controller: ControllerKind) -> Result<(), ReplayError> {
        let choices = LoopChoices {
            controller,
            ..self.choices.clone()
        };
        let law = match self.spare_mpc.take() {
            Some(mpc) if controller == ControllerKind::Mpc => mpc,
            spare => {
                self.spare_mpc = spare;
                build_law(&self.model, &self.lqr, &choices, controller).map_err(|e| {
                    ReplayError::Build {
                        path: self.origin.clone(),
                        message: format!("the {} controller: {e:#}", controller.name()),
                    }
                })?
            }
        };
        let old = self.control.replace_law(law);
        if old.kind() == ControllerKind::Mpc {
            self.spare_mpc = Some(old);
        }
        self.controller = controller;
        Ok(())
    }

    /// Replays one logged tick and compares; returns the tick's first
    /// mismatch, if any. After a gap in the ticks, compares nothing more.
    pub fn tick(&mut self, rec: &LoopRecord) -> Result<Option<Mismatch>, ReplayError> {
        if self.report.gap.is_some() {
            return Ok(None);
        }
        if rec.tick != self.next_tick {
            self.report.gap = Some(Gap {
                expected: self.next_tick,
                found: rec.tick,
            });
            return Ok(None);
        }
        self.next_tick += 1;
        // The daemon's reset (fault → idle, taken before the tick) starts the
        // estimator, the filters and the law afresh.
        let reset = self.last_mode == Some(bbr_robot::safety::Mode::Fault)
            && rec.mode != bbr_robot::safety::Mode::Fault;
        if reset {
            self.control.reset_filters(&self.pristine);
            // The daemon's reset restores every law as built but the MPC,
            // which keeps its planner (and its plan) as it is.
            let current = self.controller;
            if current != ControllerKind::Mpc {
                self.switch_controller(current)?;
            }
        }
        if rec.controller != self.controller {
            self.switch_controller(rec.controller)?;
            self.report.controller_switches += 1;
        }
        // The test signal is an input the log recorded, as the reference.
        self.control.replay_excitation(rec.output.excitation_nm);
        let out = self
            .control
            .tick(&rec.frame, &rec.reference, &rec.measurement_offset);
        // What the safety state machine let through is the estimator's input.
        self.control.scale_applied_torque(rec.ramp);
        self.last_mode = Some(rec.mode);
        self.report.ticks_compared += 1;
        let m = compare(rec, &out);
        if let Some(m) = &m {
            self.report.ticks_mismatched += 1;
            if self.report.first_mismatch.is_none() {
                self.report.first_mismatch = Some(m.clone());
            }
        }
        Ok(m)
    }

    /// The outcome so far.
    pub fn report(&self) -> &ReplayReport {
        &self.report
    }
}

/// The first field where the replayed `out` differs from the logged `rec`.
fn compare(rec: &LoopRecord, out: &TickOutput) -> Option<Mismatch> {
    let mismatch = |field: String, logged: String, replayed: String| {
        Some(Mismatch {
            tick: rec.tick,
            field,
            logged,
            replayed,
        })
    };
    let logged = &rec.output;
    for (i, (name, _)) in STATE_FIELDS.iter().enumerate() {
        let (a, b) = (logged.estimate[i], out.estimate[i]);
        if !same(a, b) {
            return mismatch(format!("estimate.{name}"), show(a), show(b));
        }
    }
    type Named<'a> = (&'a str, [&'a str; 3], &'a Vector3<f64>, &'a Vector3<f64>);
    let vectors: [Named<'_>; 2] = [
        (
            "tau_virtual",
            ["x", "y", "z"],
            &logged.tau_virtual_nm,
            &out.tau_virtual_nm,
        ),
        ("wheel", ["1", "2", "3"], &logged.wheel_nm, &out.wheel_nm),
    ];
    for (name, axes, a, b) in vectors {
        for i in 0..3 {
            if !same(a[i], b[i]) {
                return mismatch(format!("{name}_{}", axes[i]), show(a[i]), show(b[i]));
            }
        }
    }
    for (name, a, b) in [
        ("saturated", logged.saturated, out.saturated),
        ("non_finite", logged.non_finite, out.non_finite),
    ] {
        if a != b {
            return mismatch(name.to_string(), a.to_string(), b.to_string());
        }
    }
    let command = if rec.mode == Mode::Balancing {
        out.wheel_nm * rec.ramp
    } else {
        Vector3::zeros()
    };
    for i in 0..3 {
        if !same(rec.command_nm[i], command[i]) {
            return mismatch(
                format!("command_{}", i + 1),
                show(rec.command_nm[i]),
                show(command[i]),
            );
        }
    }
    None
}

/// A replayed file: the header, how much was read, and the outcome.
#[derive(Debug, Clone)]
pub struct FileReplay {
    /// The log's header.
    pub header: LogHeader,
    /// How much of the file was read (a cut file is replayed as far as it
    /// reads).
    pub recovery: Recovery,
    /// The outcome.
    pub report: ReplayReport,
}

/// What a replay of a file concludes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplayVerdict {
    /// The whole file was read (every count it carries matches, at least
    /// one tick) and every tick came out identical.
    Identical,
    /// A tick differs, or ticks are missing between the ticks read.
    Different,
    /// What was read is identical, but it is not the whole log: a chunk
    /// did not read, the file is cut short, its counts differ from what
    /// was read, or it holds no tick.
    Unverified,
}

impl FileReplay {
    /// Why what was read is not the whole log (empty: it is).
    pub fn problems(&self) -> Vec<String> {
        self.recovery.problems()
    }

    /// The conclusion: a difference found in the ticks read comes first,
    /// then a file that was not read whole, then missing ticks.
    pub fn verdict(&self) -> ReplayVerdict {
        if self.report.ticks_mismatched > 0 {
            ReplayVerdict::Different
        } else if !self.problems().is_empty() {
            ReplayVerdict::Unverified
        } else if self.report.gap.is_some() {
            ReplayVerdict::Different
        } else {
            ReplayVerdict::Identical
        }
    }
}

/// Replays the log at `path`.
pub fn replay_file(path: &std::path::Path) -> Result<FileReplay, ReplayError> {
    let log = LogFile::open(path)?;
    let origin = path.display().to_string();
    let mut replayer = Replayer::new(log.header(), &origin)?;
    let mut failure: Option<ReplayError> = None;
    let recovery = log.for_each_record(|rec| {
        if failure.is_none()
            && let Err(e) = replayer.tick(rec)
        {
            failure = Some(e);
        }
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(FileReplay {
        header: log.header().clone(),
        recovery,
        report: replayer.report().clone(),
    })
}
