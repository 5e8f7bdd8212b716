//! The markdown report of `bbr analyze thesis` (DIR/report.md) with its
//! pictures and tables: each of chapter 6's statements beside bbr's figure
//! with the thesis's kinematics and with the physical one, and where and
//! why they differ.

use super::AnalyzeError;
use super::plot::{Curves, GridMap, StepPicture, write_both};
use super::point::Controller;
use super::sweep::Sweep;
use super::thesis::{ControllerStudy, Study, WorstCase, summarize_grid, summarize_line};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn write_file(path: &Path, text: &str) -> Result<(), AnalyzeError> {
    std::fs::write(path, text).map_err(|source| AnalyzeError::Write {
        path: path.to_path_buf(),
        source,
    })
}

fn pct(v: f64) -> String {
    format!("{:.1}%", 100.0 * v)
}

fn opt_m(v: Option<f64>) -> String {
    v.map_or("none".into(), |v| format!("{v:.2} m"))
}

/// "a to b", or "a" when both are the same.
fn m_range(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(x), Some(y)) if (x - y).abs() < 1e-9 => opt_m(a),
        _ => format!("{} to {}", opt_m(a), opt_m(b)),
    }
}

fn deg(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}°")
    } else {
        "-".into()
    }
}

/// The phase margin of the balancing loop at a value of a line sweep.
fn pm_at(s: &Sweep, value: f64) -> f64 {
    let key = s.spec.axis.parameter.key();
    s.rows
        .iter()
        .find(|r| r.value(key).is_some_and(|v| (v - value).abs() < 1e-9))
        .map_or(f64::NAN, |r| r.phase_margin_deg())
}

/// What an inverse step gave, in words.
pub fn step_words(w: &WorstCase) -> String {
    let n = &w.nonlinear;
    let nonlinear = match (n.breakdown_tilt_deg, w.positive_definite_up_to_deg) {
        (Some(_), Some(d)) if d <= 0.0 => format!(
            "nonlinear model: none (the mass matrix is not positive definite even upright: no body has I_B,x = {:.1} kg m²)",
            w.model.i_b_x
        ),
        (Some(t), pd) => format!(
            "nonlinear model: breaks down at {t:.1}° of tilt (its mass matrix is positive definite only below {}: no body has I_B,x = {:.1} kg m²)",
            pd.map_or("90°".to_string(), |d| format!("{d:.2}°")),
            w.model.i_b_x
        ),
        (None, _) => format!(
            "nonlinear model: {} (max tilt {:.1}°, end {:.2}°, peak demanded {:.1} N m, saturated {:.2} s)",
            if n.balances {
                "balances"
            } else {
                "does not balance"
            },
            n.max_tilt_deg,
            n.final_tilt_deg,
            n.peak_demanded_nm,
            n.saturated_s
        ),
    };
    let linear = w.linear.as_ref().map_or(String::new(), |l| {
        let run_s = l.trace.last().map_or(10.0, |p| p.t_s);
        format!(
            "; linearized plant: {} (max tilt {:.1}°, end {:.2}°, saturated {:.2} s)",
            if l.balances && l.saturated_s > 0.5 * run_s {
                "balances, in a chatter at full torque"
            } else if l.balances {
                "balances"
            } else {
                "does not balance"
            },
            l.max_tilt_deg,
            l.final_tilt_deg,
            l.saturated_s
        )
    });
    let stable = if w.row.stable() {
        "linear closed loop stable"
    } else if w.row.feasible() {
        "linear closed loop unstable"
    } else {
        "no linear model"
    };
    format!("{stable}; {nonlinear}{linear}")
}

/// Whether bbr's run agrees with the thesis's word on a worst case: the
/// nonlinear run where the model holds, else the linearized one.
pub fn worst_balances(w: &WorstCase) -> Option<bool> {
    match w.nonlinear.breakdown_tilt_deg {
        None => Some(w.nonlinear.balances),
        Some(_) => w.linear.as_ref().map(|l| l.balances),
    }
}

struct Line {
    statement: String,
    thesis: String,
    bbr: Vec<String>,
}

fn lines(c: &[&ControllerStudy]) -> Vec<Line> {
    let mut out = Vec::new();
    let Some(first) = c.first() else {
        return out;
    };
    let lqr = first.controller == Controller::Lqr;
    let each = |f: &dyn Fn(&ControllerStudy) -> String| c.iter().map(|s| f(s)).collect();
    let inertia = |s: &ControllerStudy| {
        let (a, b, z) = (
            summarize_line(&s.i_s),
            summarize_line(&s.i_b_x),
            summarize_line(&s.i_b_z),
        );
        (a, b, z)
    };
    out.push(Line {
        statement: "I_S, I_B,x, I_B,z from 20% to 500%: whole loop stable".into(),
        thesis: "stable throughout".into(),
        bbr: each(&|s| {
            let (a, b, z) = inertia(s);
            format!(
                "stable: I_S {}, I_B,x {}, I_B,z {}",
                a.all_stable, b.all_stable, z.all_stable
            )
        }),
    });
    out.push(Line {
        statement: "... gain margin of the balancing loop".into(),
        thesis: "infinite".into(),
        bbr: each(&|s| {
            let (a, b, _) = inertia(s);
            format!(
                "upward margin infinite: {}",
                a.gain_margin_infinite && b.gain_margin_infinite
            )
        }),
    });
    out.push(Line {
        statement: format!(
            "... largest deviation of the phase margin from nominal ({})",
            if lqr { "Fig. 6.1" } else { "Fig. 6.9" }
        ),
        thesis: if lqr { "at most 2%" } else { "at most 8%" }.into(),
        bbr: each(&|s| {
            let (a, b, _) = inertia(s);
            format!(
                "{}: I_S {}, I_B,x {}; {}: I_S {}, I_B,x {}",
                if lqr { "input loop" } else { "pitch loop" },
                pct(a.max_pm_deviation),
                pct(b.max_pm_deviation),
                if lqr {
                    "PD loop"
                } else {
                    "input loop with position"
                },
                pct(a.max_alternative_pm_deviation),
                pct(b.max_alternative_pm_deviation)
            )
        }),
    });
    out.push(Line {
        statement: format!(
            "grid m_B1 × l, body rule of the thesis: stable up to ({})",
            if lqr { "Fig. 6.2" } else { "Fig. 6.10" }
        ),
        thesis: if lqr {
            "l = 0.85 m for all m_B1 up to 30 kg"
        } else {
            "l = 0.95 m for all m_B1 up to 30 kg; above, depending on m_B1"
        }
        .into(),
        bbr: each(&|s| {
            let g = summarize_grid(&s.grid);
            let at = |m: f64| {
                g.stable_up_to
                    .iter()
                    .find(|(x, _)| (*x - m).abs() < 1e-9)
                    .and_then(|(_, l)| *l)
            };
            let ends = g
                .model_ends_at
                .iter()
                .find(|(x, _)| (*x - 30.0).abs() < 1e-9)
                .and_then(|(_, l)| *l);
            format!(
                "l = {} over m_B1 = 0-30 kg (0 kg: {}, 10 kg: {}, 30 kg: {}; at 30 kg the linear model ends at {}); {} of the stable points have I_B,x ≤ 0",
                m_range(g.min_stable_l, g.max_stable_l),
                opt_m(at(0.0)),
                opt_m(at(10.0)),
                opt_m(at(30.0)),
                opt_m(ends),
                pct(g.stable_without_body)
            )
        }),
    });
    out.push(Line {
        statement: format!(
            "... phase margin of the balancing loop where stable ({})",
            if lqr { "Fig. 6.3" } else { "Fig. 6.11" }
        ),
        thesis: if lqr {
            "close to nominal; gain margin infinite"
        } else {
            "between about 30° and the nominal 62°; gain margin infinite"
        }
        .into(),
        bbr: each(&|s| {
            let g = summarize_grid(&s.grid);
            format!(
                "{} {}-{}, {} {}-{}; upward gain margin infinite: {}",
                if lqr { "input loop" } else { "pitch loop" },
                deg(g.phase_margin_range_deg.0),
                deg(g.phase_margin_range_deg.1),
                if lqr { "PD loop" } else { "with position" },
                deg(g.alternative_phase_margin_range_deg.0),
                deg(g.alternative_phase_margin_range_deg.1),
                g.gain_margin_infinite
            )
        }),
    });
    out.push(Line {
        statement: "... where it is unstable, the balancing loop by itself is stable (balancing / alternative loop)".into(),
        thesis: if lqr {
            "above about 0.9 m: the position or yaw controller seems to decide"
        } else {
            "no: the balancing controller decides"
        }
        .into(),
        bbr: each(&|s| {
            let g = summarize_grid(&s.grid);
            format!(
                "at {} / {} of the unstable points",
                pct(g.unstable_with_stable_balancing),
                pct(g.unstable_with_stable_alternative)
            )
        }),
    });
    out.push(Line {
        statement: "grid with the body's inertia held (fixed-inertia rule): stable up to".into(),
        thesis: "-".into(),
        bbr: each(&|s| {
            let g = summarize_grid(&s.grid_fixed);
            format!(
                "l = {} over m_B1 = 0-30 kg; balancing-loop PM {}-{}",
                m_range(g.min_stable_l, g.max_stable_l),
                deg(g.phase_margin_range_deg.0),
                deg(g.phase_margin_range_deg.1)
            )
        }),
    });
    out.push(Line {
        statement: format!(
            "m_S from 0.5 to 5 kg: stable; largest phase-margin deviation ({})",
            if lqr { "Fig. 6.5" } else { "Fig. 6.13" }
        ),
        thesis: if lqr {
            "stable; 1%; gain margin infinite"
        } else {
            "stable; at most 12%; gain margin infinite"
        }
        .into(),
        bbr: each(&|s| {
            let (a, t) = (summarize_line(&s.m_s), summarize_line(&s.m_s_with_i_s));
            format!(
                "stable: {}; I_S kept: {} ({} {}); I_S = 2/3 m_S r_S²: {} ({} {})",
                a.all_stable && t.all_stable,
                pct(a.max_pm_deviation),
                if lqr { "PD loop" } else { "with position" },
                pct(a.max_alternative_pm_deviation),
                pct(t.max_pm_deviation),
                if lqr { "PD loop" } else { "with position" },
                pct(t.max_alternative_pm_deviation)
            )
        }),
    });
    out.push(Line {
        statement: format!(
            "α: stable from 1° up to ({})",
            if lqr { "Fig. 6.7" } else { "Fig. 6.15" }
        ),
        thesis: if lqr { "87°" } else { "88°" }.into(),
        bbr: each(&|s| {
            s.alpha_boundary_deg
                .map_or("-".into(), |a| format!("{a:.2}°"))
        }),
    });
    out.push(Line {
        statement: "... phase margin stays close to nominal up to".into(),
        thesis: if lqr { "80°" } else { "65°" }.into(),
        bbr: each(&|s| {
            let nom = s.alpha.nominal.balancing.phase_margin_deg;
            format!(
                "nominal {}; at 65° {}, at 80° {}, at 85° {}",
                deg(nom),
                deg(pm_at(&s.alpha, 65.0)),
                deg(pm_at(&s.alpha, 80.0)),
                deg(pm_at(&s.alpha, 85.0))
            )
        }),
    });
    for (i, w) in first.worst.iter().enumerate() {
        out.push(Line {
            statement: format!(
                "inverse step of 10° with saturation, {} ({}, body rule {})",
                w.label,
                w.figure,
                w.body.name()
            ),
            thesis: if w.figure.contains("with a body") {
                "-".to_string()
            } else if w.thesis_balances {
                "balances".to_string()
            } else {
                "saturation ends balancing".to_string()
            },
            bbr: c
                .iter()
                .map(|s| s.worst.get(i).map_or("-".into(), step_words))
                .collect(),
        });
    }
    out
}

fn table(out: &mut String, c: &[&ControllerStudy], heads: &[&str]) {
    let _ = writeln!(out, "| statement | thesis | {} |", heads.join(" | "));
    let _ = writeln!(out, "| --- | --- |{}", " --- |".repeat(heads.len()));
    for l in lines(c) {
        let _ = writeln!(
            out,
            "| {} | {} | {} |",
            l.statement,
            l.thesis,
            l.bbr.join(" | ")
        );
    }
}

fn stem(kin: &str, controller: Controller, what: &str) -> String {
    format!("{kin}/{}_{what}", controller.name())
}

/// Writes the pictures and CSVs of one study into `dir`/`kinematics`/.
fn pictures(dir: &Path, s: &Study) -> Result<Vec<PathBuf>, AnalyzeError> {
    let kin = s.kinematics.name();
    std::fs::create_dir_all(dir.join(kin)).map_err(|source| AnalyzeError::Write {
        path: dir.join(kin),
        source,
    })?;
    let mut files = Vec::new();
    for c in [&s.lqr, &s.siso] {
        let ctl = c.controller;
        let name = ctl.name().to_uppercase();
        let figs = match ctl {
            Controller::Lqr => ["6.1", "6.2-6.3", "6.5", "6.7"],
            Controller::Siso => ["6.9", "6.10-6.11", "6.13", "6.15"],
        };
        // Inertias as % of nominal.
        let mut inertia = Curves::phase_margins(&c.i_s, "% of nominal", 1.0, "");
        inertia.title = format!(
            "{name}, {kin} kinematics: phase margin over the inertias (Fig. {})",
            figs[0]
        );
        inertia.series.clear();
        for (label, sw) in [("I_S", &c.i_s), ("I_B,x", &c.i_b_x), ("I_B,z", &c.i_b_z)] {
            let nominal = sw.spec.axis.parameter.nominal(&s.base);
            let mut curves = Curves::phase_margins(sw, "", 100.0 / nominal, "");
            for (l, pts) in curves.series.drain(..) {
                inertia.series.push((format!("{label}: {l}"), pts));
            }
        }
        files.extend(write_both(
            &dir.join(stem(kin, ctl, "inertia_phase_margin")),
            &inertia,
        )?);
        let grid_title = |rule: &str| {
            format!(
                "{name}, {kin} kinematics: m_B1 x l, body rule '{rule}' (Fig. {})",
                figs[1]
            )
        };
        files.extend(write_both(
            &dir.join(stem(kin, ctl, "grid")),
            &GridMap {
                title: grid_title("thesis"),
                sweep: &c.grid,
            },
        )?);
        files.extend(write_both(
            &dir.join(stem(kin, ctl, "grid_fixed_inertia")),
            &GridMap {
                title: grid_title("fixed-inertia"),
                sweep: &c.grid_fixed,
            },
        )?);
        let mut ms = Curves::phase_margins(
            &c.m_s,
            "m_S [kg]",
            1.0,
            &format!(
                "{name}, {kin} kinematics: phase margin over m_S (Fig. {})",
                figs[2]
            ),
        );
        let tied = Curves::phase_margins(&c.m_s_with_i_s, "", 1.0, "");
        for (l, pts) in tied.series {
            ms.series.push((format!("{l}, I_S = 2/3 m_S r_S^2"), pts));
        }
        files.extend(write_both(
            &dir.join(stem(kin, ctl, "m_s_phase_margin")),
            &ms,
        )?);
        files.extend(write_both(
            &dir.join(stem(kin, ctl, "alpha_phase_margin")),
            &Curves::phase_margins(
                &c.alpha,
                "alpha [deg]",
                1.0,
                &format!(
                    "{name}, {kin} kinematics: phase margin over alpha (Fig. {})",
                    figs[3]
                ),
            ),
        )?);
        for (i, w) in c.worst.iter().enumerate() {
            for (form, run) in [
                ("nonlinear", Some(&w.nonlinear)),
                ("linear", w.linear.as_ref()),
            ] {
                let Some(run) = run else { continue };
                // Not recorded: no picture (a recorded run that cannot be
                // drawn gets one that says why).
                if run.trace.is_empty() {
                    continue;
                }
                files.extend(write_both(
                    &dir.join(stem(kin, ctl, &format!("step_{}_{form}", i + 1))),
                    &StepPicture {
                        title: format!(
                            "{name}, {kin}: inverse step, {} ({}), {form} plant",
                            w.label, w.figure
                        ),
                        trace: &run.trace,
                        max_torque_nm: bbr_plant::sensors::profile::THESIS_MAX_TORQUE_NM,
                        breakdown_tilt_deg: run.breakdown_tilt_deg,
                    },
                )?);
            }
        }
        for (what, sw) in [
            ("i_s", &c.i_s),
            ("i_b_x", &c.i_b_x),
            ("i_b_z", &c.i_b_z),
            ("m_s", &c.m_s),
            ("m_s_with_i_s", &c.m_s_with_i_s),
            ("alpha", &c.alpha),
            ("grid", &c.grid),
            ("grid_fixed_inertia", &c.grid_fixed),
        ] {
            let p = dir.join(format!("{}.csv", stem(kin, ctl, what)));
            write_file(&p, &sw.to_csv())?;
            files.push(p);
        }
    }
    Ok(files)
}

/// Where I_B,x = I_B' − m_B l² reaches zero for the upper mass `m_b1`.
fn zero_inertia_l(base: &bbr_plant::RobotParams, m_b1: f64) -> String {
    let b = super::params::CuboidBody::of(base, m_b1);
    format!("{:.2} m", (b.i_b_prime_x / b.m_b).sqrt())
}

/// Where the thesis's kinematics's `fixed-inertia` grid stops being stable
/// for a controller, over the masses (computed, for the report's prose).
fn fixed_edge(
    studies: &[Study],
    pick: impl Fn(&Study) -> &super::thesis::ControllerStudy,
) -> String {
    find(studies, "thesis").map_or("-".into(), |s| {
        let g = summarize_grid(&pick(s).grid_fixed);
        m_range(g.min_stable_l, g.max_stable_l)
    })
}

/// The l from which the physical model's thesis-rule grid has no linear
/// model (its mass matrix indefinite): the least and the largest over the
/// masses (the LQR's grid; the SISO's has the same points).
fn physical_model_end(studies: &[Study]) -> String {
    let ends: Vec<f64> = find(studies, "physical").map_or(Vec::new(), |s| {
        summarize_grid(&s.lqr.grid)
            .model_ends_at
            .into_iter()
            .filter_map(|(_, l)| l)
            .collect()
    });
    let lo = ends.iter().copied().reduce(f64::min);
    let hi = ends.iter().copied().reduce(f64::max);
    m_range(lo, hi)
}

fn find<'a>(studies: &'a [Study], name: &str) -> Option<&'a Study> {
    studies.iter().find(|s| s.kinematics.name() == name)
}

/// The report's text for `studies` (the thesis's kinematics first, then
/// the physical one; either may be missing).
pub fn markdown(studies: &[Study]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Robustness to parameter changes: chapter 6 of the thesis, again\n\n\
         Written by `bbr analyze thesis`. The LQR (Sec. 4.3, the config's `[lqr]`) and the SISO \
         controllers (Sec. 4.4, the thesis's design) are designed once, at the nominal parameters; \
         at each point the plant is linearized again with the changed parameters and closed with the \
         nominal controllers (acting through the nominal decoupling matrix M(45°)).\n\n\
         * **Stability** is that of the whole closed loop, from its eigenvalues (LQR: A_p − B_p K; \
         SISO: each plane's cascade of lead and position controller, and the yaw loop).\n\
         * **The balancing loop's margins**: for the LQR the loop broken at the plant input of the \
         pitch channel with the whole y-plane state feedback behind it, L = K_x (sI − A_p)⁻¹ b_x; \
         beside it the per-coordinate PD loop of the pitch, (k_ψ + k_ψ̇ s) P_ψx, which is how Sec. 4.3.4 \
         forms the LQR's loops. For SISO the pitch loop P_ψx K_ψx (the thesis's 62°), beside it the \
         loop at the pitch input with the position loop closed behind it. The gain margins are \
         Nyquist margins; \"infinite\" is the upward one (the downward one is finite for every loop \
         around an unstable plant).\n\
         * **The worst cases** are the inverse step of 10° of pitch, 10 s, with each wheel's torque \
         clipped at 3.75 N m, the controller at 200 Hz (LQR: u = sat(−K x); SISO: the discrete leads, \
         without the position loops, as the thesis's chapter 6 runs are), RK4 at 1 kHz. \"Balances\": \
         the tilt stays under 20° and ends within 1°. This is the idealized loop — the controller \
         sees the true state, there is no sensor, noise, estimator or motor model; the full \
         simulator, `bbr sim`, is a separate tool. Where the nonlinear model breaks down (see below) \
         the same loop is run on the linearized plant.\n"
    );
    let _ = writeln!(
        o,
        "## What the grid m_B1 × l holds fixed\n\n\
         The thesis sweeps m_B1 (0-30 kg; m_B2, the drive, stays fixed) and l (0.1-1.2 m) as two \
         coordinates, but does not say what becomes of the body's inertia. bbr tried three readings: \
         (a) the inertia about the centre of mass held at Table A.1's 0.876 kg m²; (b) the cuboids' \
         own inertia about their centre of mass; (c) the thesis's parameter script, Eq. 3.30-3.34 with \
         l set directly: I_B' (about the ball's centre) from the cuboids with the new m_B1 and \
         I_B,x = I_B' − m_B l². Only (c) reproduces Fig. 6.2 and 6.10 (the LQR stable up to 0.85 m \
         for 10-30 kg, the SISO loop up to 0.95 m at 30 kg with its phase margin falling to about \
         30° there); (a), the `fixed-inertia` grid of the tables below, puts the LQR's edge at \
         l = {} and the SISO's at l = {} over m_B1 = 0-30 kg (the thesis's kinematics), and (b) was \
         as far from the figures in bbr's trials (it is not run here). bbr's default body rule, \
         `thesis`, is therefore (c). Under it a sweep of l \
         holds m_B, I_B' and I_B,z fixed — and I_B,x = I_B' − m_B l² is negative, which no body has, \
         above l = {} at 6.2 kg and {} at 30 kg (this config): the thesis's stable region above \
         that describes no robot. With the thesis's kinematics (whose body velocity counts the tilt \
         twice, so that the pitch inertia about the ball's centre carries 4 m_B l²) the linearized \
         mass matrix stays positive definite there and the linear analysis goes through, as it did \
         for the thesis; with the physical kinematics it is indefinite from l = {} on \
         (depending on m_B1) and those points have no model at all. The rule `fixed-inertia`, (a), is given beside it as a grid in \
         which every point is a body.\n",
        fixed_edge(studies, |s| &s.lqr),
        fixed_edge(studies, |s| &s.siso),
        studies
            .first()
            .map_or("-".into(), |s| zero_inertia_l(&s.base, 6.2)),
        studies
            .first()
            .map_or("-".into(), |s| zero_inertia_l(&s.base, 30.0)),
        physical_model_end(studies),
    );
    let heads: Vec<String> = studies
        .iter()
        .map(|s| format!("bbr, {} kinematics", s.kinematics.name()))
        .collect();
    let heads: Vec<&str> = heads.iter().map(String::as_str).collect();
    for (title, pick) in [
        (
            "## Sec. 6.2: the LQR",
            (|s: &Study| &s.lqr) as fn(&Study) -> &ControllerStudy,
        ),
        ("## Sec. 6.3: the SISO controllers", |s: &Study| &s.siso),
    ] {
        let _ = writeln!(o, "{title}\n");
        let c: Vec<&ControllerStudy> = studies.iter().map(pick).collect();
        table(&mut o, &c, &heads);
        o.push('\n');
    }
    o += &differences(studies);
    o += &physical_conclusions(studies);
    let _ = writeln!(
        o,
        "## Files\n\n\
         Per kinematics (`thesis/`, `physical/`) and controller: `*_inertia_phase_margin` (Fig. 6.1, \
         6.9), `*_grid` and `*_grid_fixed_inertia` (stability map and phase margin, Fig. 6.2-6.3, \
         6.10-6.11), `*_m_s_phase_margin` (Fig. 6.5, 6.13), `*_alpha_phase_margin` (Fig. 6.7, 6.15), \
         `*_step_N_{{nonlinear,linear}}` (the worst cases in the order of the tables: Fig. 6.4, 6.6, \
         6.8, 6.12, 6.14, 6.16), each as PNG and SVG; and every sweep's rows as CSV."
    );
    o
}

fn differences(studies: &[Study]) -> String {
    let mut o = String::from("## Where bbr and the thesis differ, and why\n\n");
    let Some(t) = find(studies, "thesis") else {
        o += "(The thesis's kinematics was not analysed.)\n\n";
        return o;
    };
    let l_in = summarize_line(&t.lqr.i_b_x);
    let s_ms = summarize_line(&t.siso.m_s);
    let s_ms_t = summarize_line(&t.siso.m_s_with_i_s);
    let l_grid = summarize_grid(&t.lqr.grid);
    let s_grid = summarize_grid(&t.siso.grid);
    let _ = writeln!(
        o,
        "1. **The LQR's phase margin depends on which loop is meant.** Over I_B,x from 20% to 500% the \
         loop broken at the pitch input moves by up to {} from its nominal {}, the pitch PD loop by {} \
         from {}: the thesis's \"at most 2%\" (Fig. 6.1) and \"close to nominal\" over the grid \
         (Fig. 6.3: bbr's PD loop {}-{}, the input loop {}-{}) are the PD loop's, the loop its \
         Sec. 4.3.4 forms by combining each coordinate's gains. That loop leaves out the position \
         feedback through the ball, which is why its margin stays high where the whole loop loses \
         stability — the thesis's remark that above 0.9 m \"the position controller or the \
         controller for the yaw angle\" seems to decide is this: at {} of the grid's unstable \
         points the PD loop is stable by itself, while the state-feedback loop at the pitch input \
         is stable at {} of them: it is the pitch plane with its position feedback that fails, \
         and the yaw loop is not needed to explain any of them.",
        pct(l_in.max_pm_deviation),
        deg(t.lqr.i_b_x.nominal.balancing.phase_margin_deg),
        pct(l_in.max_alternative_pm_deviation),
        deg(t.lqr.i_b_x.nominal.alternative.phase_margin_deg),
        deg(l_grid.alternative_phase_margin_range_deg.0),
        deg(l_grid.alternative_phase_margin_range_deg.1),
        deg(l_grid.phase_margin_range_deg.0),
        deg(l_grid.phase_margin_range_deg.1),
        pct(l_grid.unstable_with_stable_alternative),
        pct(l_grid.unstable_with_stable_balancing),
    );
    let _ = writeln!(
        o,
        "2. **The grid's body.** As said above, Fig. 6.2 and 6.10 are reproduced only with \
         I_B,x = I_B' − m_B l², which is negative above about half a metre ({} of bbr's stable LQR \
         points and {} of the SISO ones with the thesis's kinematics describe no body). bbr: LQR \
         stable up to {} over 0-30 kg (thesis: 0.85 m), SISO up to {} (thesis: 0.95 m; bbr at \
         30 kg: {}); the SISO phase margin over the stable region {}-{} (thesis: about 30°-62°; \
         the low end is reached only in the last centimetres before the edge). At 30 kg the SISO \
         edge is where the linearized model itself ends: the mass matrix of the thesis's \
         kinematics is no longer positive definite from l = {} on, and as it approaches \
         singularity the pitch plant's gain and pole run away and the phase margin collapses.",
        pct(l_grid.stable_without_body),
        pct(s_grid.stable_without_body),
        m_range(l_grid.min_stable_l, l_grid.max_stable_l),
        m_range(s_grid.min_stable_l, s_grid.max_stable_l),
        opt_m(
            s_grid
                .stable_up_to
                .iter()
                .find(|(m, _)| (*m - 30.0).abs() < 1e-9)
                .and_then(|(_, l)| *l)
        ),
        deg(s_grid.phase_margin_range_deg.0),
        deg(s_grid.phase_margin_range_deg.1),
        opt_m(
            s_grid
                .model_ends_at
                .iter()
                .find(|(m, _)| (*m - 30.0).abs() < 1e-9)
                .and_then(|(_, l)| *l)
        ),
    );
    let w = |c: &ControllerStudy, fig: &str| {
        c.worst
            .iter()
            .find(|w| w.figure == fig)
            .map_or("-".into(), step_words)
    };
    let pd = |c: &ControllerStudy, fig: &str| {
        c.worst
            .iter()
            .find(|w| w.figure == fig)
            .and_then(|w| w.positive_definite_up_to_deg)
            .map_or("90°".into(), |d| format!("{d:.1}°"))
    };
    let _ = writeln!(
        o,
        "3. **The worst cases of the grid are no bodies, and their nonlinear runs break down.** At \
         m_B1 = 30 kg the mass matrix of the thesis's nonlinear model with I_B,x = I_B' − m_B l² \
         is positive definite only for small tilts (below {} for l = 0.85 m, {} for 0.92 m, {} for \
         0.95 m): the run from 10° breaks down at once, and there is no nonlinear run to compare \
         with Fig. 6.4 and 6.12. On the linearized plant with the same saturated 200 Hz loop: LQR at \
         (30 kg, 0.85 m), Fig. 6.4: {}. SISO at (30 kg, 0.95 m), Fig. 6.12: {}. SISO at (30 kg, \
         0.92 m): {}. So the SISO statement of Sec. 6.3.2 — saturation ends balancing at 0.95 m \
         but not at 0.92 m — holds on the linearized plant, except that at 0.92 m bbr's sampled \
         loop does not stay out of saturation, as the thesis says it does, but balances in a \
         chatter at full torque; the LQR at 0.85 m sits on the edge of \
         the stable region (its continuous-time loop at the pitch input has almost no phase margin \
         left there), and the 5 ms sample-and-hold, which the thesis's continuous analysis does not \
         have, is enough to lose it.",
        pd(&t.lqr, "Fig. 6.4"),
        pd(&t.siso, "Sec. 6.3.2 (l at most 0.92 m)"),
        pd(&t.siso, "Fig. 6.12"),
        w(&t.lqr, "Fig. 6.4"),
        w(&t.siso, "Fig. 6.12"),
        w(&t.siso, "Sec. 6.3.2 (l at most 0.92 m)"),
    );
    let _ = writeln!(
        o,
        "4. **m_S and I_S.** Table 6.1 lists I_S apart, and bbr's `m_s` sweep keeps it: the SISO \
         phase margin then moves by at most {} over 0.5-5 kg. With I_S = 2/3 m_S r_S² following \
         m_S (Eq. 2.53; `--i-s-follows-m-s`) it moves by {}, near the thesis's 12% (Fig. 6.13): \
         the thesis's m_S sweep evidently recomputed I_S. For the LQR the PD loop's deviation is {} \
         (I_S kept) and {} (I_S following) against the thesis's 1%.",
        pct(s_ms.max_pm_deviation),
        pct(s_ms_t.max_pm_deviation),
        pct(summarize_line(&t.lqr.m_s).max_alternative_pm_deviation),
        pct(summarize_line(&t.lqr.m_s_with_i_s).max_alternative_pm_deviation),
    );
    let _ = writeln!(
        o,
        "5. **α.** bbr's bisection puts the LQR's edge at {} and the SISO's at {} (thesis: 87° and \
         88°, read off a sweep in whole degrees). Changing α changes the plant's input matrix while \
         the controllers keep the nominal M(45°): the pitch channel's gain falls as cos α/cos 45° \
         and the yaw channel's rises as sin α/sin 45°, so near 90° the balancing loop loses gain \
         until it no longer holds the unstable pole.\n",
        t.lqr
            .alpha_boundary_deg
            .map_or("-".into(), |a| format!("{a:.2}°")),
        t.siso
            .alpha_boundary_deg
            .map_or("-".into(), |a| format!("{a:.2}°")),
    );
    o
}

/// The largest l of the balance scan up to which every point balances.
fn balances_up_to(c: &ControllerStudy) -> Option<f64> {
    let mut last = None;
    for &(l, _, balances) in &c.balance_scan {
        if !balances {
            break;
        }
        last = Some(l);
    }
    last
}

fn physical_conclusions(studies: &[Study]) -> String {
    let mut o = String::from("## What changes for the robot: the physical model\n\n");
    let Some(p) = find(studies, "physical") else {
        o += "(The physical kinematics was not analysed.)\n\n";
        return o;
    };
    let lg = summarize_grid(&p.lqr.grid);
    let sg = summarize_grid(&p.siso.grid);
    let lf = summarize_grid(&p.lqr.grid_fixed);
    let sf = summarize_grid(&p.siso.grid_fixed);
    let w = |c: &ControllerStudy, fig: &str| {
        c.worst
            .iter()
            .find(|w| w.figure == fig)
            .map_or("-".into(), step_words)
    };
    let _ = writeln!(
        o,
        "The physical model's pitch pole is faster (5.06 against 3.39 rad/s nominally, erratum E1) \
         and its pitch inertia about the ball's centre is I_B,x + m_B l², not + 4 m_B l². Its \
         conclusions:\n\n\
         * **Inertias and m_S**: as in the thesis, every change from 20% to 500% and every m_S from \
         0.5 to 5 kg is stable, with an infinite upward gain margin; the margins move as the table \
         shows.\n\
         * **The grid under the thesis's body rule** ends where the body does: LQR stable up to \
         {}, SISO up to {} over 0-30 kg; from l = {} on (depending on m_B1) the mass matrix is indefinite \
         (I_B,x = I_B' − m_B l² < 0) and there is no robot. The thesis's conclusion that the centre \
         of mass may rise to 0.85 m (LQR) or 0.95 m (SISO) does not survive: it rests on bodies \
         that cannot exist, in a kinematics that counts the tilt twice.\n\
         * **The grid with the inertia held** (every point a body): LQR stable up to {}, SISO up \
         to {} (the grid ends at 1.2 m); the LQR's phase margin at the pitch input falls to {} at \
         the top of the grid. What limits a taller, heavier robot is then the torque: at 30 kg the \
         saturated inverse step on the nonlinear robot balances up to l = {} with the LQR and up \
         to l = {} with the SISO leads. LQR at (30 kg, 0.85 m): {}; SISO at (30 kg, 0.95 m): {}.\n\
         * **A heavier ball** (m_S = 5 kg): LQR: {}; SISO: {}.\n\
         * **α = 80°** — the thesis finds it fine with the current motors (Fig. 6.8, 6.16). On the \
         physical model: LQR: {}; SISO: {}. The motors' torque reaches the pitch with a quarter of \
         its nominal lever (cos 80°/cos 45° = 0.25, the controllers keeping M(45°)): the saturated \
         LQR no longer catches a 10° step on the physical robot, whose pitch pole is faster than \
         the thesis model's, while the SISO leads, with a far higher gain, still do.\n",
        m_range(lg.min_stable_l, lg.max_stable_l),
        m_range(sg.min_stable_l, sg.max_stable_l),
        physical_model_end(studies),
        m_range(lf.min_stable_l, lf.max_stable_l),
        m_range(sf.min_stable_l, sf.max_stable_l),
        deg(lf.phase_margin_range_deg.0),
        opt_m(balances_up_to(&p.lqr)),
        opt_m(balances_up_to(&p.siso)),
        w(&p.lqr, "Fig. 6.4, with a body"),
        w(&p.siso, "Fig. 6.12, with a body"),
        w(&p.lqr, "Fig. 6.6"),
        w(&p.siso, "Fig. 6.14"),
        w(&p.lqr, "Fig. 6.8"),
        w(&p.siso, "Fig. 6.16"),
    );
    o
}

/// Writes `dir`/report.md, the pictures and the CSVs; returns every file written.
pub fn write_thesis_report(dir: &Path, studies: &[Study]) -> Result<Vec<PathBuf>, AnalyzeError> {
    std::fs::create_dir_all(dir).map_err(|source| AnalyzeError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for s in studies {
        files.extend(pictures(dir, s)?);
    }
    let report = dir.join("report.md");
    write_file(&report, &markdown(studies))?;
    files.insert(0, report);
    Ok(files)
}
