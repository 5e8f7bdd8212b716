//! `bbr identify LOG.mcap [LOG2 ...]`: the robot's physical parameters
//! from its own logs (see `bbr_identify`), each with its 95% interval, the
//! fit on held-out data, the residual checks, and a config with the
//! identified values that every command takes (`--out`).

use crate::config::Config;
use anyhow::{Context, Result};
use bbr_identify::fit::{FIT_HORIZON_S, HOLDOUT_FRACTION, Identification};
use bbr_identify::model::OUTPUT_NAMES;
use bbr_identify::params::{Param, default_params, parse_params};
use bbr_identify::{BeliefConfig, FitSettings, Outcome, identify};
use bbr_log::LogFile;
use bbr_plant::{BallBot, RobotParams};
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use toml_edit::{Array, DocumentMut, value};

/// `bbr identify` arguments.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// The logs (of `bbr run --excite` or `bbr sim --excite`), of one robot.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The config the parameters start from and `--out` edits (default:
    /// the config the first log was recorded with); every log must be of
    /// its `[robot]`.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The parameters to estimate, comma-separated (default: all but i_s:
    /// l, i_b_x, i_b_y, i_b_z, torque_scale, imu_offset, command_delay;
    /// `all` for every one).
    #[arg(long)]
    params: Option<String>,
    /// Write the config with the identified values here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    /// Show the nominal and the identified robot side by side: the
    /// parameters and the LQR designed on each.
    #[arg(long)]
    compare: bool,
}

/// The config's `[robot]`/`[motors]`/`[controller]` key a parameter is
/// written to (`None`: reported only).
fn config_key(p: Param) -> Option<(&'static str, &'static str)> {
    match p {
        Param::L => Some(("robot", "l_measured_m")),
        Param::IBx => Some(("robot", "i_b_x_kgm2")),
        Param::IBy => Some(("robot", "i_b_y_kgm2")),
        Param::IBz => Some(("robot", "i_b_z_kgm2")),
        Param::IS => Some(("robot", "i_s_kgm2")),
        Param::TorqueScale1 | Param::TorqueScale2 | Param::TorqueScale3 => {
            Some(("motors", "torque_scale"))
        }
        Param::ImuRoll | Param::ImuPitch => Some(("controller", "imu_level_offset_deg")),
        Param::CommandDelay | Param::RollingViscous | Param::YawViscous => None,
    }
}

/// The belief's text with the identified values of `id` set (toml_edit:
/// its comments and layout kept).
fn identified_config(
    text: &str,
    origin: &str,
    id: &Identification,
    logs: &[PathBuf],
) -> Result<String> {
    let mut doc: DocumentMut = text
        .parse()
        .with_context(|| format!("cannot edit {origin}"))?;
    let value_of = |p: Param| {
        id.estimates
            .iter()
            .find(|e| e.param == p)
            .map_or(f64::NAN, |e| e.value)
    };
    let free = |p: Param| id.estimates.iter().any(|e| e.param == p && e.free);
    let round = |v: f64| format!("{v:.6e}").parse::<f64>().unwrap_or(v);
    for p in [Param::L, Param::IBx, Param::IBy, Param::IBz, Param::IS] {
        if free(p)
            && let Some((section, key)) = config_key(p)
        {
            doc[section][key] = value(round(value_of(p)));
        }
    }
    let scales = [
        Param::TorqueScale1,
        Param::TorqueScale2,
        Param::TorqueScale3,
    ];
    if scales.iter().any(|p| free(*p)) {
        let mut a = Array::new();
        for p in scales {
            a.push(round(value_of(p)));
        }
        doc["motors"]["torque_scale"] = value(a);
    }
    if free(Param::ImuRoll) || free(Param::ImuPitch) {
        let mut a = Array::new();
        for p in [Param::ImuRoll, Param::ImuPitch] {
            a.push(round(value_of(p).to_degrees()));
        }
        doc["controller"]["imu_level_offset_deg"] = value(a);
    }
    let names: Vec<String> = logs.iter().map(|p| p.display().to_string()).collect();
    let header = format!(
        "# Identified by `bbr identify` from {} (started from {origin}).\n",
        names.join(", ")
    );
    Ok(header + &doc.to_string())
}

fn print_table(o: &Outcome) {
    let id = &o.identification;
    let (train, held) = id.samples;
    println!(
        "bbr identify: {} log(s), {:.1} s of balancing ({} samples fitted, {} held out), {} iterations",
        o.seconds_per_log.len(),
        o.seconds_per_log.iter().sum::<f64>(),
        train,
        held,
        id.iterations
    );
    println!(
        "  {:<18} {:>12} {:>12} {:>26} {:>8}",
        "parameter", "nominal", "identified", "95% interval", "change"
    );
    for e in &id.estimates {
        let d = |v: f64| e.param.to_display(v);
        let unit = e.param.display_unit();
        if e.free {
            let (lo, hi) = e.interval();
            let change = if e.param.is_angle() {
                format!("{:+.3}", (e.value - e.nominal).to_degrees())
            } else if e.param.is_loss() {
                String::new()
            } else {
                format!(
                    "{:+.1}%",
                    100.0 * (e.value - e.nominal) / e.nominal.abs().max(1e-300)
                )
            };
            println!(
                "  {:<18} {:>12.6} {:>12.6} [{:>11.6}, {:>11.6}] {:>8} {unit}",
                e.param.name(),
                d(e.nominal),
                d(e.value),
                d(lo),
                d(hi),
                change
            );
        } else {
            println!(
                "  {:<18} {:>12.6} {:>12} (kept) {unit}",
                e.param.name(),
                d(e.nominal),
                ""
            );
        }
    }
    println!(
        "  FIT of the {:.1} s-ahead prediction on the held-out {:.0}% of each run:",
        FIT_HORIZON_S,
        100.0 * HOLDOUT_FRACTION
    );
    let fits: Vec<String> = OUTPUT_NAMES
        .iter()
        .zip(id.fit_percent)
        .map(|(n, f)| format!("{n} {f:.1}%"))
        .collect();
    println!("    {}", fits.join(", "));
    let white = id.whiteness.iter().filter(|w| w.white()).count();
    let indep = id
        .whiteness
        .iter()
        .filter(|w| w.independent_of_excitation())
        .count();
    println!(
        "  residuals: {white} of {} outputs white (autocorrelation within twice the 95% bound {:.3} at lags 1-20), {indep} of {} uncorrelated with the excitation",
        id.whiteness.len(),
        id.whiteness.first().map_or(0.0, |w| w.bound),
        id.whiteness.len()
    );
    for n in &o.notes {
        println!("  note: {n}");
    }
    for w in &id.warnings {
        println!("  warning: {w}");
    }
}

fn json_of(o: &Outcome) -> serde_json::Value {
    let id = &o.identification;
    let estimates: Vec<_> = id
        .estimates
        .iter()
        .map(|e| {
            let (lo, hi) = e.interval();
            json!({
                "param": e.param.name(),
                "unit": "SI",
                "nominal": e.nominal,
                "value": e.value,
                "sigma": e.sigma,
                "interval_95": [lo, hi],
                "free": e.free,
                "identifiable": e.free && e.identifiable(),
            })
        })
        .collect();
    let whiteness: Vec<_> = OUTPUT_NAMES
        .iter()
        .zip(&id.whiteness)
        .map(|(n, w)| {
            json!({
                "output": n,
                "max_autocorrelation": w.max_autocorrelation,
                "max_cross_correlation": w.max_cross_correlation,
                "bound": w.bound,
                "white": w.white(),
                "independent_of_excitation": w.independent_of_excitation(),
            })
        })
        .collect();
    json!({
        "logs": o.seconds_per_log.len(),
        "balancing_s": o.seconds_per_log,
        "config": o.belief.origin,
        "estimates": estimates,
        "fit_percent": OUTPUT_NAMES.iter().zip(id.fit_percent).map(|(n, f)| json!({"output": n, "fit_percent": f})).collect::<Vec<_>>(),
        "residual_std": id.residual_std,
        "whiteness": whiteness,
        "samples": {"fitted": id.samples.0, "held_out": id.samples.1},
        "iterations": id.iterations,
        "notes": o.notes,
        "warnings": id.warnings,
    })
}

/// The nominal and the identified robot side by side.
fn print_compare(o: &Outcome, identified_text: &str) -> Result<()> {
    let nominal = Config::from_toml(&o.belief.text, &o.belief.origin)?;
    let ident = Config::from_toml(identified_text, "the identified config")?;
    let design = |c: &Config| -> Result<(RobotParams, bbr_robot::lqr_design::LqrGains)> {
        let p = c.robot_params()?;
        let model = BallBot::new(p.model, c.model.kinematics);
        Ok((p, bbr_robot::lqr_design::design(&model, &c.lqr)?))
    };
    let (pn, gn) = design(&nominal)?;
    let (pi, gi) = design(&ident)?;
    println!("  nominal vs identified:");
    for key in ["l", "i_b_x", "i_b_y", "i_b_z", "i_s"] {
        let get = |p: &RobotParams| {
            p.entries()
                .into_iter()
                .find(|e| e.key == key)
                .map(|e| e.value)
        };
        if let (Some(a), Some(b)) = (get(&pn), get(&pi)) {
            println!("    {key:<8} {a:>10.6} {b:>10.6}");
        }
    }
    let slowest = |g: &bbr_robot::lqr_design::LqrGains| {
        g.poles
            .iter()
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    println!(
        "    LQR tilt gain (wheel 1, psi_x) {:>10.4} {:>10.4} N m/rad; slowest closed-loop pole {:.3} {:.3} rad/s",
        gn.k_discrete[(0, 2)],
        gi.k_discrete[(0, 2)],
        slowest(&gn),
        slowest(&gi)
    );
    Ok(())
}

/// Runs `bbr identify`.
pub fn run(args: &IdentifyArgs) -> Result<ExitCode> {
    let free = match &args.params {
        Some(text) => parse_params(text).map_err(|e| anyhow::anyhow!("--params: {e}"))?,
        None => default_params(),
    };
    let mut logs = Vec::new();
    for path in &args.logs {
        logs.push(LogFile::open(path)?);
    }
    let belief = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config file {}", path.display()))?;
            // Refused here, naming the field, if it is not a config.
            Config::from_toml(&text, &path.display().to_string())?;
            Some(BeliefConfig {
                origin: path.display().to_string(),
                text,
            })
        }
        None => None,
    };
    let settings = FitSettings {
        free,
        ..FitSettings::default()
    };
    let outcome = identify(&logs, belief, &settings)?;
    let text = identified_config(
        &outcome.belief.text,
        &outcome.belief.origin,
        &outcome.identification,
        &args.logs,
    )?;
    // The identified config must load as any config does.
    Config::from_toml(&text, "the identified config")?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&json_of(&outcome))?);
    } else {
        print_table(&outcome);
        if args.compare {
            print_compare(&outcome, &text)?;
        }
    }
    if let Some(out) = &args.out {
        std::fs::write(out, &text).with_context(|| format!("cannot write {}", out.display()))?;
        if !args.json {
            println!("  wrote {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
