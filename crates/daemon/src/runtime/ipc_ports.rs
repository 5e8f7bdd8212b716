//! The loop's ports to other processes, as the loop driver sees them: the
//! command bridge's queue as a [`CommandSource`] and the telemetry port's
//! queue as a [`TelemetrySink`]. The conversions between the loop's types
//! and the shared `bbr-telemetry` types live here; both directions are
//! allocation-free (fixed-size copies, the fault text formatted on the
//! stack).

use super::command_bridge::{CommandId, LoopCommands, Verdict as BridgeVerdict};
use super::telemetry_port::{LoopTelemetry, set_fault};
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::driver::{CommandSource, TelemetrySink};
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::reference_plan::MAX_WAYPOINTS;
use bbr_robot::supervisor::{DaemonCommand, Verdict};
use bbr_telemetry::{Command, ControllerCode, TelemetrySample};

/// The telemetry code of a controller.
pub fn controller_code(kind: ControllerKind) -> ControllerCode {
    match kind {
        ControllerKind::Lqr => ControllerCode::Lqr,
        ControllerKind::Siso => ControllerCode::Siso,
        ControllerKind::Mpc => ControllerCode::Mpc,
        ControllerKind::None => ControllerCode::None,
    }
}

/// The loop's command for a checked command from another process.
pub fn daemon_command(c: &Command) -> DaemonCommand {
    match c {
        Command::Arm => DaemonCommand::Arm,
        Command::Disarm => DaemonCommand::Disarm,
        Command::Reset => DaemonCommand::Reset,
        Command::Goto { x_m, y_m } => DaemonCommand::Goto {
            x_m: *x_m,
            y_m: *y_m,
        },
        Command::Trajectory(t) => {
            let pts = t.points_m();
            let count = pts.len().min(MAX_WAYPOINTS);
            let mut points_m = [[0.0; 2]; MAX_WAYPOINTS];
            points_m[..count].copy_from_slice(&pts[..count]);
            DaemonCommand::Trajectory { points_m, count }
        }
        Command::Controller(code) => DaemonCommand::Controller(match code {
            ControllerCode::Lqr => ControllerKind::Lqr,
            ControllerCode::Siso => ControllerKind::Siso,
            ControllerCode::Mpc => ControllerKind::Mpc,
            ControllerCode::None => ControllerKind::None,
        }),
    }
}

/// The telemetry sample of a tick.
pub fn sample(r: &LoopRecord) -> TelemetrySample {
    let mut s = TelemetrySample {
        t_ns: r.t_ns,
        tick: r.tick,
        mode: super::telemetry_port::telemetry_mode(r.mode).code(),
        controller: controller_code(r.controller).code(),
        slip: super::telemetry_port::slip_code(r.slip.as_ref()).code(),
        estimate: r.output.estimate.into(),
        reference: r.reference.state.into(),
        tau_virtual_nm: r.output.tau_virtual_nm.into(),
        wheel_command_nm: r.command_nm.into(),
        ramp: r.ramp,
        wake_latency_ns: r.timing.wake_latency_ns,
        compute_ns: r.timing.compute_ns,
        overruns: r.timing.overruns,
        log_dropped: r.log_dropped,
        ..TelemetrySample::ZERO
    };
    set_fault(&mut s, r.fault.as_ref());
    s
}

impl TelemetrySink for LoopTelemetry {
    fn publish(&mut self, record: &LoopRecord) {
        // A full queue drops the sample and counts it (`dropped`).
        self.push(&sample(record));
    }

    fn dropped(&self) -> u64 {
        LoopTelemetry::dropped(self)
    }
}

impl CommandSource for LoopCommands {
    fn poll(&mut self) -> Option<(u64, DaemonCommand)> {
        LoopCommands::poll(self).map(|p| (p.id.0, daemon_command(&p.command)))
    }

    fn answer(&mut self, id: u64, verdict: Verdict, tick: u64) {
        let v = match verdict {
            Verdict::Accepted => BridgeVerdict::Accepted,
            Verdict::Refused(why) => BridgeVerdict::Refused(why),
        };
        // The queue holds as many answers as commands can be pending: a
        // full one would be a bug of ours, and the bridge then refuses the
        // command itself after its timeout.
        let _ = LoopCommands::answer(self, CommandId(id), tick, v);
    }
}
