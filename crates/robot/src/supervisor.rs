//! The daemon's tick: the control loop of `bbr sim` ([`ControlLoop`]) under
//! the safety state machine, with the commands of other processes (arm,
//! disarm, reset, go to, trajectory, controller) and the reference they
//! set. No clock and no I/O: the loop driver hands it each tick's frame,
//! link status and timing, so it runs the same on the simulated clock and
//! on the robot, and allocates nothing.

use super::control_loop::{ControlLoop, ControllerKind, Law, LoopFilters};
use super::frame::SensorFrame;
use super::loop_record::{CommandKind, CommandNote, LinkStatus, LoopRecord, TickTiming};
use super::reference_plan::{MAX_WAYPOINTS, ReferencePlan};
use super::safety::{Mode, Refusal, Request, Safety, TickFindings};
use super::settings::safety_ceiling::MAX_COMMANDS_PER_S;
use bbr_core::control::{Reference, StateVector};
use bbr_core::mpc::ReferencePreview;
use nalgebra::Vector3;

/// A reference given as a function of the loop's time (a simulated
/// scenario's: a move, a circle, a disturbance on the measurement), which
/// the supervisor follows in place of the commanded plan. Its calls run in
/// the tick: they must not block or allocate.
pub trait TimedReference: Send {
    /// The reference at `t_s` after the loop's start (world frame).
    fn reference(&self, t_s: f64) -> Reference;
    /// The offset added to the estimate at `t_s` before the controller sees
    /// it (default: none).
    fn measurement_offset(&self, t_s: f64) -> StateVector {
        let _ = t_s;
        StateVector::zeros()
    }
}

/// A timed reference with the MPC's preview step.
struct Timed {
    reference: Box<dyn TimedReference>,
    preview_step_s: f64,
    preview: ReferencePreview,
}

/// A command from another process. Fixed-size and `Copy` (a trajectory's
/// waypoints inline), so that it crosses the lock-free queue to the loop
/// without an allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DaemonCommand {
    /// Idle or stopped → armed (balancing starts once the estimate has
    /// settled upright: `[safety] arm_tilt_deg`, `arm_tilt_rate_deg_s`,
    /// `arm_settle_s`).
    Arm,
    /// Armed or balancing → stopped (zero torque).
    Disarm,
    /// Fault → idle.
    Reset,
    /// Idle or stopped → balancing at once, at full torque: a simulated
    /// robot let go with the controller on (the thesis's simulations start
    /// so); a tilt beyond the limit is a fault in that very tick.
    Release,
    /// Move to (x, y) \[m\] (while balancing).
    Goto {
        /// \[m\]
        x_m: f64,
        /// \[m\]
        y_m: f64,
    },
    /// Move through the first `count` waypoints \[m\] (while balancing).
    Trajectory {
        /// The waypoints (x, y) \[m\].
        points_m: [[f64; 2]; MAX_WAYPOINTS],
        /// How many are set.
        count: usize,
    },
    /// Use this controller (not while balancing).
    Controller(ControllerKind),
}

/// The answer to a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Taken, in this tick.
    Accepted,
    /// Refused, and why.
    Refused(&'static str),
}

/// The controllers a daemon can switch between.
const KINDS: [ControllerKind; 4] = ControllerKind::ALL;

fn slot(kind: ControllerKind) -> Option<usize> {
    KINDS.iter().position(|&k| k == kind)
}

/// The estimate's tilt from the vertical \[rad\].
pub fn tilt_rad(estimate: &StateVector) -> f64 {
    (estimate[2].cos() * estimate[3].cos())
        .clamp(-1.0, 1.0)
        .acos()
}

/// The times of the commands taken in the last second, for `[safety]
/// max_commands_per_s` (a ring as long as that setting's ceiling).
#[derive(Debug, Clone, Copy)]
struct CommandRate {
    times_ns: [u64; MAX_COMMANDS_PER_S as usize],
    next: usize,
}

impl CommandRate {
    fn new() -> Self {
        Self {
            times_ns: [0; MAX_COMMANDS_PER_S as usize],
            next: 0,
        }
    }

    /// Takes a command at `now_ns` unless `max` were taken in the second
    /// before it.
    fn admit(&mut self, now_ns: u64, max: u32) -> bool {
        let max = max.clamp(1, MAX_COMMANDS_PER_S) as usize;
        let in_last_second = self
            .times_ns
            .iter()
            .filter(|&&t| t != 0 && now_ns.saturating_sub(t) < 1_000_000_000)
            .count();
        if in_last_second >= max {
            return false;
        }
        // 0 marks an empty slot: a command at t = 0 counts from 1 ns.
        self.times_ns[self.next] = now_ns.max(1);
        self.next = (self.next + 1) % self.times_ns.len();
        true
    }
}

/// The supervised loop.
pub struct Supervisor {
    control: ControlLoop,
    /// The filters as built, for a reset.
    pristine: LoopFilters,
    spare_laws: [Option<Law>; KINDS.len()],
    /// Every law as built, for a reset.
    pristine_laws: [Option<Law>; KINDS.len()],
    safety: Safety,
    reference: ReferencePlan,
    timed: Option<Timed>,
    last_estimate: StateVector,
    commands: CommandRate,
    /// The last command taken since the tick before, for its record.
    noted: Option<CommandNote>,
    tick: u64,
    t_ns: u64,
}

impl Supervisor {
    /// A supervisor in idle over `control`, with the other controllers it
    /// may switch to (`spare_laws`; a kind not among them is refused).
    pub fn new(
        control: ControlLoop,
        spare_laws: impl IntoIterator<Item = Law>,
        safety: Safety,
        reference: ReferencePlan,
    ) -> Self {
        let mut spare: [Option<Law>; KINDS.len()] = Default::default();
        for law in spare_laws {
            if let Some(i) = slot(law.kind())
                && law.kind() != control.controller()
            {
                spare[i] = Some(law);
            }
        }
        let mut pristine_laws: [Option<Law>; KINDS.len()] = Default::default();
        for (p, s) in pristine_laws.iter_mut().zip(&spare) {
            *p = s.as_ref().and_then(Law::try_clone);
        }
        if let Some(i) = slot(control.controller()) {
            pristine_laws[i] = control.law().try_clone();
        }
        Self {
            pristine: control.filters(),
            control,
            spare_laws: spare,
            pristine_laws,
            safety,
            reference,
            timed: None,
            last_estimate: StateVector::zeros(),
            commands: CommandRate::new(),
            noted: None,
            tick: 0,
            t_ns: 0,
        }
    }

    /// Follows `reference` (a function of the loop's time) instead of the
    /// commanded plan; the MPC previews it every `preview_step_s`. Goto and
    /// trajectory commands are then refused.
    pub fn with_timed_reference(
        mut self,
        reference: Box<dyn TimedReference>,
        preview_step_s: f64,
    ) -> Self {
        self.timed = Some(Timed {
            reference,
            preview_step_s,
            preview: ReferencePreview::default(),
        });
        self
    }

    /// The control loop (for its MPC's counters).
    pub fn control(&self) -> &ControlLoop {
        &self.control
    }

    /// Sets the test signal on the virtual torques (`bbr identify`'s
    /// excitation); it ends when balancing ends.
    pub fn set_excitation(&mut self, excitation: Option<bbr_core::excitation::Excitation>) {
        self.control.set_excitation(excitation);
    }

    /// The safety mode.
    pub fn mode(&self) -> Mode {
        self.safety.mode()
    }

    /// The controller in use.
    pub fn controller(&self) -> ControllerKind {
        self.control.controller()
    }

    /// The ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    fn refusal(request: Request, r: Refusal) -> &'static str {
        match (request, r) {
            (_, Refusal::InFault) => "not while in fault: reset first",
            (Request::Reset, _) => "not in fault: nothing to reset",
            (Request::Arm, Refusal::WrongMode(Mode::Armed)) => "already armed",
            (Request::Arm, Refusal::WrongMode(_)) => "already balancing",
            (Request::Disarm, _) => "not armed",
            (Request::Release, Refusal::WrongMode(_)) => "already armed or balancing",
        }
    }

    /// Takes a command; it acts from this tick on (the next tick's record
    /// notes it, accepted or refused).
    pub fn command(&mut self, c: DaemonCommand) -> Verdict {
        let kind = match &c {
            DaemonCommand::Arm => CommandKind::Arm,
            DaemonCommand::Disarm => CommandKind::Disarm,
            DaemonCommand::Reset => CommandKind::Reset,
            DaemonCommand::Release => CommandKind::Release,
            DaemonCommand::Goto { .. } => CommandKind::Goto,
            DaemonCommand::Trajectory { .. } => CommandKind::Trajectory,
            DaemonCommand::Controller(_) => CommandKind::Controller,
        };
        let verdict = self.decide(c);
        self.noted = Some(CommandNote {
            kind,
            accepted: matches!(verdict, Verdict::Accepted),
        });
        verdict
    }

    fn decide(&mut self, c: DaemonCommand) -> Verdict {
        let request = |s: &mut Self, r: Request| match s.safety.request(r) {
            Ok(_) => Verdict::Accepted,
            Err(e) => Verdict::Refused(Self::refusal(r, e)),
        };
        // Disarm is never refused for the rate: stopping must always work.
        if c != DaemonCommand::Disarm
            && !self
                .commands
                .admit(self.t_ns, self.safety.limits().max_commands_per_s)
        {
            return Verdict::Refused(
                "too many commands: more than [safety] max_commands_per_s in the last second",
            );
        }
        let limits = *self.safety.limits();
        let within = |p: &[f64; 2]| p[0].hypot(p[1]) <= limits.workspace_radius_m;
        match c {
            DaemonCommand::Arm => request(self, Request::Arm),
            DaemonCommand::Disarm => request(self, Request::Disarm),
            DaemonCommand::Release => request(self, Request::Release),
            DaemonCommand::Goto { .. } | DaemonCommand::Trajectory { .. }
                if self.timed.is_some() =>
            {
                Verdict::Refused("the reference is a scenario's, fixed in time")
            }
            DaemonCommand::Reset => {
                let verdict = request(self, Request::Reset);
                if verdict == Verdict::Accepted {
                    // A NaN may have poisoned a filter: start them afresh.
                    self.control.reset_filters(&self.pristine);
                    if let Some(p) =
                        slot(self.control.controller()).and_then(|i| self.pristine_laws[i].as_ref())
                    {
                        self.control.reset_law_to(p);
                    }
                    for (spare, pristine) in self.spare_laws.iter_mut().zip(&self.pristine_laws) {
                        if let (Some(s), Some(p)) = (spare.as_mut(), pristine.as_ref()) {
                            s.reset_to(p);
                        }
                    }
                }
                verdict
            }
            DaemonCommand::Goto { .. } | DaemonCommand::Trajectory { .. }
                if self.safety.mode() != Mode::Balancing =>
            {
                Verdict::Refused("only while balancing: arm first")
            }
            DaemonCommand::Goto { x_m, y_m }
                if x_m.is_finite() && y_m.is_finite() && !within(&[x_m, y_m]) =>
            {
                Verdict::Refused("the target is beyond [safety] workspace_radius_m of the start")
            }
            DaemonCommand::Goto { x_m, y_m } => match self.reference.goto(self.t_ns, [x_m, y_m]) {
                Ok(()) => Verdict::Accepted,
                Err(_) => Verdict::Refused("the target is not a finite point"),
            },
            DaemonCommand::Trajectory { points_m, count } => {
                if count == 0 || count > MAX_WAYPOINTS {
                    return Verdict::Refused("a trajectory has 1 to 32 waypoints");
                }
                let points = &points_m[..count];
                if !points.iter().flatten().all(|v| v.is_finite()) {
                    return Verdict::Refused("a waypoint is not a finite point");
                }
                if !points.iter().all(within) {
                    return Verdict::Refused(
                        "a waypoint is beyond [safety] workspace_radius_m of the start",
                    );
                }
                let mut from = self.reference.position_m(self.t_ns);
                let mut length_m = 0.0;
                for p in points {
                    length_m += (p[0] - from[0]).hypot(p[1] - from[1]);
                    from = *p;
                }
                if length_m > limits.max_trajectory_m {
                    return Verdict::Refused(
                        "the trajectory is longer than [safety] max_trajectory_m",
                    );
                }
                match self.reference.trajectory(self.t_ns, points) {
                    Ok(()) => Verdict::Accepted,
                    Err(_) => Verdict::Refused("a waypoint is not a finite point"),
                }
            }
            DaemonCommand::Controller(kind) => {
                if matches!(self.safety.mode(), Mode::Armed | Mode::Balancing) {
                    return Verdict::Refused("not while armed or balancing: disarm first");
                }
                if kind == self.control.controller() {
                    return Verdict::Accepted;
                }
                let Some(i) = slot(kind) else {
                    return Verdict::Refused("this controller is not available in the daemon");
                };
                match self.spare_laws[i].take() {
                    Some(mut law) => {
                        // A law comes in as built, not with the state it
                        // had when it was last switched out.
                        if let Some(p) = &self.pristine_laws[i] {
                            law.reset_to(p);
                        }
                        let old = self.control.replace_law(law);
                        if let Some(j) = slot(old.kind()) {
                            self.spare_laws[j] = Some(old);
                        }
                        Verdict::Accepted
                    }
                    None => Verdict::Refused(
                        "this controller was not built at start: the MPC only when it starts, and never one whose loop is unstable as configured (bbr design check)",
                    ),
                }
            }
        }
    }

    /// One tick at `t_ns`: estimate, control, allocate, then the safety
    /// state machine, which passes the torques only while balancing.
    pub fn tick(
        &mut self,
        t_ns: u64,
        frame: &SensorFrame,
        link: &LinkStatus,
        timing: &TickTiming,
    ) -> LoopRecord {
        self.t_ns = t_ns;
        // Out of balancing the reference follows the robot, so that
        // balancing starts where the robot stands, at its heading.
        if self.safety.mode() != Mode::Balancing {
            let e = &self.last_estimate;
            self.reference.hold([e[0], e[1]], e[4]);
        }
        let (reference, offset, output) = match &mut self.timed {
            Some(timed) => {
                let t_s = t_ns as f64 * 1e-9;
                let reference = timed.reference.reference(t_s);
                let offset = timed.reference.measurement_offset(t_s);
                let preview = match self.control.mpc() {
                    Some(mpc) => {
                        let n = mpc.horizon_len();
                        let step = timed.preview_step_s;
                        let r = &timed.reference;
                        timed.preview = ReferencePreview::from_fn(n, |k| {
                            let s = r.reference(t_s + (k + 1) as f64 * step).state;
                            ([s[0], s[1]], [s[5], s[6]])
                        });
                        Some(&timed.preview)
                    }
                    None => None,
                };
                let output = self
                    .control
                    .tick_previewed(frame, &reference, preview, &offset);
                (reference, offset, output)
            }
            None => {
                let reference = self.reference.sample(t_ns);
                let offset = StateVector::zeros();
                let output = self.control.tick(frame, &reference, &offset);
                (reference, offset, output)
            }
        };
        let tilt = tilt_rad(&output.estimate);
        let proposed = if output.non_finite {
            Vector3::repeat(f64::NAN)
        } else {
            output.wheel_nm
        };
        let findings = TickFindings {
            tilt_rad: tilt,
            tilt_rate_rad_s: output.estimate[7].hypot(output.estimate[8]),
            silent_sensor: link.silent_sensor,
            stale_sensor: link.stale_sensor,
            motor_fault_bits: link.motor_fault_bits,
            currents_a: link.currents_a,
            overran: timing.overran,
            wheel_angle_rad: frame.wheel_angle_rad,
            ball_spin_rad: self.control.ball_spin_rad(),
        };
        let was_balancing = self.safety.mode() == Mode::Balancing;
        let mut command_nm = self.safety.tick(&findings, &proposed);
        if !command_nm.iter().all(|v| v.is_finite()) {
            command_nm = Vector3::zeros();
        }
        let ramp = self.safety.ramp();
        // The estimator's model input is the torque that reaches the wheels.
        self.control.scale_applied_torque(ramp);
        if output.estimate.iter().all(|v| v.is_finite()) {
            self.last_estimate = output.estimate;
        }
        // The test signal ends with balancing (a fault, a stop): it never
        // resumes by itself.
        if was_balancing && self.safety.mode() != Mode::Balancing {
            self.control.stop_excitation(t_ns);
        }
        if !was_balancing && self.safety.mode() == Mode::Balancing {
            let e = &self.last_estimate;
            self.reference.hold([e[0], e[1]], e[4]);
        }
        let record = LoopRecord {
            tick: self.tick,
            t_ns,
            frame: *frame,
            reference,
            measurement_offset: offset,
            controller: self.control.controller(),
            output,
            command_nm,
            ramp,
            mode: self.safety.mode(),
            fault: self.safety.fault(),
            slip: self.safety.slip(),
            link: *link,
            timing: *timing,
            log_dropped: 0,
            command: self.noted.take(),
        };
        self.tick += 1;
        record
    }
}
