//! A picture of the robot in 3D from a log (issue 17): the `/scene`
//! primitives (the ball, the body's cuboids, the wheels, the reference's
//! target and path) placed by the `/tf` transforms of the tick nearest a
//! time, drawn as an orthographic view with the painter's algorithm (faces
//! far to near, shaded by their angle to the view). What Foxglove's 3D
//! panel shows of the same log, without Foxglove.

use foxglove::messages::{FrameTransforms, Pose, SceneEntity, SceneUpdate};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use plotters::prelude::*;
use prost::Message as _;
use std::collections::BTreeMap;
use std::path::Path;

/// What one picture draws: the robot's scene, the latest reference scene
/// and the transforms of one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The tick's time on the loop's clock \[s\].
    pub t_s: f64,
    /// The entities to draw.
    pub entities: Vec<SceneEntity>,
    /// The tick's transforms.
    pub transforms: FrameTransforms,
}

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The log could not be read.
    #[error("{path}: {message}")]
    Log {
        /// The log.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The picture could not be drawn.
    #[error("drawing {path}: {message}")]
    Draw {
        /// The picture.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// The scene of `log` at the tick nearest `t_s`.
pub fn snapshot(log: &Path, t_s: f64) -> Result<Snapshot, PictureError> {
    let err = |message: String| PictureError::Log {
        path: log.display().to_string(),
        message,
    };
    let bytes = std::fs::read(log).map_err(|e| err(e.to_string()))?;
    let want_ns = (t_s * 1e9).round() as u64;
    let mut robot: Option<SceneUpdate> = None;
    let mut reference: Option<SceneUpdate> = None;
    let mut best: Option<(u64, FrameTransforms)> = None;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| err(e.to_string()))?;
    for m in stream {
        let m = m.map_err(|e| err(e.to_string()))?;
        let decode = |what: &str| err(format!("a {what} message does not decode"));
        match m.channel.topic.as_str() {
            bbr_foxglove::TOPIC_SCENE => {
                let s = SceneUpdate::decode(&m.data[..]).map_err(|_| decode("/scene"))?;
                let t = s
                    .entities
                    .first()
                    .and_then(|e| e.timestamp)
                    .map_or(0, |t| t.total_nanos());
                let is_reference = s.entities.first().is_some_and(|e| e.id == "reference");
                if is_reference && t <= want_ns {
                    reference = Some(s);
                } else if !is_reference && robot.is_none() {
                    robot = Some(s);
                }
            }
            bbr_foxglove::TOPIC_TRANSFORMS => {
                let tf = FrameTransforms::decode(&m.data[..]).map_err(|_| decode("/tf"))?;
                let t = tf
                    .transforms
                    .first()
                    .and_then(|f| f.timestamp)
                    .map_or(0, |t| t.total_nanos());
                if best
                    .as_ref()
                    .is_none_or(|(b, _)| t.abs_diff(want_ns) < b.abs_diff(want_ns))
                {
                    best = Some((t, tf));
                }
            }
            _ => {}
        }
    }
    let robot = robot.ok_or_else(|| {
        err("no robot scene on /scene (a log of bbr 0.1 before issue 17?)".into())
    })?;
    let (t, transforms) = best.ok_or_else(|| err("no /tf message".into()))?;
    let mut entities = robot.entities;
    entities.extend(reference.map(|r| r.entities).unwrap_or_default());
    Ok(Snapshot {
        t_s: t as f64 * 1e-9,
        entities,
        transforms,
    })
}

/// A rigid transform `world_from_frame`.
#[derive(Debug, Clone, Copy)]
struct Rigid {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Rigid {
    fn apply(&self, v: Vector3<f64>) -> Vector3<f64> {
        self.r * v + self.p
    }

    fn then(&self, local: &Rigid) -> Rigid {
        Rigid {
            r: self.r * local.r,
            p: self.apply(local.p),
        }
    }
}

fn rigid_of_pose(pose: Option<&Pose>) -> Rigid {
    let p = pose.and_then(|p| p.position).unwrap_or_default();
    let q = pose
        .and_then(|p| p.orientation)
        .map_or(UnitQuaternion::identity(), |q| {
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
        });
    Rigid {
        r: q.to_rotation_matrix().into_inner(),
        p: Vector3::new(p.x, p.y, p.z),
    }
}

/// `world_from_frame` for every frame of the transforms.
fn frames(tf: &FrameTransforms) -> BTreeMap<String, Rigid> {
    let mut out = BTreeMap::new();
    out.insert(
        bbr_foxglove::FRAME_WORLD.to_string(),
        Rigid {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        },
    );
    // Parents come before their children in bbr's transforms; a few passes
    // settle any order.
    for _ in 0..4 {
        for t in &tf.transforms {
            if let Some(parent) = out.get(&t.parent_frame_id).copied() {
                let local = rigid_of_pose(Some(&Pose {
                    position: t.translation,
                    orientation: t.rotation,
                }));
                out.insert(t.child_frame_id.clone(), parent.then(&local));
            }
        }
    }
    out
}

/// A face to draw: its corners in the world, its colour.
struct Face {
    corners: Vec<Vector3<f64>>,
    rgba: [f64; 4],
}

fn cuboid_faces(at: &Rigid, size: Vector3<f64>, rgba: [f64; 4]) -> Vec<Face> {
    let h = size / 2.0;
    let corner = |sx: f64, sy: f64, sz: f64| at.apply(Vector3::new(sx * h.x, sy * h.y, sz * h.z));
    let quads = [
        [
            (-1., -1., -1.),
            (1., -1., -1.),
            (1., 1., -1.),
            (-1., 1., -1.),
        ],
        [(-1., -1., 1.), (1., -1., 1.), (1., 1., 1.), (-1., 1., 1.)],
        [
            (-1., -1., -1.),
            (1., -1., -1.),
            (1., -1., 1.),
            (-1., -1., 1.),
        ],
        [(-1., 1., -1.), (1., 1., -1.), (1., 1., 1.), (-1., 1., 1.)],
        [
            (-1., -1., -1.),
            (-1., 1., -1.),
            (-1., 1., 1.),
            (-1., -1., 1.),
        ],
        [(1., -1., -1.), (1., 1., -1.), (1., 1., 1.), (1., -1., 1.)],
    ];
    quads
        .iter()
        .map(|q| Face {
            corners: q.iter().map(|&(x, y, z)| corner(x, y, z)).collect(),
            rgba,
        })
        .collect()
}

fn cylinder_faces(at: &Rigid, size: Vector3<f64>, rgba: [f64; 4]) -> Vec<Face> {
    const SIDES: usize = 16;
    let ring = |z: f64| -> Vec<Vector3<f64>> {
        (0..SIDES)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / SIDES as f64;
                at.apply(Vector3::new(
                    0.5 * size.x * a.cos(),
                    0.5 * size.y * a.sin(),
                    z,
                ))
            })
            .collect()
    };
    let (bottom, top) = (ring(-0.5 * size.z), ring(0.5 * size.z));
    let mut faces: Vec<Face> = (0..SIDES)
        .map(|i| {
            let j = (i + 1) % SIDES;
            Face {
                corners: vec![bottom[i], bottom[j], top[j], top[i]],
                rgba,
            }
        })
        .collect();
    faces.push(Face {
        corners: bottom,
        rgba,
    });
    faces.push(Face { corners: top, rgba });
    faces
}

fn rgba_of(c: Option<&foxglove::messages::Color>) -> [f64; 4] {
    c.map_or([0.5, 0.5, 0.5, 1.0], |c| [c.r, c.g, c.b, c.a])
}

/// Draws `snap` as an SVG of `size_px` at `out`.
pub fn write_svg(snap: &Snapshot, out: &Path, size_px: (u32, u32)) -> Result<(), PictureError> {
    let root = SVGBackend::new(out, size_px).into_drawing_area();
    draw(snap, &root, size_px).map_err(|message| PictureError::Draw {
        path: out.display().to_string(),
        message,
    })
}

/// Draws `snap` as a PNG of `size_px` at `out`.
pub fn write_png(snap: &Snapshot, out: &Path, size_px: (u32, u32)) -> Result<(), PictureError> {
    let err = |message: String| PictureError::Draw {
        path: out.display().to_string(),
        message,
    };
    let (w, h) = size_px;
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size_px).into_drawing_area();
        draw(snap, &root, size_px).map_err(err)?;
    }
    let file = std::fs::File::create(out).map_err(|e| err(e.to_string()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| err(e.to_string()))?;
    writer
        .write_image_data(&rgb)
        .map_err(|e| err(e.to_string()))?;
    writer.finish().map_err(|e| err(e.to_string()))
}

fn draw<DB: DrawingBackend>(
    snap: &Snapshot,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    size_px: (u32, u32),
) -> Result<(), String> {
    let draw_err = |e: &dyn std::fmt::Display| e.to_string();
    crate::plot::register_font().map_err(|e| e.to_string())?;
    let world = frames(&snap.transforms);
    // The camera: orthographic, from the front right, above.
    let d = Vector3::new(1.0, -1.6, 0.9).normalize();
    let right = Vector3::z().cross(&d).normalize();
    let up = d.cross(&right).normalize();
    let mut faces: Vec<Face> = Vec::new();
    let mut spheres: Vec<(Vector3<f64>, f64, [f64; 4])> = Vec::new();
    let mut lines: Vec<(Vec<Vector3<f64>>, [f64; 4])> = Vec::new();
    for e in &snap.entities {
        let Some(frame) = world.get(&e.frame_id) else {
            continue;
        };
        for c in &e.cubes {
            let at = frame.then(&rigid_of_pose(c.pose.as_ref()));
            let s = c.size.unwrap_or_default();
            faces.extend(cuboid_faces(
                &at,
                Vector3::new(s.x, s.y, s.z),
                rgba_of(c.color.as_ref()),
            ));
        }
        for c in &e.cylinders {
            let at = frame.then(&rigid_of_pose(c.pose.as_ref()));
            let s = c.size.unwrap_or_default();
            faces.extend(cylinder_faces(
                &at,
                Vector3::new(s.x, s.y, s.z),
                rgba_of(c.color.as_ref()),
            ));
        }
        for s in &e.spheres {
            let at = frame.then(&rigid_of_pose(s.pose.as_ref()));
            spheres.push((
                at.p,
                0.5 * s.size.unwrap_or_default().x,
                rgba_of(s.color.as_ref()),
            ));
        }
        for l in &e.lines {
            let at = frame.then(&rigid_of_pose(l.pose.as_ref()));
            let pts = l
                .points
                .iter()
                .map(|p| at.apply(Vector3::new(p.x, p.y, p.z)))
                .collect();
            lines.push((pts, rgba_of(l.color.as_ref())));
        }
    }
    // The floor's grid around the ball, 0.25 m spacing, 1 m each way.
    let centre = world
        .get(bbr_foxglove::FRAME_BALL)
        .map_or(Vector3::zeros(), |b| b.p);
    let (cx, cy) = (
        (centre.x * 4.0).round() / 4.0,
        (centre.y * 4.0).round() / 4.0,
    );
    let mut grid = Vec::new();
    for k in -4..=4 {
        let o = f64::from(k) * 0.25;
        grid.push([
            Vector3::new(cx - 1.0, cy + o, 0.0),
            Vector3::new(cx + 1.0, cy + o, 0.0),
        ]);
        grid.push([
            Vector3::new(cx + o, cy - 1.0, 0.0),
            Vector3::new(cx + o, cy + 1.0, 0.0),
        ]);
    }
    // Screen coordinates: fit the robot (1.6 m around the ball) in the picture.
    let (w, h) = (f64::from(size_px.0), f64::from(size_px.1));
    let scale = h / 1.6;
    let origin = centre + Vector3::new(0.0, 0.0, 0.45);
    let project = |p: &Vector3<f64>| -> (i32, i32) {
        let q = p - origin;
        (
            (0.5 * w + scale * q.dot(&right)).round() as i32,
            (0.5 * h - scale * q.dot(&up)).round() as i32,
        )
    };
    let depth = |p: &Vector3<f64>| p.dot(&d);
    root.fill(&WHITE).map_err(|e| draw_err(&e))?;
    for [a, b] in &grid {
        root.draw(&PathElement::new(
            vec![project(a), project(b)],
            RGBColor(220, 220, 220),
        ))
        .map_err(|e| draw_err(&e))?;
    }
    for (pts, c) in &lines {
        let style = ShapeStyle::from(&to_color(c, 1.0)).stroke_width(3);
        root.draw(&PathElement::new(
            pts.iter().map(project).collect::<Vec<_>>(),
            style,
        ))
        .map_err(|e| draw_err(&e))?;
    }
    // Painter's algorithm over faces and spheres together.
    enum Item<'a> {
        Face(&'a Face),
        Sphere(&'a (Vector3<f64>, f64, [f64; 4])),
    }
    let mut items: Vec<(f64, Item<'_>)> = faces
        .iter()
        .map(|f| {
            let mean = f.corners.iter().sum::<Vector3<f64>>() / f.corners.len() as f64;
            (depth(&mean), Item::Face(f))
        })
        .chain(spheres.iter().map(|s| (depth(&s.0), Item::Sphere(s))))
        .collect();
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, item) in items {
        match item {
            Item::Face(f) => {
                let n = (f.corners[1] - f.corners[0])
                    .cross(&(f.corners[2] - f.corners[0]))
                    .try_normalize(1e-12)
                    .unwrap_or(d);
                let shade = 0.55 + 0.45 * n.dot(&d).abs();
                let pts: Vec<(i32, i32)> = f.corners.iter().map(project).collect();
                root.draw(&Polygon::new(
                    pts.clone(),
                    to_color(&f.rgba, shade).filled(),
                ))
                .map_err(|e| draw_err(&e))?;
                let mut outline = pts;
                outline.push(outline[0]);
                root.draw(&PathElement::new(
                    outline,
                    to_color(&[0.1, 0.1, 0.1, f.rgba[3] * 0.5], 1.0),
                ))
                .map_err(|e| draw_err(&e))?;
            }
            Item::Sphere((c, r, rgba)) => {
                let (x, y) = project(c);
                let px = (scale * r).round() as i32;
                root.draw(&Circle::new((x, y), px, to_color(rgba, 0.9).filled()))
                    .map_err(|e| draw_err(&e))?;
                root.draw(&Circle::new(
                    (x, y),
                    px,
                    to_color(&[0.3, 0.15, 0.0, rgba[3]], 1.0),
                ))
                .map_err(|e| draw_err(&e))?;
            }
        }
    }
    let label = format!(
        "t = {:.2} s (the estimate solid, the true robot translucent)",
        snap.t_s
    );
    root.draw(&Text::new(
        label,
        (10, 10),
        (crate::plot::FONT, 16).into_font(),
    ))
    .map_err(|e| draw_err(&e))?;
    root.present().map_err(|e| draw_err(&e))?;
    Ok(())
}

fn to_color(rgba: &[f64; 4], shade: f64) -> RGBAColor {
    let c = |v: f64| (v * shade * 255.0).clamp(0.0, 255.0) as u8;
    RGBAColor(c(rgba[0]), c(rgba[1]), c(rgba[2]), rgba[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body transform composed on the ball's: the body's point 1 m up
    /// its axis lands where the rotation puts it above the ball.
    #[test]
    fn frames_compose_parent_then_child() {
        let x = [1.0, 2.0, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0];
        let g = bbr_foxglove::Geometry {
            r_s_m: 0.115,
            h2_m: 0.14,
            h1_m: 0.66,
            w_b_m: 0.2,
            r_w_m: 0.05,
            alpha_rad: 0.785,
            beta_rad: 0.0,
        };
        let tf = bbr_foxglove::frame_transforms(
            &g,
            &bbr_foxglove::TickView {
                t_ns: 0,
                estimate: &x,
                truth: None,
                reference: &x,
                mode: "balancing",
                fault: None,
                controller: "lqr",
                command: None,
                slip: None,
            },
        );
        let f = frames(&tf);
        let top = f["body"].apply(Vector3::z());
        let want = Vector3::new(1.0, 2.0, 0.115) + bbr_foxglove::world_from_body(&x) * Vector3::z();
        assert!((top - want).norm() < 1e-12);
    }
}
