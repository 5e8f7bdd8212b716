//! The ρ sweep of Sec. 4.3.2 (Fig. 4.2): the LQR designed for several
//! torque weights ρ, each one's linear inverse step from 10° of pitch, and
//! each one's verdicts on the five requirements.

use super::check::{CheckError, check_lqr, lqr_inverse_step};
use crate::plot::{PlotError, titled_svg};
use bbr_plant::BallBot;
use bbr_robot::lqr_design::LqrConfig;
use plotters::prelude::*;
use std::path::Path;

/// The thesis's values of ρ (Fig. 4.2).
pub const THESIS_RHOS: [f64; 5] = [0.01, 0.1, 1.0, 10.0, 100.0];

/// One ρ's design.
#[derive(Debug, Clone, PartialEq)]
pub struct RhoRun {
    /// The torque weight.
    pub rho: f64,
    /// Into ±0.5° after (requirement 4: 2-4 s), `None` if never in 15 s.
    pub settling_s: Option<f64>,
    /// The largest wheel torque of the linear step \[N m\].
    pub peak_wheel_nm: f64,
    /// The requirement rows it fails (`R2 LQR, …: max |S| up to 2 Hz`).
    pub failed: Vec<String>,
    /// The pitch, every `dt_s` \[deg\].
    pub pitch_deg: Vec<f64>,
    /// The pitch's sample time \[s\].
    pub dt_s: f64,
}

/// The LQR of `config` with each ρ of `rhos` (the other weights kept).
pub fn sweep(
    model: &BallBot,
    config: &LqrConfig,
    rhos: &[f64],
    max_torque_nm: f64,
) -> Result<Vec<RhoRun>, CheckError> {
    rhos.iter()
        .map(|&rho| {
            let cfg = LqrConfig {
                rho,
                ..config.clone()
            };
            let (report, gains) = check_lqr(model, &cfg, max_torque_nm)?;
            let step = lqr_inverse_step(model, &gains)?;
            Ok(RhoRun {
                rho,
                settling_s: step.settling_time_s(),
                peak_wheel_nm: step.peak_wheel_nm,
                failed: report
                    .rows
                    .iter()
                    .filter(|r| !r.pass)
                    .map(|r| format!("R{} {}: {}", r.requirement, r.subject, r.quantity))
                    .collect(),
                pitch_deg: step.pitch_rad.iter().map(|p| p.to_degrees()).collect(),
                dt_s: step.dt_s,
            })
        })
        .collect()
}

/// The pitch of every run every `every` samples, as CSV: `t_s` and one
/// column per ρ (`rho_0.01`, …).
pub fn to_csv(runs: &[RhoRun], every: usize) -> String {
    let mut s = String::from("t_s");
    for r in runs {
        s += &format!(",rho_{}", r.rho);
    }
    s.push('\n');
    let n = runs.iter().map(|r| r.pitch_deg.len()).min().unwrap_or(0);
    let dt = runs.first().map_or(0.0, |r| r.dt_s);
    for i in (0..n).step_by(every.max(1)) {
        s += &format!("{:.3}", i as f64 * dt);
        for r in runs {
            s += &format!(",{:.6}", r.pitch_deg[i]);
        }
        s.push('\n');
    }
    s
}

/// A run's legend: `ρ = 1: settles in 2.84 s (R4 ok), fails R2`.
pub fn legend(r: &RhoRun) -> String {
    let settle = r.settling_s.map_or("never settles".to_string(), |t| {
        format!("settles in {t:.2} s")
    });
    let r4 = if r.settling_s.is_some_and(|t| (2.0..=4.0).contains(&t)) {
        "R4 ok"
    } else {
        "R4 !!"
    };
    let mut others: Vec<String> = r
        .failed
        .iter()
        .filter(|f| !f.starts_with("R4"))
        .map(|f| f.split(' ').next().unwrap_or("").to_string())
        .collect();
    others.dedup();
    let fails = if others.is_empty() {
        String::new()
    } else {
        format!(", fails {}", others.join(" "))
    };
    format!("ρ = {}: {settle} ({r4}){fails}", r.rho)
}

/// The pitch of every run overlaid, the ±0.5° band dashed.
pub fn write_svg(runs: &[RhoRun], title: &str, path: &Path) -> Result<(), PlotError> {
    let root = titled_svg(path, (1000, 600), title, runs.is_empty())?;
    let draw = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let t_end = runs
        .iter()
        .map(|r| r.pitch_deg.len() as f64 * r.dt_s)
        .fold(0.0, f64::max);
    let (lo, hi) = runs
        .iter()
        .flat_map(|r| r.pitch_deg.iter())
        .fold((0.0f64, 0.0f64), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, (lo - 0.5)..(hi + 0.5))
        .map_err(|e| draw(&e))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("pitch [deg]")
        .draw()
        .map_err(|e| draw(&e))?;
    for (i, r) in runs.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                r.pitch_deg
                    .iter()
                    .enumerate()
                    .step_by(10)
                    .map(|(k, p)| (k as f64 * r.dt_s, *p)),
                colour.stroke_width(2),
            ))
            .map_err(|e| draw(&e))?
            .label(legend(r))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    }
    for band in [-0.5, 0.5] {
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, band), (t_end, band)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| draw(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| draw(&e))?;
    root.present().map_err(|e| draw(&e))?;
    Ok(())
}
