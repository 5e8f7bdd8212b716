//! `bbr sim`: the robot's control loop against the simulated robot.

use super::model::ModelArgs;
use anyhow::{Context, Result, bail};
use bbr_core::control::AllocationMethod;
use bbr_core::control::qp_allocate::DEFAULT_YAW_WEIGHT;
use bbr_log::LogWriter;
use bbr_robot::assemble::LoopChoices;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::estimator::{AccelCompensation, EstimatorKind};
use bbr_robot::settings::{AllocationKind, SisoDesignKind};
use bbr_sim::noise::NoiseKind;
use bbr_sim::record::TickRecord;
use bbr_sim::run::{SimSetup, run_records};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use bbr_sim::summary::Summary;
use bbr_tools::plot::write_plots;
use clap::Args;
use std::path::PathBuf;

/// `bbr sim` arguments.
#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The scenario (default: an inverse step, then a move to (3, 1)).
    #[arg(long, value_enum, default_value = "demo")]
    scenario: ScenarioKind,
    /// The controller.
    #[arg(long, value_enum, default_value = "lqr")]
    controller: ControllerKind,
    /// The SISO cascade (default: the config's `[controller] siso_design`,
    /// shipped `implementable`; `thesis` for the thesis's as printed).
    #[arg(long, value_enum)]
    siso_design: Option<SisoDesignKind>,
    /// The estimator (default: truth without noise, complementary with).
    #[arg(long, value_enum)]
    estimator: Option<EstimatorKind>,
    /// The plant's unmodelled effects: `config` (the config's `[plant]`,
    /// all off by default), `off` (the ideal plant), or a named profile
    /// (`realistic`: a typical hobby ballbot, every effect on).
    #[arg(long, default_value = "config")]
    plant_effects: String,
    /// Simulate a robot that differs from the one the controller is
    /// designed on: FILE's `[robot]` (and, with `--plant-effects config`,
    /// its `[plant]`) for the plant, `--config`'s for the design (default:
    /// the same robot).
    #[arg(long)]
    plant_config: Option<std::path::PathBuf>,
    /// The sensors' noise.
    #[arg(long, value_enum, default_value = "off")]
    noise: NoiseKind,
    /// Run the config's `[excite]` test signal on the virtual torques for
    /// SECONDS, from its `start_s` (for `bbr identify`).
    #[arg(long, value_name = "SECONDS", value_parser = super::number::duration_s)]
    excite: Option<f64>,
    /// Simulated duration [s] (default per scenario).
    #[arg(long, value_parser = super::number::duration_s)]
    duration: Option<f64>,
    /// The move's set point X,Y [m].
    #[arg(long, allow_hyphen_values = true)]
    to: Option<String>,
    /// The heading the move turns to on its way [deg] (default 0).
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::heading_deg)]
    yaw_deg: Option<f64>,
    /// A constant disturbance torque T1,T2,T3 added to the wheels' applied torques [N m].
    #[arg(long, allow_hyphen_values = true)]
    torque_offset: Option<String>,
    /// The roll disturbance's amplitude [deg] (default 5).
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::tilt_deg)]
    amplitude_deg: Option<f64>,
    /// The noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The FIR torque filter of Sec. 5.1.2.
    #[arg(long)]
    torque_filter: bool,
    /// Use only the newest gyro sample of each tick instead of the average.
    #[arg(long)]
    no_gyro_average: bool,
    /// LQR gains from `bbr gains --out` (default: designed from the config).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Without the LQR's reference-acceleration feedforward (the thesis's LQR).
    #[arg(long)]
    no_feedforward: bool,
    /// How wheel torques beyond the motors' limit are handled.
    #[arg(long, value_enum, default_value = "clip")]
    allocation: AllocationKind,
    /// How the attitude filters' accelerometer is compensated for the IMU's
    /// own acceleration.
    #[arg(long, value_enum, default_value = "blend")]
    accel_compensation: AccelCompensation,
    /// The QP allocator's yaw weight relative to the tilt channels' (default
    /// 3: yaw kept first; 1: plain least squares; 1e-4: tilt first, yaw
    /// given up first).
    #[arg(long, value_parser = super::number::weight)]
    yaw_weight: Option<f64>,
    /// Flip the LQR's sign (a broken controller, for testing the checks).
    #[arg(long, hide = true)]
    flip_sign: bool,
    /// Write an MCAP log (opens in Foxglove).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Write pictures (PNG and SVG) into this directory.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the summary as JSON to this file, or - for standard output.
    #[arg(long)]
    summary_json: Option<String>,
}

fn parse_to(text: &str) -> Result<[f64; 2]> {
    let v = super::model::parse_list("--to", text, 2)?;
    Ok([v[0], v[1]])
}

fn print_summary(s: &Summary) {
    let opt =
        |v: Option<f64>, unit: &str| v.map_or("never".to_string(), |v| format!("{v:.2} {unit}"));
    println!(
        "bbr sim: {} with {} ({} estimator, noise {}, {} kinematics), {:.1} s simulated at {:.0}x real time",
        s.scenario, s.controller, s.estimator, s.noise, s.kinematics, s.duration_s, s.sim_speed
    );
    println!(
        "  fell:                 {}",
        if s.fell {
            format!("yes, at {:.2} s", s.fell_at_s.unwrap_or(0.0))
        } else {
            "no".into()
        }
    );
    println!("  settling time:        {}", opt(s.settling_time_s, "s"));
    if s.position_settling_time_s.is_some() || s.scenario == "move" || s.scenario == "demo" {
        println!(
            "  position settles:     {} after the move starts (2.5%)",
            opt(s.position_settling_time_s, "s")
        );
    }
    println!(
        "  peak tilt:            {:.2} deg (RMS {:.3} deg)",
        s.peak_tilt_deg, s.rms_tilt_deg
    );
    println!(
        "  peak wheel torques:   {:.2} / {:.2} / {:.2} N m; saturated {:.1}% of the ticks",
        s.peak_torque_nm[0],
        s.peak_torque_nm[1],
        s.peak_torque_nm[2],
        s.saturated_fraction * 100.0
    );
    println!(
        "  final position:       ({:.3}, {:.3}) m",
        s.final_position_m[0], s.final_position_m[1]
    );
    if let Some(e) = s.position_error_m {
        println!("  position error:       {:.4} m", e);
    }
    println!(
        "  tilt estimation RMS:  {:.3} deg",
        s.rms_tilt_estimation_error_deg
    );
    if let Some(m) = &s.mpc {
        println!(
            "  mpc:                  {} plans, {} capped and {} failed solves; {} ticks on a plan, {} on the LQR fallback ({} fallbacks)",
            m.plans,
            m.capped_solves,
            m.solve_failures,
            m.tracking_ticks,
            m.fallback_ticks,
            m.fallback_events
        );
    }
}

/// Runs `bbr sim`.
pub fn run(args: &SimArgs) -> Result<std::process::ExitCode> {
    let loaded = args.model.load()?;
    let profile = args.noise.profile(loaded.config.motors.max_torque_nm);
    let estimator = match args.estimator {
        Some(e) => e,
        None if args.noise == NoiseKind::Off => EstimatorKind::Truth,
        None => EstimatorKind::Complementary,
    };
    let controller = args.controller;
    let lqr_gains = match &args.gains {
        Some(path) => Some(bbr_tools::design::gains_file::load_gains(
            path,
            &loaded.model,
            loaded.config.lqr.loop_rate_hz,
        )?),
        None => None,
    };
    if let Some(w) = args.yaw_weight {
        if args.allocation != AllocationKind::Qp {
            bail!("--yaw-weight needs --allocation qp");
        }
        if !(w.is_finite() && w > 0.0 && w <= 1e4) {
            bail!("--yaw-weight must be in (0, 1e4], got {w}");
        }
    }
    // The simulated robot, where it is not the one the design believes.
    let plant = super::plant_config::load("bbr sim", args.plant_config.as_deref(), &loaded.config)?;
    let (plant_params, plant_section) = (plant.params, plant.effects);
    let setup = SimSetup {
        params: *loaded.model.params(),
        kinematics: loaded.model.kinematics(),
        lqr: loaded.config.lqr.clone(),
        choices: LoopChoices {
            controller,
            siso_design: args
                .siso_design
                .unwrap_or(loaded.config.controller.siso_design),
            estimator,
            torque_filter: args.torque_filter,
            average_gyro: !args.no_gyro_average,
            lqr_gains,
            flip_lqr_sign: args.flip_sign,
            lqr_feedforward: !args.no_feedforward,
            allocation: match args.allocation {
                AllocationKind::Clip => AllocationMethod::Clip,
                AllocationKind::Qp => AllocationMethod::Qp {
                    yaw_weight: args.yaw_weight.unwrap_or(DEFAULT_YAW_WEIGHT),
                },
            },
            mpc: loaded.config.mpc.clone(),
            max_torque_nm: loaded.config.motors.max_torque_nm,
            calibration: loaded.config.controller.calibration(&loaded.config.motors),
            accel_compensation: args.accel_compensation,
        },
        profile,
        noise_name: args.noise.name().into(),
        seed: args.seed,
        safety: loaded.config.safety.limits(),
        reference: loaded.config.reference.limits()?,
        plant_params,
        effects: match args.plant_effects.as_str() {
            "config" => plant_section,
            name => bbr_plant::effects::PlantEffects::named(name)
                .map_err(|e| anyhow::anyhow!("--plant-effects: {e}"))?,
        },
    };
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let limits = loaded.config.reference.limits()?;
    let mut scenario = Scenario::new(
        args.scenario,
        args.duration,
        args.to.as_deref().map(parse_to).transpose()?,
        args.amplitude_deg,
        &limits,
    )?;
    if let Some(t) = &args.torque_offset {
        let v = super::model::parse_list("--torque-offset", t, 3)?;
        scenario.torque_offset_nm = nalgebra::Vector3::new(v[0], v[1], v[2]);
    }
    if let Some(seconds) = args.excite {
        scenario.excitation = Some(
            loaded
                .config
                .excitation(seconds)
                .map_err(|e| anyhow::anyhow!("--excite {seconds}: {e}"))?,
        );
    }
    if let Some(y) = args.yaw_deg {
        if controller == ControllerKind::Mpc && y != 0.0 {
            bail!("--yaw-deg: the MPC plans with the heading at 0; turn with --controller lqr");
        }
        scenario.yaw_target_rad = y.to_radians();
    }
    let mut writer = match &args.log {
        Some(path) => {
            let header = args
                .model
                .log_header(&loaded, &setup.profile, &setup.choices)?
                .simulated(args.seed);
            Some(LogWriter::create(path, &header, false)?)
        }
        None => None,
    };
    let mut records: Vec<TickRecord> = Vec::new();
    let keep = args.plot.is_some();
    let mut log_error = None;
    let bar = bbr_tools::progress::SimulatedTime::new(
        scenario.duration_s,
        &format!("bbr sim {}", scenario.kind.name()),
    );
    let summary = run_records(&setup, &scenario, |r, tick| {
        bar.at(tick.t_ns as f64 * 1e-9);
        if let Some(w) = writer.as_mut()
            && let Err(e) = w.write(r)
        {
            log_error.get_or_insert(e);
        }
        if keep {
            records.push(*tick);
        }
    })?;
    bar.finish();
    if let Some(e) = log_error {
        return Err(e.into());
    }
    if let Some(w) = writer {
        w.finish(0)?;
    }
    if let Some(dir) = &args.plot {
        let title = format!(
            "{} with {} ({} kinematics)",
            summary.scenario, summary.controller, summary.kinematics
        );
        write_plots(
            &records,
            scenario.setpoint_m(),
            loaded.config.motors.max_torque_nm,
            dir,
            &title,
        )?;
    }
    match args.summary_json.as_deref() {
        Some("-") => println!("{}", serde_json::to_string_pretty(&summary)?),
        Some(path) => {
            std::fs::write(path, serde_json::to_string_pretty(&summary)? + "\n")
                .with_context(|| format!("cannot write {path}"))?;
            print_summary(&summary);
        }
        None => print_summary(&summary),
    }
    Ok(std::process::ExitCode::SUCCESS)
}
