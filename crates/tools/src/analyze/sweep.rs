//! A sweep's points evaluated in parallel (rayon), with a progress bar on a
//! terminal (indicatif), and its rows as JSON and CSV.

use super::AnalyzeError;
use super::params::{Infeasible, Parameter, Rules, SweepSpec, apply};
use super::point::{Controller, Nominal, PointResult, evaluate};
use super::worst_case::{StepOptions, StepOutcome, inverse_step};
use bbr_plant::{ModelParams, RobotParams};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::{Value, json};

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The swept parameters' values, in the sweep's units, by key.
    pub values: Vec<(&'static str, f64)>,
    /// The model's parameters at the point (`None` when infeasible).
    pub model: Option<ModelParams>,
    /// Whether they describe a body: every inertia positive (false when
    /// infeasible, and under the thesis's body rule where I_B,x ≤ 0).
    pub physical: bool,
    /// Why the point describes no robot (empty when feasible).
    pub note: String,
    /// The closed loop (`None` when infeasible).
    pub result: Option<PointResult>,
    /// The nonlinear inverse step, when simulated.
    pub step: Option<StepOutcome>,
}

impl Row {
    /// Whether the point describes a robot.
    pub fn feasible(&self) -> bool {
        self.result.is_some()
    }

    /// Whether the whole closed loop is stable (false when infeasible).
    pub fn stable(&self) -> bool {
        self.result.as_ref().is_some_and(|r| r.stable)
    }

    /// The value of a swept parameter.
    pub fn value(&self, key: &str) -> Option<f64> {
        self.values.iter().find(|(k, _)| *k == key).map(|(_, v)| *v)
    }

    /// The balancing loop's phase margin \[deg\] (NaN when undefined).
    pub fn phase_margin_deg(&self) -> f64 {
        self.result
            .as_ref()
            .map_or(f64::NAN, |r| r.balancing.phase_margin_deg)
    }
}

/// A whole sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The controller.
    pub controller: Controller,
    /// The kinematics (`physical` or `thesis`).
    pub kinematics: &'static str,
    /// The sweep.
    pub spec: SweepSpec,
    /// The nominal point.
    pub nominal: PointResult,
    /// The points, the first axis outer.
    pub rows: Vec<Row>,
}

/// Evaluates one point (and simulates it when asked).
pub fn evaluate_point(
    base: &RobotParams,
    nominal: &Nominal,
    controller: Controller,
    overrides: &[(Parameter, f64)],
    rules: Rules,
    simulate: Option<&StepOptions>,
) -> Result<Row, AnalyzeError> {
    let values = overrides.iter().map(|(p, v)| (p.key(), *v)).collect();
    let infeasible = |e: Infeasible| Row {
        values: overrides.iter().map(|(p, v)| (p.key(), *v)).collect(),
        model: None,
        physical: false,
        note: e.0,
        result: None,
        step: None,
    };
    let model = match apply(base, overrides, rules) {
        Ok(m) => m,
        Err(e) => return Ok(infeasible(e)),
    };
    let result = match evaluate(nominal, controller, &model)? {
        Ok(r) => r,
        Err(e) => return Ok(infeasible(e)),
    };
    let step = match simulate {
        Some(opts) => Some(inverse_step(nominal, controller, &model, opts)?),
        None => None,
    };
    let physical = model.i_b_x > 0.0 && model.i_b_y > 0.0 && model.i_b_z > 0.0 && model.i_s > 0.0;
    Ok(Row {
        values,
        model: Some(model),
        physical,
        note: if physical {
            String::new()
        } else {
            format!(
                "no body has these inertias (i_b_x = {:.3} kg m^2): evaluated as the thesis's script would",
                model.i_b_x
            )
        },
        result: Some(result),
        step,
    })
}

/// Runs `spec` for `controller` designed at `nominal` (whose parameters
/// are `base`'s). With `simulate`, every point's inverse step is run too.
/// With `progress`, a bar is drawn on standard error.
pub fn run_sweep(
    base: &RobotParams,
    nominal: &Nominal,
    controller: Controller,
    spec: &SweepSpec,
    simulate: Option<&StepOptions>,
    progress: bool,
) -> Result<Sweep, AnalyzeError> {
    let nominal_point = match evaluate(nominal, controller, &nominal.params)? {
        Ok(r) => r,
        Err(e) => return Err(AnalyzeError::Nominal(e.0)),
    };
    let points = spec.points();
    let bar = if progress {
        let b = ProgressBar::new(points.len() as u64);
        if let Ok(style) =
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} points, {eta} left")
        {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(format!("{} sweep", controller.name()));
        b
    } else {
        ProgressBar::hidden()
    };
    let rows = points
        .par_iter()
        .map(|o| {
            let r = evaluate_point(base, nominal, controller, o, spec.rules, simulate);
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<Row>, AnalyzeError>>()?;
    bar.finish_and_clear();
    Ok(Sweep {
        controller,
        kinematics: nominal.kinematics.name(),
        spec: spec.clone(),
        nominal: nominal_point,
        rows,
    })
}

/// A number for JSON: finite as is, anything else (±∞, NaN) `null`, as in
/// every JSON output of `bbr` (`design check` too).
pub fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn cell(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

impl Sweep {
    /// The swept keys, in order.
    pub fn keys(&self) -> Vec<&'static str> {
        let mut k = vec![self.spec.axis.parameter.key()];
        if let Some(a) = &self.spec.axis2 {
            k.push(a.parameter.key());
        }
        k
    }

    /// What the sweep holds fixed, in words.
    pub fn holds_fixed(&self) -> String {
        let swept = self.keys().join(", ");
        if self.spec.involves_body() {
            format!(
                "body rule '{}': {}; everything but {swept} is nominal",
                self.spec.rules.body.name(),
                self.spec.rules.body.holds_fixed()
            )
        } else if self.spec.rules.i_s_follows_m_s && swept.contains("m_s") {
            format!(
                "every parameter but {swept} is nominal, except i_s = 2/3 m_s r_s^2 (Eq. 2.53), which follows m_s"
            )
        } else {
            format!(
                "every parameter but {swept} is nominal (see `bbr model params`); derived quantities are kept unless the swept one is typed in the config"
            )
        }
    }

    /// The rows as JSON.
    pub fn to_json(&self) -> Value {
        let rows: Vec<Value> = self.rows.iter().map(|r| self.row_json(r)).collect();
        json!({
            "controller": self.controller.name(),
            "kinematics": self.kinematics,
            "body_rule": self.spec.rules.body.name(),
            "i_s_follows_m_s": self.spec.rules.i_s_follows_m_s,
            "holds_fixed": self.holds_fixed(),
            "loop": match self.controller {
                Controller::Lqr => "broken at the pitch plant input, the whole y-plane state feedback behind it: L = K_x (sI - A)^-1 b_x; alternative: the pitch PD loop of Sec. 4.3.4",
                Controller::Siso => "the pitch loop P_psi_x K_psi_x (Sec. 4.4.2); alternative: broken at the pitch plant input with the position loop closed",
            },
            "nominal": {
                "stable": self.nominal.stable,
                "gain_margin_db": num(self.nominal.balancing.gain_margin_db),
                "gain_margin_down_db": num(self.nominal.balancing.gain_margin_down_db),
                "phase_margin_deg": num(self.nominal.balancing.phase_margin_deg),
                "alternative_phase_margin_deg": num(self.nominal.alternative.phase_margin_deg),
                "slowest_pole": [self.nominal.slowest_pole.re, self.nominal.slowest_pole.im],
            },
            "rows": rows,
        })
    }

    fn row_json(&self, r: &Row) -> Value {
        let mut o = serde_json::Map::new();
        for (k, v) in &r.values {
            o.insert((*k).into(), json!(v));
        }
        o.insert("feasible".into(), json!(r.feasible()));
        o.insert("physical".into(), json!(r.physical));
        o.insert("stable".into(), json!(r.stable()));
        match &r.result {
            Some(p) => {
                let b = &p.balancing;
                o.insert("gain_margin_db".into(), num(b.gain_margin_db));
                o.insert("gain_margin_down_db".into(), num(b.gain_margin_down_db));
                o.insert("phase_margin_deg".into(), num(b.phase_margin_deg));
                o.insert("crossover_hz".into(), num(b.crossover_hz));
                o.insert("balancing_loop_stable".into(), json!(b.stable));
                o.insert(
                    "alternative_phase_margin_deg".into(),
                    num(p.alternative.phase_margin_deg),
                );
                o.insert(
                    "alternative_gain_margin_db".into(),
                    num(p.alternative.gain_margin_db),
                );
                o.insert(
                    "slowest_pole".into(),
                    json!([num(p.slowest_pole.re), num(p.slowest_pole.im)]),
                );
            }
            None => {
                for k in [
                    "gain_margin_db",
                    "gain_margin_down_db",
                    "phase_margin_deg",
                    "crossover_hz",
                    "balancing_loop_stable",
                    "alternative_phase_margin_deg",
                    "alternative_gain_margin_db",
                    "slowest_pole",
                ] {
                    o.insert(k.into(), Value::Null);
                }
            }
        }
        if let Some(m) = &r.model {
            o.insert(
                "model".into(),
                json!({"m_b": m.m_b, "l": m.l, "i_b_x": m.i_b_x, "i_b_y": m.i_b_y, "i_b_z": m.i_b_z, "m_s": m.m_s, "i_s": m.i_s, "alpha_rad": m.alpha_rad}),
            );
        }
        if let Some(s) = &r.step {
            o.insert(
                "inverse_step".into(),
                json!({
                    "balances": s.balances,
                    "max_tilt_deg": num(s.max_tilt_deg),
                    "final_tilt_deg": num(s.final_tilt_deg),
                    "peak_demanded_torque_nm": num(s.peak_demanded_nm),
                    "peak_applied_torque_nm": num(s.peak_applied_nm),
                    "saturated_s": s.saturated_s,
                    "breakdown_tilt_deg": s.breakdown_tilt_deg,
                }),
            );
        }
        if !r.note.is_empty() {
            o.insert("note".into(), json!(r.note));
        }
        Value::Object(o)
    }

    /// The rows as CSV, one line per point.
    pub fn to_csv(&self) -> String {
        let keys = self.keys();
        let mut s = keys.join(",");
        s += ",feasible,physical,stable,slowest_pole_re,slowest_pole_im,gain_margin_db,gain_margin_down_db,phase_margin_deg,crossover_hz,alternative_phase_margin_deg,m_b,l,i_b_x,i_b_z,balances,max_tilt_deg,peak_demanded_torque_nm,saturated_s,note\n";
        for r in &self.rows {
            let mut c: Vec<String> = keys
                .iter()
                .map(|k| r.value(k).map_or(String::new(), cell))
                .collect();
            c.push(r.feasible().to_string());
            c.push(r.physical.to_string());
            c.push(r.stable().to_string());
            match &r.result {
                Some(p) => {
                    let b = &p.balancing;
                    for v in [
                        p.slowest_pole.re,
                        p.slowest_pole.im,
                        b.gain_margin_db,
                        b.gain_margin_down_db,
                        b.phase_margin_deg,
                        b.crossover_hz,
                        p.alternative.phase_margin_deg,
                    ] {
                        c.push(cell(v));
                    }
                }
                None => c.extend(std::iter::repeat_n(String::new(), 7)),
            }
            match &r.model {
                Some(m) => c.extend([m.m_b, m.l, m.i_b_x, m.i_b_z].map(cell)),
                None => c.extend(std::iter::repeat_n(String::new(), 4)),
            }
            match &r.step {
                Some(st) => {
                    c.push(match st.breakdown_tilt_deg {
                        Some(_) => "breakdown".to_string(),
                        None => st.balances.to_string(),
                    });
                    c.push(cell(st.max_tilt_deg));
                    c.push(cell(st.peak_demanded_nm));
                    c.push(cell(st.saturated_s));
                }
                None => c.extend(std::iter::repeat_n(String::new(), 4)),
            }
            c.push(format!("\"{}\"", r.note.replace('"', "'")));
            s += &c.join(",");
            s.push('\n');
        }
        s
    }

    /// The feasible stable rows.
    pub fn stable_rows(&self) -> impl Iterator<Item = &Row> {
        self.rows.iter().filter(|r| r.stable())
    }

    /// The largest value of `key` at which the closed loop is stable, among
    /// the rows whose other swept value is `other` (for a grid; `None` for a
    /// line): the end of the first run of stable rows from the lowest value.
    pub fn stable_up_to(&self, key: &str, other: Option<(&str, f64)>) -> Option<f64> {
        let mut rows: Vec<&Row> = self
            .rows
            .iter()
            .filter(|r| other.is_none_or(|(k, v)| r.value(k).is_some_and(|w| (w - v).abs() < 1e-9)))
            .collect();
        rows.sort_by(|a, b| {
            a.value(key)
                .unwrap_or(f64::NAN)
                .total_cmp(&b.value(key).unwrap_or(f64::NAN))
        });
        // The last stable value of the first stable run from the bottom.
        let mut last = None;
        let mut started = false;
        for r in rows {
            if r.stable() {
                started = true;
                last = r.value(key);
            } else if started {
                break;
            }
        }
        last
    }
}

/// Where stability ends between `stable_at` (stable) and `unstable_at`
/// (not) along `parameter`, with `fixed` held: bisection to `tolerance`
/// (in the parameter's sweep unit). `None` when the ends are not as said.
#[allow(clippy::too_many_arguments)]
pub fn stability_boundary(
    base: &RobotParams,
    nominal: &Nominal,
    controller: Controller,
    parameter: Parameter,
    fixed: &[(Parameter, f64)],
    rules: Rules,
    (stable_at, unstable_at): (f64, f64),
    tolerance: f64,
) -> Result<Option<f64>, AnalyzeError> {
    let stable = |v: f64| -> Result<bool, AnalyzeError> {
        let mut o = fixed.to_vec();
        o.push((parameter, v));
        Ok(evaluate_point(base, nominal, controller, &o, rules, None)?.stable())
    };
    if !stable(stable_at)? || stable(unstable_at)? {
        return Ok(None);
    }
    let (mut a, mut b) = (stable_at, unstable_at);
    while (b - a).abs() > tolerance {
        let m = 0.5 * (a + b);
        if stable(m)? {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(Some(a))
}
