//! The scenarios of `bbr sim`: initial state, references, disturbances and
//! how long they run.

use bbr_core::control::Reference;
use bbr_core::reference::{PlanarMotionProfile, ReferenceError, ReferenceLimits};
use bbr_plant::model3d::ExternalForce;
use bbr_plant::model3d::State;
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;

/// The scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioKind {
    /// An inverse step in pitch and then a move to (3, 1) (the default).
    Demo,
    /// 10° of pitch at t = 0 (footnote 3), station keeping at (0, 0).
    InverseStep,
    /// The 0.5 Hz sinusoid on the measured roll angle (Sec. 4.3.4).
    Disturbance,
    /// A move from (0, 0) to `--to` through the reference generator.
    Move,
    /// A circle of 1 m radius in 10 s, as a timed reference.
    Circle,
    /// A figure eight (1 m lobes, 16 s), as a timed reference.
    FigureEight,
    /// A push: 30 N for 0.1 s at 0.6 m on the body, at t = 1 s.
    Push,
    /// Station keeping at (0, 0).
    Station,
}

impl ScenarioKind {
    /// The name used on the command line and in the summary.
    pub fn name(self) -> &'static str {
        match self {
            ScenarioKind::Demo => "demo",
            ScenarioKind::InverseStep => "inverse-step",
            ScenarioKind::Disturbance => "disturbance",
            ScenarioKind::Move => "move",
            ScenarioKind::Circle => "circle",
            ScenarioKind::FigureEight => "figure-eight",
            ScenarioKind::Push => "push",
            ScenarioKind::Station => "station",
        }
    }

    /// The default duration \[s\].
    pub fn default_duration_s(self) -> f64 {
        match self {
            ScenarioKind::Demo => 12.0,
            ScenarioKind::InverseStep | ScenarioKind::Push => 6.0,
            ScenarioKind::Disturbance => 5.0,
            ScenarioKind::Move => 10.0,
            ScenarioKind::Circle => 20.0,
            ScenarioKind::FigureEight => 32.0,
            ScenarioKind::Station => 30.0,
        }
    }
}

/// The inverse step's initial pitch \[rad\].
pub const INVERSE_STEP_RAD: f64 = 10.0 * PI / 180.0;
/// When the demo's move starts \[s\].
pub const DEMO_MOVE_START_S: f64 = 4.0;
const PUSH_START_S: f64 = 1.0;
const PUSH_DURATION_S: f64 = 0.1;
const PUSH_FORCE_N: f64 = 30.0;
const PUSH_HEIGHT_M: f64 = 0.6;
const CIRCLE_RADIUS_M: f64 = 1.0;
const CIRCLE_PERIOD_S: f64 = 10.0;
const EIGHT_PERIOD_S: f64 = 16.0;

/// A scenario with its settings.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Which one.
    pub kind: ScenarioKind,
    /// How long it runs \[s\].
    pub duration_s: f64,
    /// The move's set point (x, y) \[m\].
    pub target_m: [f64; 2],
    /// The roll disturbance's amplitude \[rad\].
    pub amplitude_rad: f64,
    /// A constant torque added on every wheel's applied torque \[N m\].
    pub torque_offset_nm: Vector3<f64>,
    /// The heading the move turns to, along the move \[rad\] (0: keep it).
    pub yaw_target_rad: f64,
    /// The inverse step's (and the demo's) initial pitch ψx \[rad\]
    /// (default [`INVERSE_STEP_RAD`]).
    pub initial_tilt_rad: f64,
    /// The body's initial rates ψ̇x, ψ̇y, ψ̇z \[rad/s\] (default none; an
    /// analysis excites every mode with them).
    pub initial_rates_rad_s: [f64; 3],
    /// A test signal on the virtual torques (`--excite`; default none).
    pub excitation: Option<bbr_core::excitation::Excitation>,
    profile: Option<PlanarMotionProfile>,
    move_start_s: f64,
}

impl Scenario {
    /// The scenario `kind`; `duration_s` defaults per scenario, `target_m`
    /// to (3, 1), `amplitude_deg` to 5°.
    pub fn new(
        kind: ScenarioKind,
        duration_s: Option<f64>,
        target_m: Option<[f64; 2]>,
        amplitude_deg: Option<f64>,
        limits: &ReferenceLimits,
    ) -> Result<Self, ReferenceError> {
        let target_m = target_m.unwrap_or([3.0, 1.0]);
        let profile = match kind {
            ScenarioKind::Move | ScenarioKind::Demo => {
                Some(PlanarMotionProfile::plan([0.0, 0.0], target_m, limits)?)
            }
            _ => None,
        };
        Ok(Self {
            kind,
            duration_s: duration_s.unwrap_or(kind.default_duration_s()),
            target_m,
            amplitude_rad: amplitude_deg.unwrap_or(5.0).to_radians(),
            torque_offset_nm: Vector3::zeros(),
            yaw_target_rad: 0.0,
            initial_tilt_rad: INVERSE_STEP_RAD,
            initial_rates_rad_s: [0.0; 3],
            excitation: None,
            profile,
            move_start_s: if kind == ScenarioKind::Demo {
                DEMO_MOVE_START_S
            } else {
                0.0
            },
        })
    }

    /// The robot's initial state.
    pub fn initial_state(&self) -> State {
        let mut x = State::zeros();
        if matches!(self.kind, ScenarioKind::InverseStep | ScenarioKind::Demo) {
            x[2] = self.initial_tilt_rad;
        }
        for (i, w) in self.initial_rates_rad_s.iter().enumerate() {
            x[7 + i] = *w;
        }
        x
    }

    /// The set point the run is judged against, if it moves.
    pub fn setpoint_m(&self) -> Option<[f64; 2]> {
        match self.kind {
            ScenarioKind::Move | ScenarioKind::Demo => Some(self.target_m),
            ScenarioKind::Circle | ScenarioKind::FigureEight => None,
            _ => Some([0.0, 0.0]),
        }
    }

    /// When the move starts, for the position's settling time \[s\].
    pub fn move_start_s(&self) -> Option<f64> {
        self.profile.as_ref().map(|_| self.move_start_s)
    }

    /// The reference at `t_s`.
    pub fn reference(&self, t_s: f64) -> Reference {
        let mut r = Reference::default();
        let mut set = |p: [f64; 2], v: [f64; 2], a: [f64; 2]| {
            r.state[0] = p[0];
            r.state[1] = p[1];
            r.state[5] = v[0];
            r.state[6] = v[1];
            r.accel_m_s2 = a;
        };
        match self.kind {
            ScenarioKind::Move | ScenarioKind::Demo => {
                if let Some(p) = &self.profile {
                    let tau = (t_s - self.move_start_s).max(0.0);
                    let s = p.sample(tau);
                    set(
                        [s[0].position_m, s[1].position_m],
                        [s[0].velocity_m_s, s[1].velocity_m_s],
                        [s[0].acceleration_m_s2, s[1].acceleration_m_s2],
                    );
                    // The heading turns in proportion to the distance covered.
                    let along = p.along();
                    let d = along.target_m() - along.start_m();
                    if self.yaw_target_rad != 0.0 && d > 0.0 {
                        let a = if tau >= along.duration_s() {
                            along.target_m()
                        } else {
                            along.sample(tau).position_m
                        };
                        let v = if tau >= along.duration_s() {
                            0.0
                        } else {
                            along.sample(tau).velocity_m_s
                        };
                        r.state[4] = self.yaw_target_rad * (a - along.start_m()) / d;
                        r.state[9] = self.yaw_target_rad * v / d;
                    }
                }
            }
            ScenarioKind::Circle => {
                let w = 2.0 * PI / CIRCLE_PERIOD_S;
                let (s, c) = (w * t_s).sin_cos();
                let rr = CIRCLE_RADIUS_M;
                set(
                    [rr * s, rr * (1.0 - c)],
                    [rr * w * c, rr * w * s],
                    [-rr * w * w * s, rr * w * w * c],
                );
            }
            ScenarioKind::FigureEight => {
                // x = r sin(wt), y = r/2 sin(2wt): a lemniscate of Gerono.
                let w = 2.0 * PI / EIGHT_PERIOD_S;
                let rr = CIRCLE_RADIUS_M;
                let (s1, c1) = (w * t_s).sin_cos();
                let (s2, c2) = (2.0 * w * t_s).sin_cos();
                set(
                    [rr * s1, 0.5 * rr * s2],
                    [rr * w * c1, rr * w * c2],
                    [-rr * w * w * s1, -2.0 * rr * w * w * s2],
                );
            }
            _ => {}
        }
        r
    }

    /// The offset on the measured state at `t_s` (the roll disturbance).
    pub fn measurement_offset(&self, t_s: f64) -> bbr_core::control::StateVector {
        let mut d = bbr_core::control::StateVector::zeros();
        if self.kind == ScenarioKind::Disturbance {
            d[3] = self.amplitude_rad * (2.0 * PI * 0.5 * t_s).sin();
        }
        d
    }

    /// The push acting over the tick starting at `t_s`.
    pub fn push(&self, t_s: f64) -> ExternalForce {
        if self.kind == ScenarioKind::Push
            && (PUSH_START_S..PUSH_START_S + PUSH_DURATION_S).contains(&t_s)
        {
            ExternalForce {
                force_world_n: Vector3::new(PUSH_FORCE_N, 0.0, 0.0),
                height_m: PUSH_HEIGHT_M,
            }
        } else {
            ExternalForce::default()
        }
    }
}
