//! The samples identification uses, taken from a log's records: the ticks
//! in which the robot balanced with its torques fully ramped in, in
//! contiguous runs (a gap, a fault or a stale IMU ends a run).

use crate::error::IdentifyError;
use bbr_robot::loop_record::LoopRecord;
use bbr_robot::safety::Mode;
use nalgebra::Vector3;

/// One tick's readings and commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The tick's time on the loop's clock \[ns\].
    pub t_ns: u64,
    /// The tick's mean gyro reading (board frame) \[rad/s\].
    pub gyro_rad_s: Vector3<f64>,
    /// The accelerometer's specific force (board frame) \[m/s²\].
    pub accel_m_s2: Vector3<f64>,
    /// The wheel angles from the encoders \[rad\].
    pub wheel_angle_rad: Vector3<f64>,
    /// The wheel torques commanded after the safety state machine \[N m\].
    pub command_nm: Vector3<f64>,
    /// The test signal on the virtual torques \[N m\].
    pub excitation_nm: Vector3<f64>,
    /// The daemon's estimate (to start the predictor from).
    pub estimate: [f64; 10],
}

/// A run of consecutive balancing ticks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Segment {
    /// The samples, one per tick.
    pub samples: Vec<Sample>,
}

impl Segment {
    /// Its length \[s\] at `rate_hz`.
    pub fn duration_s(&self, rate_hz: f64) -> f64 {
        self.samples.len() as f64 / rate_hz
    }
}

/// What a log gave: its balancing runs and what ended them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogData {
    /// The runs, in time order.
    pub segments: Vec<Segment>,
    /// Ticks read in all.
    pub ticks: u64,
    /// The first fault met: its time \[s\] and reason, if any.
    pub fault: Option<(f64, String)>,
}

/// Ticks at the end of a run (before a fault or a stop) that are dropped:
/// what led to the fault is not the model's regime \[s\].
pub const DROP_BEFORE_END_S: f64 = 0.5;

/// A builder fed record by record (as [`bbr_log::LogFile::for_each_record`]
/// gives them).
#[derive(Debug, Default)]
pub struct LogDataBuilder {
    data: LogData,
    current: Segment,
    last_tick: Option<u64>,
    rate_hz: f64,
}

impl LogDataBuilder {
    /// A builder for a loop at `rate_hz`.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            ..Self::default()
        }
    }

    /// Takes one record.
    pub fn add(&mut self, r: &LoopRecord) {
        self.data.ticks += 1;
        if r.mode == Mode::Fault && self.data.fault.is_none() {
            let why = r
                .fault
                .map_or_else(|| "fault".to_string(), |f| f.to_string());
            self.data.fault = Some((r.t_ns as f64 * 1e-9, why));
        }
        let f = &r.frame;
        let usable = r.mode == Mode::Balancing
            && r.ramp >= 1.0
            && !r.output.non_finite
            && f.gyro_count > 0
            && self
                .last_tick
                .is_none_or(|t| r.tick == t + 1 || self.current.samples.is_empty());
        if !usable {
            self.close(true);
            self.last_tick = Some(r.tick);
            return;
        }
        let n = f.gyro_count.min(f.gyro_rad_s.len());
        let gyro = f.gyro_rad_s[..n].iter().sum::<Vector3<f64>>() / n as f64;
        let mut estimate = [0.0; 10];
        estimate.copy_from_slice(r.output.estimate.as_slice());
        let sample = Sample {
            t_ns: r.t_ns,
            gyro_rad_s: gyro,
            accel_m_s2: f.accel_m_s2,
            wheel_angle_rad: f.wheel_angle_rad,
            command_nm: r.command_nm,
            excitation_nm: r.output.excitation_nm,
            estimate,
        };
        let finite = [
            sample.gyro_rad_s,
            sample.accel_m_s2,
            sample.wheel_angle_rad,
            sample.command_nm,
            sample.excitation_nm,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            self.close(true);
        } else {
            self.current.samples.push(sample);
        }
        self.last_tick = Some(r.tick);
    }

    /// Ends the current run; `trim` drops its last [`DROP_BEFORE_END_S`].
    fn close(&mut self, trim: bool) {
        let mut seg = std::mem::take(&mut self.current);
        if trim {
            let drop = (DROP_BEFORE_END_S * self.rate_hz).round() as usize;
            let keep = seg.samples.len().saturating_sub(drop);
            seg.samples.truncate(keep);
        }
        if seg.samples.len() > 1 {
            self.data.segments.push(seg);
        }
    }

    /// The data.
    pub fn finish(mut self) -> LogData {
        self.close(false);
        self.data
    }
}

/// Reads `path`'s balancing runs.
pub fn read_log(log: &bbr_log::LogFile) -> Result<LogData, IdentifyError> {
    let mut b = LogDataBuilder::new(log.header().loop_rate_hz);
    log.for_each_record(|r| b.add(r))
        .map_err(|e| IdentifyError::Log {
            path: log.path().to_path_buf(),
            message: e.to_string(),
        })?;
    Ok(b.finish())
}
