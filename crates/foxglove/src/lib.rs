//! The robot in Foxglove's well-known schemas (issue 17), built from one
//! tick of the loop: what the MCAP log writes and what `bbr foxglove`
//! serves live carry the same topics, so one layout works on both.
//!
//! | topic | schema | what |
//! | --- | --- | --- |
//! | [`TOPIC_TRANSFORMS`] `/tf` | `foxglove.FrameTransforms` | every tick: `world → ball → body` from the estimate, `world → true_ball → true_body` from the true state when the robot is simulated, and `body → wheel_1..3` |
//! | [`TOPIC_SCENE`] `/scene` | `foxglove.SceneUpdate` | the ball (a sphere), the body (the two cuboids of Sec. 2.7.2) and the wheels (cylinders), drawn in the estimate's frames, the true robot translucent in its own; the reference: its target and its path so far |
//! | [`TOPIC_LOG`] `/log` | `foxglove.Log` | a line for every command taken (accepted or refused), mode change, fault and controller change, and for each slip the detector finds (a warning at its start, an entry at its end), at its tick |
//!
//! The body is drawn as the model sees it: its frame at the ball's centre,
//! `world_from_body` = Rz(ψz) Ry(ψy) Rx(−ψx) (`bbr_plant::kinematics`), the
//! lower part (height h₂) from the top of the ball, the upper part (h₁)
//! above it; each wheel at its contact point's direction (α from the top,
//! azimuth β_i), r_S + r_W from the centre, its axis d_i = r_Wi × u_Wi.
//! The cuboids are the thesis's mass model, not a CAD drawing.

use bbr_plant::RobotConfig;
use bbr_plant::kinematics::Frames;
use bbr_plant::torque::{wheel_axes_body, wheel_azimuths_rad};
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log,
    Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

pub use foxglove::messages::log::Level;

/// The transforms' topic.
pub const TOPIC_TRANSFORMS: &str = "/tf";
/// The scene's topic.
pub const TOPIC_SCENE: &str = "/scene";
/// The log entries' topic.
pub const TOPIC_LOG: &str = "/log";
/// The fixed frame.
pub const FRAME_WORLD: &str = "world";
/// The ball's centre, from the estimate.
pub const FRAME_BALL: &str = "ball";
/// The body (origin at the ball's centre), from the estimate.
pub const FRAME_BODY: &str = "body";
/// The ball's centre, from the true state (simulated robots).
pub const FRAME_TRUE_BALL: &str = "true_ball";
/// The body, from the true state (simulated robots).
pub const FRAME_TRUE_BODY: &str = "true_body";
/// The wheels' frames (children of the body).
pub const FRAME_WHEELS: [&str; 3] = ["wheel_1", "wheel_2", "wheel_3"];
/// The reference path keeps at most this many points (one per
/// [`TRAIL_PERIOD_NS`]).
pub const TRAIL_POINTS: usize = 600;
/// The spacing of the reference path's points \[ns\] (0.2 s).
pub const TRAIL_PERIOD_NS: u64 = 200_000_000;

/// The robot's dimensions, from the config's `[robot]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// The ball's radius \[m\].
    pub r_s_m: f64,
    /// The lower part's height h₂ \[m\].
    pub h2_m: f64,
    /// The upper part's height h₁ \[m\].
    pub h1_m: f64,
    /// The body's width (and depth) \[m\].
    pub w_b_m: f64,
    /// The omni-wheels' radius \[m\].
    pub r_w_m: f64,
    /// The contact angle from the top of the ball \[rad\].
    pub alpha_rad: f64,
    /// The first wheel's azimuth \[rad\].
    pub beta_rad: f64,
}

impl Geometry {
    /// The dimensions of `robot`.
    pub fn of(robot: &RobotConfig) -> Self {
        Self {
            r_s_m: robot.r_s_m,
            h2_m: robot.h2_m,
            h1_m: robot.h1_m,
            w_b_m: robot.w_b_m,
            r_w_m: robot.r_w_m,
            alpha_rad: robot.alpha_deg.to_radians(),
            beta_rad: robot.beta_deg.to_radians(),
        }
    }
}

/// What the view needs of one tick. States are bbr's ten
/// `(x_S, y_S, ψx, ψy, ψz, ẋ_S, ẏ_S, ψ̇x, ψ̇y, ψ̇z)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickView<'a> {
    /// The tick's time on the loop's clock \[ns\].
    pub t_ns: u64,
    /// The estimate.
    pub estimate: &'a [f64; 10],
    /// The true state, on a simulated robot.
    pub truth: Option<&'a [f64; 10]>,
    /// The reference.
    pub reference: &'a [f64; 10],
    /// The safety mode's name.
    pub mode: &'a str,
    /// The fault's reason in words, in fault.
    pub fault: Option<&'a str>,
    /// The controller's name.
    pub controller: &'a str,
    /// The last command taken since the tick before: its name and whether
    /// it was accepted.
    pub command: Option<(&'a str, bool)>,
    /// The slip detector's finding this tick, in words (a warning when it
    /// starts, an entry when the wheels roll again).
    pub slip: Option<&'a str>,
}

/// One message of the view.
#[derive(Debug, Clone, PartialEq)]
pub enum ViewMessage {
    /// On [`TOPIC_TRANSFORMS`].
    Transforms(FrameTransforms),
    /// On [`TOPIC_SCENE`].
    Scene(SceneUpdate),
    /// On [`TOPIC_LOG`].
    Log(Log),
}

impl ViewMessage {
    /// The message's topic.
    pub fn topic(&self) -> &'static str {
        match self {
            Self::Transforms(_) => TOPIC_TRANSFORMS,
            Self::Scene(_) => TOPIC_SCENE,
            Self::Log(_) => TOPIC_LOG,
        }
    }

    /// The message's protobuf encoding (its schema: [`schema_of`]).
    pub fn encode_to_vec(&self) -> Vec<u8> {
        match self {
            Self::Transforms(m) => prost::Message::encode_to_vec(m),
            Self::Scene(m) => prost::Message::encode_to_vec(m),
            Self::Log(m) => prost::Message::encode_to_vec(m),
        }
    }
}

/// The schema of `topic`'s messages: its name (`foxglove.FrameTransforms`,
/// …), its encoding (`protobuf`) and its data (a FileDescriptorSet); the
/// messages' encoding is `protobuf`.
pub fn schema_of(topic: &str) -> Option<foxglove::Schema> {
    use foxglove::Encode;
    match topic {
        TOPIC_TRANSFORMS => FrameTransforms::get_schema(),
        TOPIC_SCENE => SceneUpdate::get_schema(),
        TOPIC_LOG => Log::get_schema(),
        _ => None,
    }
}

/// The view's three topics, in the order a log adds their channels.
pub const TOPICS: [&str; 3] = [TOPIC_TRANSFORMS, TOPIC_SCENE, TOPIC_LOG];

/// The message encoding of every topic of the view.
pub const MESSAGE_ENCODING: &str = "protobuf";

/// Foxglove's timestamp of `t_ns`.
pub fn timestamp(t_ns: u64) -> Timestamp {
    let sec = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

fn vector(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn quaternion(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// `world_from_body` of a state's angles (`bbr_plant::kinematics::Frames`).
pub fn world_from_body(state: &[f64; 10]) -> Matrix3<f64> {
    Frames::new(state[2], state[3], state[4]).world_from_body
}

/// The transforms of one tick: the estimate's ball and body, the true ones
/// when given, and the wheels on the body.
pub fn frame_transforms(g: &Geometry, view: &TickView<'_>) -> FrameTransforms {
    let ts = Some(timestamp(view.t_ns));
    let tf = |parent: &str, child: &str, t: Vector3, r: Quaternion| FrameTransform {
        timestamp: ts,
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(t),
        rotation: Some(r),
    };
    let mut transforms = Vec::with_capacity(7);
    let mut robot = |state: &[f64; 10], ball: &str, body: &str| {
        transforms.push(tf(
            FRAME_WORLD,
            ball,
            vector(state[0], state[1], g.r_s_m),
            IDENTITY,
        ));
        transforms.push(tf(
            ball,
            body,
            vector(0.0, 0.0, 0.0),
            quaternion(&world_from_body(state)),
        ));
    };
    robot(view.estimate, FRAME_BALL, FRAME_BODY);
    if let Some(truth) = view.truth {
        robot(truth, FRAME_TRUE_BALL, FRAME_TRUE_BODY);
    }
    for (i, (centre, axis)) in wheel_poses(g).into_iter().enumerate() {
        transforms.push(tf(FRAME_BODY, FRAME_WHEELS[i], centre, axis));
    }
    FrameTransforms { transforms }
}

/// Each wheel's centre in the body frame and the rotation that takes z to
/// its axis.
fn wheel_poses(g: &Geometry) -> [(Vector3, Quaternion); 3] {
    let (sa, ca) = g.alpha_rad.sin_cos();
    let azimuths = wheel_azimuths_rad(g.beta_rad);
    let axes = wheel_axes_body(g.r_s_m, g.alpha_rad, g.beta_rad);
    std::array::from_fn(|i| {
        let (sb, cb) = azimuths[i].sin_cos();
        let d = g.r_s_m + g.r_w_m;
        let centre = vector(d * sa * cb, d * sa * sb, d * ca);
        let axis = axes[i].normalize();
        let q = UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), &axis)
            .unwrap_or_else(UnitQuaternion::identity);
        (
            centre,
            Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        )
    })
}

fn pose(x: f64, y: f64, z: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(vector(x, y, z)),
        orientation: Some(IDENTITY),
    })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// The robot's entities in `ball` and `body` frames, `alpha` their opacity.
fn robot_entities(
    g: &Geometry,
    t_ns: u64,
    id: &str,
    ball: &str,
    body: &str,
    alpha: f64,
) -> [SceneEntity; 2] {
    let ts = Some(timestamp(t_ns));
    let ball_entity = SceneEntity {
        timestamp: ts,
        frame_id: ball.to_string(),
        id: format!("{id}ball"),
        frame_locked: true,
        spheres: vec![SpherePrimitive {
            pose: pose(0.0, 0.0, 0.0),
            size: Some(vector(2.0 * g.r_s_m, 2.0 * g.r_s_m, 2.0 * g.r_s_m)),
            color: color(0.9, 0.45, 0.1, alpha),
        }],
        ..Default::default()
    };
    let lower_z = g.r_s_m + 0.5 * g.h2_m;
    let upper_z = g.r_s_m + g.h2_m + 0.5 * g.h1_m;
    let wheels = wheel_poses(g).map(|(centre, axis)| CylinderPrimitive {
        pose: Some(Pose {
            position: Some(centre),
            orientation: Some(axis),
        }),
        size: Some(vector(2.0 * g.r_w_m, 2.0 * g.r_w_m, 0.4 * g.r_w_m)),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(0.2, 0.2, 0.2, alpha),
    });
    let body_entity = SceneEntity {
        timestamp: ts,
        frame_id: body.to_string(),
        id: format!("{id}body"),
        frame_locked: true,
        cubes: vec![
            CubePrimitive {
                pose: pose(0.0, 0.0, lower_z),
                size: Some(vector(g.w_b_m, g.w_b_m, g.h2_m)),
                color: color(0.35, 0.35, 0.4, alpha),
            },
            CubePrimitive {
                pose: pose(0.0, 0.0, upper_z),
                size: Some(vector(g.w_b_m, g.w_b_m, g.h1_m)),
                color: color(0.2, 0.45, 0.8, alpha),
            },
        ],
        cylinders: wheels.to_vec(),
        ..Default::default()
    };
    [ball_entity, body_entity]
}

/// The robot's scene: drawn in the estimate's frames, and translucent in
/// the true frames when `with_truth`.
pub fn robot_scene(g: &Geometry, t_ns: u64, with_truth: bool) -> SceneUpdate {
    let mut entities = robot_entities(g, t_ns, "", FRAME_BALL, FRAME_BODY, 1.0).to_vec();
    if with_truth {
        entities.extend(robot_entities(
            g,
            t_ns,
            "true_",
            FRAME_TRUE_BALL,
            FRAME_TRUE_BODY,
            0.3,
        ));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// The reference's scene: a marker at its position on the floor and its
/// path so far (`trail`, positions \[m\]).
pub fn reference_scene(t_ns: u64, reference: &[f64; 10], trail: &[[f64; 2]]) -> SceneUpdate {
    let ts = Some(timestamp(t_ns));
    let target = SceneEntity {
        timestamp: ts,
        frame_id: FRAME_WORLD.to_string(),
        id: "reference".to_string(),
        cylinders: vec![CylinderPrimitive {
            pose: pose(reference[0], reference[1], 0.005),
            size: Some(vector(0.12, 0.12, 0.01)),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: color(0.1, 0.7, 0.2, 0.8),
        }],
        lines: vec![LinePrimitive {
            r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
            pose: pose(0.0, 0.0, 0.0),
            thickness: 0.01,
            scale_invariant: false,
            points: trail
                .iter()
                .map(|p| Point3 {
                    x: p[0],
                    y: p[1],
                    z: 0.002,
                })
                .collect(),
            color: color(0.1, 0.7, 0.2, 1.0),
            colors: Vec::new(),
            indices: Vec::new(),
        }],
        ..Default::default()
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![target],
    }
}

/// A log entry at `t_ns`.
pub fn log_entry(t_ns: u64, level: Level, message: String) -> Log {
    Log {
        timestamp: Some(timestamp(t_ns)),
        level: level as i32,
        message,
        name: "bbr".to_string(),
        file: String::new(),
        line: 0,
    }
}

/// The view of a run, tick by tick: the transforms every tick, the robot's
/// scene at the first tick (and again when the true state appears or
/// goes), the reference's scene when its path grows, a log entry on every
/// change of mode, fault or controller. One per log writer, one per live
/// server.
#[derive(Debug, Clone)]
pub struct View {
    geometry: Geometry,
    scene_sent: Option<bool>,
    mode: String,
    fault: Option<String>,
    controller: String,
    slipping: bool,
    trail: Vec<[f64; 2]>,
    trail_due_ns: u64,
}

impl View {
    /// A view of the robot `geometry`.
    pub fn new(geometry: Geometry) -> Self {
        Self {
            geometry,
            scene_sent: None,
            mode: String::new(),
            fault: None,
            controller: String::new(),
            slipping: false,
            trail: Vec::new(),
            trail_due_ns: 0,
        }
    }

    /// The messages of one tick, in order, to `emit`.
    pub fn tick<E>(
        &mut self,
        view: &TickView<'_>,
        mut emit: impl FnMut(ViewMessage) -> Result<(), E>,
    ) -> Result<(), E> {
        let with_truth = view.truth.is_some();
        if self.scene_sent != Some(with_truth) {
            self.scene_sent = Some(with_truth);
            emit(ViewMessage::Scene(robot_scene(
                &self.geometry,
                view.t_ns,
                with_truth,
            )))?;
        }
        emit(ViewMessage::Transforms(frame_transforms(
            &self.geometry,
            view,
        )))?;
        if view.t_ns >= self.trail_due_ns {
            self.trail_due_ns = view.t_ns.saturating_add(TRAIL_PERIOD_NS);
            let p = [view.reference[0], view.reference[1]];
            if self.trail.last() != Some(&p) && p.iter().all(|v| v.is_finite()) {
                if self.trail.len() == TRAIL_POINTS {
                    self.trail.remove(0);
                }
                self.trail.push(p);
                emit(ViewMessage::Scene(reference_scene(
                    view.t_ns,
                    view.reference,
                    &self.trail,
                )))?;
            }
        }
        if let Some((name, accepted)) = view.command {
            let (level, verdict) = if accepted {
                (Level::Info, "accepted")
            } else {
                (Level::Warning, "refused")
            };
            emit(ViewMessage::Log(log_entry(
                view.t_ns,
                level,
                format!("command {name}: {verdict}"),
            )))?;
        }
        match (view.slip, self.slipping) {
            (Some(what), false) => emit(ViewMessage::Log(log_entry(
                view.t_ns,
                Level::Warning,
                format!("slip: {what}"),
            )))?,
            (None, true) => emit(ViewMessage::Log(log_entry(
                view.t_ns,
                Level::Info,
                "slip ended: the wheels roll".to_string(),
            )))?,
            _ => {}
        }
        self.slipping = view.slip.is_some();
        if view.controller != self.controller {
            let first = self.controller.is_empty();
            self.controller = view.controller.to_string();
            let text = if first {
                format!("controller {}", view.controller)
            } else {
                format!("controller switched to {}", view.controller)
            };
            emit(ViewMessage::Log(log_entry(view.t_ns, Level::Info, text)))?;
        }
        if view.mode != self.mode {
            self.mode = view.mode.to_string();
            let level = if view.fault.is_some() {
                Level::Error
            } else {
                Level::Info
            };
            let text = match view.fault {
                Some(why) => format!("mode {}: {why}", view.mode),
                None => format!("mode {}", view.mode),
            };
            emit(ViewMessage::Log(log_entry(view.t_ns, level, text)))?;
            self.fault = view.fault.map(str::to_string);
        } else if view.fault != self.fault.as_deref() {
            // A new reason while in fault.
            self.fault = view.fault.map(str::to_string);
            if let Some(why) = view.fault {
                emit(ViewMessage::Log(log_entry(
                    view.t_ns,
                    Level::Error,
                    format!("fault: {why}"),
                )))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> Geometry {
        Geometry {
            r_s_m: 0.115,
            h2_m: 0.14,
            h1_m: 0.66,
            w_b_m: 0.2,
            r_w_m: 0.05,
            alpha_rad: 45f64.to_radians(),
            beta_rad: 0.0,
        }
    }

    fn rotate(q: &Quaternion, v: nalgebra::Vector3<f64>) -> nalgebra::Vector3<f64> {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)) * v
    }

    /// The quaternion of the body's transform takes the body's z axis to
    /// the model's `n` (`world_from_body` e_z) at any angles.
    #[test]
    fn the_body_transform_is_the_model_s_orientation() {
        let mut x = [0.0; 10];
        x[0] = 1.5;
        x[1] = -0.25;
        x[2] = 0.2;
        x[3] = -0.1;
        x[4] = 0.7;
        let view = TickView {
            t_ns: 2_500_000_000,
            estimate: &x,
            truth: None,
            reference: &[0.0; 10],
            mode: "balancing",
            fault: None,
            controller: "lqr",
            command: None,
            slip: None,
        };
        let tf = frame_transforms(&geometry(), &view);
        assert_eq!(tf.transforms.len(), 5);
        let ball = &tf.transforms[0];
        assert_eq!(ball.child_frame_id, "ball");
        let t = ball.translation.unwrap();
        assert_eq!([t.x, t.y, t.z], [1.5, -0.25, 0.115]);
        let body = &tf.transforms[1];
        let n = rotate(&body.rotation.unwrap(), nalgebra::Vector3::z());
        let want = Frames::new(0.2, -0.1, 0.7).n;
        assert!((n - want).norm() < 1e-12, "{n} vs {want}");
        assert_eq!(body.timestamp.unwrap().total_nanos(), 2_500_000_000);
    }

    /// A slip is a warning when it starts and an entry when it ends, not a
    /// line a tick.
    #[test]
    fn a_slip_is_logged_when_it_starts_and_when_it_ends() {
        let mut v = View::new(geometry());
        let x = [0.0; 10];
        let mut lines = Vec::new();
        for (k, slip) in [
            None,
            Some("wheel 2 spins up at 812 rad/s^2"),
            Some("wheel 2 spins up at 900 rad/s^2"),
            None,
            None,
        ]
        .into_iter()
        .enumerate()
        {
            v.tick::<()>(
                &TickView {
                    t_ns: k as u64 * 5_000_000,
                    estimate: &x,
                    truth: None,
                    reference: &x,
                    mode: "balancing",
                    fault: None,
                    controller: "lqr",
                    command: None,
                    slip,
                },
                |m| {
                    if let ViewMessage::Log(l) = m {
                        lines.push((k, l.level, l.message));
                    }
                    Ok(())
                },
            )
            .unwrap();
        }
        let slips: Vec<_> = lines.iter().filter(|l| l.2.starts_with("slip")).collect();
        assert_eq!(slips.len(), 2, "{lines:?}");
        assert_eq!(slips[0].0, 1);
        assert_eq!(slips[0].1, Level::Warning as i32);
        assert_eq!(slips[0].2, "slip: wheel 2 spins up at 812 rad/s^2");
        assert_eq!(
            (slips[1].0, slips[1].2.as_str()),
            (3, "slip ended: the wheels roll")
        );
    }

    /// Each wheel touches the ball: its centre r_S + r_W from the ball's
    /// centre along the contact direction, its axis perpendicular to it.
    #[test]
    fn the_wheels_sit_on_the_ball() {
        let g = geometry();
        for (centre, axis) in wheel_poses(&g) {
            let c = nalgebra::Vector3::new(centre.x, centre.y, centre.z);
            assert!((c.norm() - (g.r_s_m + g.r_w_m)).abs() < 1e-12);
            assert!((c.z / c.norm() - g.alpha_rad.cos()).abs() < 1e-12);
            let a = rotate(&axis, nalgebra::Vector3::z());
            assert!(a.dot(&c).abs() < 1e-12);
        }
    }

    /// The view: the scene once, transforms every tick, a log entry per
    /// change (the fault's at its tick, as an error).
    #[test]
    fn the_view_logs_each_change_once() {
        let mut v = View::new(geometry());
        let x = [0.0; 10];
        let mut out = Vec::new();
        let mut tick = |t_ns: u64, mode: &'static str, fault: Option<&'static str>| {
            let mut got = Vec::new();
            v.tick::<()>(
                &TickView {
                    t_ns,
                    estimate: &x,
                    truth: Some(&x),
                    reference: &x,
                    mode,
                    fault,
                    controller: "lqr",
                    command: None,
                    slip: None,
                },
                |m| {
                    got.push(m);
                    Ok(())
                },
            )
            .unwrap();
            got
        };
        out.push(tick(0, "idle", None));
        out.push(tick(5_000_000, "idle", None));
        out.push(tick(
            10_000_000,
            "fault",
            Some("tilt 21.0 deg beyond the limit of 20.0 deg"),
        ));
        let logs = |ms: &[ViewMessage]| {
            ms.iter()
                .filter_map(|m| match m {
                    ViewMessage::Log(l) => Some((l.level, l.message.clone())),
                    _ => None,
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(
            logs(&out[0]),
            [
                (Level::Info as i32, "controller lqr".to_string()),
                (Level::Info as i32, "mode idle".to_string())
            ]
        );
        assert!(matches!(out[0][0], ViewMessage::Scene(_)));
        assert!(logs(&out[1]).is_empty());
        assert_eq!(out[1].len(), 1, "the transforms alone");
        assert_eq!(
            logs(&out[2]),
            [(
                Level::Error as i32,
                "mode fault: tilt 21.0 deg beyond the limit of 20.0 deg".to_string()
            )]
        );
        // The messages decode with the schema they declare.
        for m in out.iter().flatten() {
            let bytes = m.encode_to_vec();
            let schema = schema_of(m.topic()).unwrap();
            assert_eq!(schema.encoding, "protobuf");
            match m {
                ViewMessage::Transforms(t) => {
                    assert_eq!(schema.name, "foxglove.FrameTransforms");
                    assert_eq!(
                        &<FrameTransforms as prost::Message>::decode(&bytes[..]).unwrap(),
                        t
                    );
                }
                ViewMessage::Scene(s) => {
                    assert_eq!(schema.name, "foxglove.SceneUpdate");
                    assert_eq!(
                        &<SceneUpdate as prost::Message>::decode(&bytes[..]).unwrap(),
                        s
                    );
                }
                ViewMessage::Log(l) => {
                    assert_eq!(schema.name, "foxglove.Log");
                    assert_eq!(&<Log as prost::Message>::decode(&bytes[..]).unwrap(), l);
                }
            }
        }
    }
}
