//! Every sweep of chapter 6 (Sec. 6.2 with the LQR, Sec. 6.3 with the SISO
//! controllers) for one kinematics, and the worst cases of its Fig. 6.4,
//! 6.6, 6.8, 6.12, 6.14 and 6.16.
//!
//! The sweeps: I_S, I_B,x (= I_B,y) and I_B,z from 20% to 500% of nominal;
//! m_S from 0.5 to 5 kg, with I_S kept (Table 6.1 lists it apart) and with
//! I_S = 2/3 m_S r_S² following it (what the thesis's Fig. 6.13 needs); α
//! from 1° to 89°, with the boundary found by bisection; and the grid
//! m_B1 × l (0-30 kg × 0.1-1.2 m) under the thesis's body rule and under the
//! fixed-inertia rule ([`BodyRule`]).

use super::params::{Axis, BodyRule, Parameter, Rules, SweepSpec};
use super::point::{Controller, Nominal};
use super::sweep::{Row, Sweep, evaluate_point, run_sweep, stability_boundary};
use super::worst_case::{
    PlantForm, StepOptions, StepOutcome, inverse_step, positive_definite_up_to_deg,
};
use super::{AnalyzeError, params};
use bbr_core::siso::design::SisoSpec;
use bbr_plant::{Kinematics, RobotParams};
use bbr_robot::lqr_design::LqrConfig;
use rayon::prelude::*;

/// How finely the sweeps are made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisOptions {
    /// The grid's step in m_B1 \[kg\] (0 to 30 kg).
    pub mass_step_kg: f64,
    /// The grid's step in l \[m\] (0.1 to 1.2 m).
    pub l_step_m: f64,
    /// Points of each inertia sweep (20% to 500%).
    pub inertia_steps: usize,
    /// Points of the m_S sweep (0.5 to 5 kg).
    pub m_s_steps: usize,
    /// Points of the α sweep (1° to 89°).
    pub alpha_steps: usize,
    /// The step in l \[m\] of the scan at m_B1 = 30 kg, with the inertia
    /// held, of where the saturated inverse step stops balancing.
    pub balance_scan_step_m: f64,
    /// Whether to draw progress bars.
    pub progress: bool,
}

impl Default for ThesisOptions {
    fn default() -> Self {
        Self {
            mass_step_kg: 1.0,
            l_step_m: 0.01,
            inertia_steps: 49,
            m_s_steps: 46,
            alpha_steps: 89,
            balance_scan_step_m: 0.05,
            progress: false,
        }
    }
}

/// A worst case of chapter 6: the nonlinear inverse step with saturation
/// at one point, and the same loop on the linearized plant.
#[derive(Debug, Clone, PartialEq)]
pub struct WorstCase {
    /// The thesis's figure.
    pub figure: &'static str,
    /// The point in words.
    pub label: String,
    /// What the thesis says happens: `true` for "balances".
    pub thesis_balances: bool,
    /// The body rule of the point.
    pub body: BodyRule,
    /// The point's linear analysis.
    pub row: Row,
    /// The model's parameters at the point.
    pub model: bbr_plant::ModelParams,
    /// The inverse step on the nonlinear model.
    pub nonlinear: StepOutcome,
    /// The inverse step on the linearized model.
    pub linear: Option<StepOutcome>,
    /// The tilt \[deg\] up to which the point's mass matrix is positive
    /// definite (`None`: up to 90°).
    pub positive_definite_up_to_deg: Option<f64>,
}

/// One controller's chapter 6.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerStudy {
    /// The controller.
    pub controller: Controller,
    /// I_S from 20% to 500%.
    pub i_s: Sweep,
    /// I_B,x = I_B,y from 20% to 500%.
    pub i_b_x: Sweep,
    /// I_B,z from 20% to 500%.
    pub i_b_z: Sweep,
    /// m_S from 0.5 to 5 kg, I_S kept.
    pub m_s: Sweep,
    /// m_S from 0.5 to 5 kg, I_S = 2/3 m_S r_S².
    pub m_s_with_i_s: Sweep,
    /// α from 1° to 89°.
    pub alpha: Sweep,
    /// The largest stable α \[deg\] (bisection to 0.01°).
    pub alpha_boundary_deg: Option<f64>,
    /// m_B1 × l under the thesis's body rule.
    pub grid: Sweep,
    /// m_B1 × l with the body's inertia held.
    pub grid_fixed: Sweep,
    /// The worst cases.
    pub worst: Vec<WorstCase>,
    /// At m_B1 = 30 kg with the body's inertia held: (l, whether the linear
    /// loop is stable, whether the nonlinear saturated inverse step balances).
    pub balance_scan: Vec<(f64, bool, bool)>,
}

/// Chapter 6 for one kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The kinematics.
    pub kinematics: Kinematics,
    /// The nominal parameters.
    pub base: RobotParams,
    /// Sec. 6.2.
    pub lqr: ControllerStudy,
    /// Sec. 6.3.
    pub siso: ControllerStudy,
}

fn parameter(name: &str) -> Result<Parameter, AnalyzeError> {
    Parameter::parse(name)
}

fn steps(from: f64, to: f64, step: f64) -> usize {
    ((to - from) / step).round() as usize + 1
}

/// The grid m_B1 × l of Fig. 6.2 and 6.10.
pub fn grid_spec(
    base: &RobotParams,
    body: BodyRule,
    opts: &ThesisOptions,
) -> Result<SweepSpec, AnalyzeError> {
    Ok(SweepSpec {
        axis: Axis::new(
            parameter("m_b1")?,
            0.0,
            30.0,
            steps(0.0, 30.0, opts.mass_step_kg),
            false,
            base,
        )?,
        axis2: Some(Axis::new(
            parameter("l")?,
            0.1,
            1.2,
            steps(0.1, 1.2, opts.l_step_m),
            false,
            base,
        )?),
        rules: body.into(),
    })
}

fn line(
    base: &RobotParams,
    name: &str,
    (from, to, n): (f64, f64, usize),
    relative: bool,
    rules: Rules,
) -> Result<SweepSpec, AnalyzeError> {
    Ok(SweepSpec {
        axis: Axis::new(parameter(name)?, from, to, n, relative, base)?,
        axis2: None,
        rules,
    })
}

fn worst_case(
    base: &RobotParams,
    nominal: &Nominal,
    controller: Controller,
    (figure, thesis_balances): (&'static str, bool),
    point: &[(&str, f64)],
    body: BodyRule,
) -> Result<WorstCase, AnalyzeError> {
    let overrides = point
        .iter()
        .map(|(k, v)| Ok((parameter(k)?, *v)))
        .collect::<Result<Vec<_>, AnalyzeError>>()?;
    let label = point
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ");
    let rules: Rules = body.into();
    let row = evaluate_point(base, nominal, controller, &overrides, rules, None)?;
    let model = params::apply(base, &overrides, rules)
        .map_err(|e| AnalyzeError::Nominal(format!("{label}: {}", e.0)))?;
    let opts = StepOptions {
        record: true,
        ..StepOptions::default()
    };
    let nonlinear = inverse_step(nominal, controller, &model, &opts)?;
    let linear = if row.feasible() {
        Some(inverse_step(
            nominal,
            controller,
            &model,
            &StepOptions {
                plant: PlantForm::Linear,
                ..opts
            },
        )?)
    } else {
        None
    };
    Ok(WorstCase {
        figure,
        label,
        thesis_balances,
        body,
        row,
        model,
        nonlinear,
        linear,
        positive_definite_up_to_deg: positive_definite_up_to_deg(&model, nominal.kinematics),
    })
}

fn controller_study(
    base: &RobotParams,
    nominal: &Nominal,
    controller: Controller,
    opts: &ThesisOptions,
) -> Result<ControllerStudy, AnalyzeError> {
    let run = |spec: SweepSpec| run_sweep(base, nominal, controller, &spec, None, opts.progress);
    let thesis: Rules = BodyRule::Thesis.into();
    let inertia = (0.2, 5.0, opts.inertia_steps);
    let m_s = (0.5, 5.0, opts.m_s_steps);
    let alpha = run(line(
        base,
        "alpha_deg",
        (1.0, 89.0, opts.alpha_steps),
        false,
        thesis,
    )?)?;
    let alpha_param = parameter("alpha_deg")?;
    let last_stable = alpha.stable_up_to("alpha_deg", None);
    let alpha_boundary_deg = match last_stable {
        Some(a) if a < 89.0 => {
            let step = 88.0 / (opts.alpha_steps.max(2) - 1) as f64;
            stability_boundary(
                base,
                nominal,
                controller,
                alpha_param,
                &[],
                thesis,
                (a, (a + step).min(89.9)),
                0.01,
            )?
        }
        other => other,
    };
    type Case = (
        (&'static str, bool),
        &'static [(&'static str, f64)],
        BodyRule,
    );
    let cases: &[Case] = match controller {
        Controller::Lqr => &[
            (
                ("Fig. 6.4", true),
                &[("m_b1", 30.0), ("l", 0.85)],
                BodyRule::Thesis,
            ),
            (
                ("Fig. 6.4, with a body", true),
                &[("m_b1", 30.0), ("l", 0.85)],
                BodyRule::FixedInertia,
            ),
            (("Fig. 6.6", true), &[("m_s", 5.0)], BodyRule::Thesis),
            (("Fig. 6.8", true), &[("alpha_deg", 80.0)], BodyRule::Thesis),
        ],
        Controller::Siso => &[
            (
                ("Fig. 6.12", false),
                &[("m_b1", 30.0), ("l", 0.95)],
                BodyRule::Thesis,
            ),
            (
                ("Sec. 6.3.2 (l at most 0.92 m)", true),
                &[("m_b1", 30.0), ("l", 0.92)],
                BodyRule::Thesis,
            ),
            (
                ("Fig. 6.12, with a body", false),
                &[("m_b1", 30.0), ("l", 0.95)],
                BodyRule::FixedInertia,
            ),
            (("Fig. 6.14", true), &[("m_s", 5.0)], BodyRule::Thesis),
            (
                ("Fig. 6.16", true),
                &[("alpha_deg", 80.0)],
                BodyRule::Thesis,
            ),
        ],
    };
    let scan_l: Vec<f64> = (0..steps(0.1, 1.2, opts.balance_scan_step_m))
        .map(|i| 0.1 + opts.balance_scan_step_m * i as f64)
        .filter(|l| *l <= 1.2 + 1e-9)
        .collect();
    // The nonlinear runs take most of the time: a bar of their own.
    let bar = if opts.progress {
        crate::progress::bar(
            (cases.len() + scan_l.len()) as u64,
            &format!("{} nonlinear inverse steps", controller.name()),
            "{msg} [{bar:40}] {pos}/{len} runs, {eta} left",
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let worst = cases
        .par_iter()
        .map(|(fig, point, body)| {
            let w = worst_case(base, nominal, controller, *fig, point, *body);
            bar.inc(1);
            w
        })
        .collect::<Result<Vec<_>, AnalyzeError>>()?;
    let (m_b1, l_param) = (parameter("m_b1")?, parameter("l")?);
    let balance_scan = scan_l
        .par_iter()
        .map(|&l| {
            let row = evaluate_point(
                base,
                nominal,
                controller,
                &[(m_b1, 30.0), (l_param, l)],
                BodyRule::FixedInertia.into(),
                Some(&StepOptions::default()),
            )?;
            let balances = row.step.as_ref().is_some_and(|s| s.balances);
            bar.inc(1);
            Ok((l, row.stable(), balances))
        })
        .collect::<Result<Vec<_>, AnalyzeError>>()?;
    bar.finish_and_clear();
    Ok(ControllerStudy {
        controller,
        balance_scan,
        i_s: run(line(base, "i_s", inertia, true, thesis)?)?,
        i_b_x: run(line(base, "i_b_x", inertia, true, thesis)?)?,
        i_b_z: run(line(base, "i_b_z", inertia, true, thesis)?)?,
        m_s: run(line(base, "m_s", m_s, false, thesis)?)?,
        m_s_with_i_s: run(line(
            base,
            "m_s",
            m_s,
            false,
            Rules {
                body: BodyRule::Thesis,
                i_s_follows_m_s: true,
            },
        )?)?,
        alpha,
        alpha_boundary_deg,
        grid: run(grid_spec(base, BodyRule::Thesis, opts)?)?,
        grid_fixed: run(grid_spec(base, BodyRule::FixedInertia, opts)?)?,
        worst,
    })
}

/// Chapter 6 for `base` with `kinematics`: both controllers designed at
/// `base` (the LQR from `lqr`, the SISO design from `siso`).
pub fn run_study(
    base: &RobotParams,
    kinematics: Kinematics,
    lqr: &LqrConfig,
    siso: &SisoSpec,
    opts: &ThesisOptions,
) -> Result<Study, AnalyzeError> {
    let nominal = Nominal::design(&base.model, kinematics, lqr, siso)?;
    Ok(Study {
        kinematics,
        base: base.clone(),
        lqr: controller_study(base, &nominal, Controller::Lqr, opts)?,
        siso: controller_study(base, &nominal, Controller::Siso, opts)?,
    })
}

/// Figures of a grid that the report and the tests read.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSummary {
    /// (m_B1, the largest stable l of the first stable run from l = 0.1 m).
    pub stable_up_to: Vec<(f64, Option<f64>)>,
    /// The smallest of those over m_B1 \[m\].
    pub min_stable_l: Option<f64>,
    /// The largest \[m\].
    pub max_stable_l: Option<f64>,
    /// The balancing loop's phase margin over the stable points: (min, max) \[deg\].
    pub phase_margin_range_deg: (f64, f64),
    /// The alternative loop's phase margin over the stable points: (min, max) \[deg\].
    pub alternative_phase_margin_range_deg: (f64, f64),
    /// Whether the balancing loop's upward gain margin is infinite at every stable point.
    pub gain_margin_infinite: bool,
    /// Of the feasible unstable points, the share whose balancing loop is stable
    /// by itself (instability from the position or yaw loops).
    pub unstable_with_stable_balancing: f64,
    /// The same share for the alternative loop (LQR: the pitch PD loop).
    pub unstable_with_stable_alternative: f64,
    /// (m_B1, the smallest l above the stable run at which there is no
    /// linear model: the mass matrix not positive definite upright).
    pub model_ends_at: Vec<(f64, Option<f64>)>,
    /// The share of stable points that describe no body (I_B,x ≤ 0).
    pub stable_without_body: f64,
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
}

/// The figures of a grid sweep (m_b1 × l).
pub fn summarize_grid(g: &Sweep) -> GridSummary {
    let masses = g.spec.axis.values.clone();
    let stable_up_to: Vec<(f64, Option<f64>)> = masses
        .iter()
        .map(|&m| (m, g.stable_up_to("l", Some(("m_b1", m)))))
        .collect();
    let ls: Vec<f64> = stable_up_to.iter().filter_map(|(_, l)| *l).collect();
    let stable: Vec<&Row> = g.stable_rows().collect();
    let unstable: Vec<&Row> = g
        .rows
        .iter()
        .filter(|r| r.feasible() && !r.stable())
        .collect();
    let share = |f: &dyn Fn(&super::point::PointResult) -> bool| {
        if unstable.is_empty() {
            0.0
        } else {
            unstable
                .iter()
                .filter(|r| r.result.as_ref().is_some_and(f))
                .count() as f64
                / unstable.len() as f64
        }
    };
    let model_ends_at = masses
        .iter()
        .map(|&m| {
            let l = g
                .rows
                .iter()
                .filter(|r| r.value("m_b1").is_some_and(|v| (v - m).abs() < 1e-9))
                .filter(|r| !r.feasible())
                .filter_map(|r| r.value("l"))
                .reduce(f64::min);
            (m, l)
        })
        .collect();
    GridSummary {
        min_stable_l: ls.iter().copied().reduce(f64::min),
        max_stable_l: ls.iter().copied().reduce(f64::max),
        stable_up_to,
        phase_margin_range_deg: range(stable.iter().map(|r| r.phase_margin_deg())),
        alternative_phase_margin_range_deg: range(stable.iter().map(|r| {
            r.result
                .as_ref()
                .map_or(f64::NAN, |p| p.alternative.phase_margin_deg)
        })),
        gain_margin_infinite: stable.iter().all(|r| {
            r.result
                .as_ref()
                .is_some_and(|p| p.balancing.gain_margin_db.is_infinite())
        }),
        unstable_with_stable_balancing: share(&|p| p.balancing.stable),
        unstable_with_stable_alternative: share(&|p| p.alternative.stable),
        model_ends_at,
        stable_without_body: if stable.is_empty() {
            0.0
        } else {
            stable.iter().filter(|r| !r.physical).count() as f64 / stable.len() as f64
        },
    }
}

/// Figures of a line sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSummary {
    /// Whether every point is stable.
    pub all_stable: bool,
    /// The largest relative deviation of the balancing loop's phase margin
    /// from the nominal one over the stable points.
    pub max_pm_deviation: f64,
    /// The same for the alternative loop.
    pub max_alternative_pm_deviation: f64,
    /// Whether the balancing loop's upward gain margin is infinite at every stable point.
    pub gain_margin_infinite: bool,
}

/// The figures of a line sweep.
pub fn summarize_line(s: &Sweep) -> LineSummary {
    let nom = s.nominal.balancing.phase_margin_deg;
    let nom_alt = s.nominal.alternative.phase_margin_deg;
    let dev = |f: &dyn Fn(&Row) -> f64, n: f64| {
        s.stable_rows()
            .map(|r| ((f(r) - n) / n).abs())
            .filter(|d| d.is_finite())
            .fold(0.0, f64::max)
    };
    LineSummary {
        all_stable: s.rows.iter().all(Row::stable),
        max_pm_deviation: dev(&|r| r.phase_margin_deg(), nom),
        max_alternative_pm_deviation: dev(
            &|r| {
                r.result
                    .as_ref()
                    .map_or(f64::NAN, |p| p.alternative.phase_margin_deg)
            },
            nom_alt,
        ),
        gain_margin_infinite: s.stable_rows().all(|r| {
            r.result
                .as_ref()
                .is_some_and(|p| p.balancing.gain_margin_db.is_infinite())
        }),
    }
}
