//! The figures of a run, accumulated tick by tick.

use super::record::TickRecord;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::{FaultReason, Mode};
use serde::Serialize;

/// The tilt beyond which the robot has fallen \[rad\] (20°).
pub const FALL_TILT_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// The tilt settling band \[rad\] (0.5°, footnote 2).
pub const TILT_BAND_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// The position settling band, a fraction of the move (2.5%, footnote 8).
pub const POSITION_BAND: f64 = 0.025;

/// The summary of `bbr sim` (and, extended, of `bbr run`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The scenario.
    pub scenario: String,
    /// The controller.
    pub controller: String,
    /// The estimator.
    pub estimator: String,
    /// The noise profile.
    pub noise: String,
    /// The model's kinematics.
    pub kinematics: String,
    /// The seed of the noise.
    pub seed: u64,
    /// Simulated time \[s\].
    pub duration_s: f64,
    /// The scenario's settling time \[s\]: the position's for moves (within
    /// 2.5% of the move, from the move's start), the tilt's otherwise
    /// (within 0.5°); `null` if it never settles.
    pub settling_time_s: Option<f64>,
    /// When the tilt last left the 0.5° band \[s\] (`null` if at the end).
    pub tilt_settling_time_s: Option<f64>,
    /// The position's settling time from the move's start \[s\] (moves only).
    pub position_settling_time_s: Option<f64>,
    /// The largest tilt \[deg\].
    pub peak_tilt_deg: f64,
    /// The largest commanded torque of each wheel \[N m\].
    pub peak_torque_nm: [f64; 3],
    /// The fraction of ticks in which a wheel was limited.
    pub saturated_fraction: f64,
    /// The ball's position at the end (x, y) \[m\].
    pub final_position_m: [f64; 2],
    /// The set point the run is judged against, if any (x, y) \[m\].
    pub setpoint_m: Option<[f64; 2]>,
    /// Distance from the final position to the set point \[m\].
    pub position_error_m: Option<f64>,
    /// RMS of the tilt \[deg\].
    pub rms_tilt_deg: f64,
    /// RMS of the pitch/roll estimation error, √(mean(e_ψx² + e_ψy²)) \[deg\].
    pub rms_tilt_estimation_error_deg: f64,
    /// RMS of the distance between the ball and its reference \[m\].
    pub rms_tracking_error_m: f64,
    /// Whether the tilt exceeded 20°.
    pub fell: bool,
    /// When it fell \[s\].
    pub fell_at_s: Option<f64>,
    /// Simulated seconds per wall-clock second (the one figure that is not
    /// deterministic).
    pub sim_speed: f64,
    /// The MPC's events (`--controller mpc` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mpc: Option<bbr_robot::mpc::MpcCounters>,
    /// The faults of the safety state machine (the first 16), with their
    /// ticks and reasons.
    pub faults: Vec<FaultEvent>,
}

/// A fault seen during the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEvent {
    /// The tick.
    pub tick: u64,
    /// Loop time \[s\].
    pub t_s: f64,
    /// The reason, in words.
    pub reason: String,
    /// The reason, as data.
    pub detail: FaultReason,
}

/// The most faults a summary lists.
pub const MAX_FAULTS: usize = 16;

/// Judges a run of the supervised loop record by record, the same for
/// `bbr sim` and `bbr run` (in the tick: no allocation): the summary's
/// figures from the truth when the robot is simulated (else from the
/// estimate), the ticks balancing, and the faults.
#[derive(Debug, Clone)]
pub struct LoopJudge {
    summary: SummaryBuilder,
    use_truth: bool,
    setpoint_m: Option<[f64; 2]>,
    move_start_s: Option<f64>,
    balancing_ticks: u64,
    faults: [Option<(u64, u64, FaultReason)>; MAX_FAULTS],
    fault_count: usize,
    last_fault: Option<FaultReason>,
}

impl LoopJudge {
    /// A judge for a loop with sample time `dt_s` \[s\]; positions are judged
    /// against `setpoint_m` from `move_start_s` on, when given.
    pub fn new(
        dt_s: f64,
        use_truth: bool,
        setpoint_m: Option<[f64; 2]>,
        move_start_s: Option<f64>,
    ) -> Self {
        Self {
            summary: SummaryBuilder::new(dt_s),
            use_truth,
            setpoint_m,
            move_start_s,
            balancing_ticks: 0,
            faults: [None; MAX_FAULTS],
            fault_count: 0,
            last_fault: None,
        }
    }

    /// Takes a tick's record; gives the tick as judged.
    pub fn add(&mut self, r: &LoopRecord) -> TickRecord {
        let tick = TickRecord::from_loop(r, self.use_truth);
        self.summary.add(&tick, self.setpoint_m, self.move_start_s);
        if r.mode == Mode::Balancing {
            self.balancing_ticks += 1;
        }
        if r.fault != self.last_fault {
            if let Some(f) = r.fault
                && self.fault_count < MAX_FAULTS
            {
                self.faults[self.fault_count] = Some((r.tick, r.t_ns, f));
                self.fault_count += 1;
            }
            self.last_fault = r.fault;
        }
        tick
    }

    /// The figures so far.
    pub fn builder(&self) -> &SummaryBuilder {
        &self.summary
    }

    /// Ticks balancing so far.
    pub fn balancing_ticks(&self) -> u64 {
        self.balancing_ticks
    }

    /// The faults so far.
    pub fn faults(&self) -> Vec<FaultEvent> {
        self.faults[..self.fault_count]
            .iter()
            .flatten()
            .map(|&(tick, t_ns, detail)| FaultEvent {
                tick,
                t_s: t_ns as f64 * 1e-9,
                reason: detail.to_string(),
                detail,
            })
            .collect()
    }
}

/// Accumulates a run's figures.
#[derive(Debug, Clone, Default)]
pub struct SummaryBuilder {
    dt_s: f64,
    ticks: u64,
    last_t_s: f64,
    peak_tilt: f64,
    peak_torque: [f64; 3],
    saturated: u64,
    tilt_sq: f64,
    est_sq: f64,
    track_sq: f64,
    last_outside_tilt_s: Option<f64>,
    last_outside_pos_s: Option<f64>,
    tilt_outside_at_end: bool,
    pos_outside_at_end: bool,
    fell_at_s: Option<f64>,
    final_position: [f64; 2],
}

impl SummaryBuilder {
    /// A builder for a loop with sample time `dt_s` \[s\].
    pub fn new(dt_s: f64) -> Self {
        Self {
            dt_s,
            ..Self::default()
        }
    }

    /// Adds a tick. `setpoint` and `move_start_s` define the position band
    /// (2.5% of the distance from (0, 0)).
    pub fn add(&mut self, r: &TickRecord, setpoint: Option<[f64; 2]>, move_start_s: Option<f64>) {
        let t = r.tick as f64 * self.dt_s;
        self.ticks += 1;
        self.last_t_s = t;
        self.peak_tilt = self.peak_tilt.max(r.tilt_rad);
        for i in 0..3 {
            self.peak_torque[i] = self.peak_torque[i].max(r.tau_command_nm[i].abs());
        }
        if r.saturated {
            self.saturated += 1;
        }
        self.tilt_sq += r.tilt_rad * r.tilt_rad;
        let ex = r.estimate[2] - r.truth[2];
        let ey = r.estimate[3] - r.truth[3];
        self.est_sq += ex * ex + ey * ey;
        let dx = r.truth[0] - r.reference[0];
        let dy = r.truth[1] - r.reference[1];
        self.track_sq += dx * dx + dy * dy;
        let tilt_out = r.tilt_rad > TILT_BAND_RAD;
        if tilt_out {
            self.last_outside_tilt_s = Some(t);
        }
        self.tilt_outside_at_end = tilt_out;
        if let (Some(sp), Some(t0)) = (setpoint, move_start_s) {
            let dist = sp[0].hypot(sp[1]);
            let err = (r.truth[0] - sp[0]).hypot(r.truth[1] - sp[1]);
            let out = err > POSITION_BAND * dist.max(1e-9);
            if out && t >= t0 {
                self.last_outside_pos_s = Some(t - t0);
            }
            self.pos_outside_at_end = out;
        }
        if self.fell_at_s.is_none() && r.tilt_rad > crate::summary::FALL_TILT_RAD {
            self.fell_at_s = Some(t);
        }
        self.final_position = [r.truth[0], r.truth[1]];
    }

    /// Ticks added so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Whether the robot has fallen.
    pub fn fell(&self) -> bool {
        self.fell_at_s.is_some()
    }

    /// The summary.
    #[allow(clippy::too_many_arguments)]
    pub fn finish(
        &self,
        scenario: &str,
        controller: &str,
        estimator: &str,
        noise: &str,
        kinematics: &str,
        seed: u64,
        setpoint: Option<[f64; 2]>,
        is_move: bool,
        sim_speed: f64,
    ) -> Summary {
        let n = self.ticks.max(1) as f64;
        let dt = self.dt_s;
        let settle = |last: Option<f64>, at_end: bool| {
            if at_end {
                None
            } else {
                Some(last.map_or(0.0, |t| t + dt))
            }
        };
        let tilt = settle(
            self.last_outside_tilt_s,
            self.tilt_outside_at_end || self.fell(),
        );
        let pos = if is_move {
            settle(
                self.last_outside_pos_s,
                self.pos_outside_at_end || self.fell(),
            )
        } else {
            None
        };
        Summary {
            scenario: scenario.into(),
            controller: controller.into(),
            estimator: estimator.into(),
            noise: noise.into(),
            kinematics: kinematics.into(),
            seed,
            duration_s: self.ticks as f64 * self.dt_s,
            settling_time_s: if is_move { pos } else { tilt },
            tilt_settling_time_s: tilt,
            position_settling_time_s: pos,
            peak_tilt_deg: self.peak_tilt.to_degrees(),
            peak_torque_nm: self.peak_torque,
            saturated_fraction: self.saturated as f64 / n,
            final_position_m: self.final_position,
            setpoint_m: setpoint,
            position_error_m: setpoint
                .map(|s| (self.final_position[0] - s[0]).hypot(self.final_position[1] - s[1])),
            rms_tilt_deg: (self.tilt_sq / n).sqrt().to_degrees(),
            rms_tilt_estimation_error_deg: (self.est_sq / n).sqrt().to_degrees(),
            rms_tracking_error_m: (self.track_sq / n).sqrt(),
            fell: self.fell(),
            fell_at_s: self.fell_at_s,
            sim_speed,
            mpc: None,
            faults: Vec::new(),
        }
    }
}
