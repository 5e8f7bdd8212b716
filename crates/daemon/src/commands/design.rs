//! `bbr design`: the requirement check of the controllers and their Bode plots.

use super::model::ModelArgs;
use anyhow::Result;
use bbr_robot::settings::SisoDesignKind;
use bbr_tools::design::check::{Report, check_lqr, check_siso};
use bbr_tools::design::implemented::{GyroAverage, Implementation};
use bbr_tools::design::implemented_check;
use clap::{Args, Subcommand, ValueEnum};
use std::process::ExitCode;

/// `bbr design ...`
#[derive(Debug, Subcommand)]
pub enum DesignCommand {
    /// The five requirements of Sec. 4.2.1 for a controller; exit status 1 when one fails.
    Check(CheckArgs),
    /// A loop's Bode plot (SVG) and its numbers (CSV), with its margins.
    Bode(LoopPictureArgs),
    /// The FIR torque filter of Sec. 5.1.2: its taps, magnitude and phase.
    Filter(FilterArgs),
    /// A loop's |S| and |T| with the bounds of requirements 2 and 3 (Fig. 4.3-4.5).
    Sensitivity(LoopPictureArgs),
    /// The LQR for several ρ: each inverse step overlaid, with its verdicts (Fig. 4.2).
    RhoSweep(RhoSweepArgs),
}

/// `bbr design filter` arguments.
#[derive(Debug, Args)]
pub struct FilterArgs {
    /// Write the magnitude and phase plot here (SVG).
    #[arg(long)]
    svg: Option<std::path::PathBuf>,
    /// Write the numbers here (CSV, - for standard output).
    #[arg(long)]
    csv: Option<String>,
}

fn filter(args: &FilterArgs) -> Result<ExitCode> {
    use bbr_core::filter::fir::response;
    use bbr_core::filter::fir_design::{LowPassReport, LowPassSpec, thesis_torque_fir};
    use bbr_tools::design::bode_plot::{BodeRow, to_csv, write_svg};
    let taps = thesis_torque_fir()?;
    let fs_hz = 200.0;
    let mut phase_unwrapped = 0.0;
    let mut prev = 0.0;
    let rows: Vec<BodeRow> = (1..=1000)
        .map(|i| {
            let f = i as f64 * 0.1;
            let r = response(&taps, f, fs_hz);
            let mut d = r.phase_rad - prev;
            while d > std::f64::consts::PI {
                d -= 2.0 * std::f64::consts::PI;
            }
            while d < -std::f64::consts::PI {
                d += 2.0 * std::f64::consts::PI;
            }
            phase_unwrapped += d;
            prev = r.phase_rad;
            BodeRow {
                frequency_hz: f,
                magnitude_db: r.magnitude_db.max(-120.0),
                phase_deg: phase_unwrapped.to_degrees(),
            }
        })
        .collect();
    if let Some(svg) = &args.svg {
        write_svg(
            &rows,
            "FIR torque filter (Sec. 5.1.2): 5 taps at 200 Hz",
            None,
            svg,
        )?;
    }
    match args.csv.as_deref() {
        Some("-") => {
            print!("{}", to_csv(&rows));
            return Ok(ExitCode::SUCCESS);
        }
        Some(path) => std::fs::write(path, to_csv(&rows))
            .map_err(|e| anyhow::anyhow!("cannot write {path}: {e}"))?,
        None => {}
    }
    let spec = LowPassSpec::thesis_torque();
    let rep = LowPassReport::measure(&taps, &spec, 2000);
    println!("FIR torque filter, 200 Hz, pass band to 17 Hz, stop band from 28 Hz");
    println!("  taps: {taps:?}");
    println!(
        "  pass band: {:.2} to {:.2} dB; at 17 Hz {:.2} dB",
        rep.pass_min_db, rep.pass_max_db, rep.pass_edge_db
    );
    println!(
        "  stop band (28-100 Hz): at most {:.2} dB (at {:.1} Hz)",
        rep.stop_max_db, rep.stop_max_at_hz
    );
    println!(
        "  group delay: {:.1} samples = {:.1} ms",
        rep.group_delay_samples,
        rep.group_delay_s * 1e3
    );
    Ok(ExitCode::SUCCESS)
}

/// The loop on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum LoopArg {
    /// Pitch (the LQR: the loop broken at the pitch input).
    Pitch,
    /// Yaw.
    Yaw,
    /// Position (SISO only).
    Position,
}

/// A single controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum OneControllerArg {
    /// The LQR.
    Lqr,
    /// The SISO cascade.
    Siso,
}

/// Which loop of which controller, continuous or as implemented.
#[derive(Debug, Args)]
pub struct LoopSelect {
    #[command(flatten)]
    model: ModelArgs,
    /// Which loop.
    #[arg(long = "loop", value_enum)]
    loop_name: LoopArg,
    /// Which controller.
    #[arg(long, value_enum, default_value = "siso")]
    controller: OneControllerArg,
    /// The continuous loop, as the thesis draws it (default: the loop as
    /// implemented, as `bbr design check` judges it: discrete, delayed,
    /// filtered, to the Nyquist frequency).
    #[arg(long)]
    continuous: bool,
    /// The SISO cascade (default: the config's `[controller]
    /// siso_design`, shipped `implementable`).
    #[arg(long, value_enum)]
    siso_design: Option<SisoDesignKind>,
}

/// `bbr design bode` and `bbr design sensitivity` arguments: a loop and
/// where its picture and numbers go.
#[derive(Debug, Args)]
pub struct LoopPictureArgs {
    #[command(flatten)]
    select: LoopSelect,
    /// Write the picture here (SVG).
    #[arg(long)]
    svg: Option<std::path::PathBuf>,
    /// Write the numbers here (CSV, - for standard output).
    #[arg(long)]
    csv: Option<String>,
}

/// `bbr design rho-sweep` arguments.
#[derive(Debug, Args)]
pub struct RhoSweepArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The values of ρ (default: the thesis's 0.01, 0.1, 1, 10, 100); the
    /// other weights are the config's `[lqr]`.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = super::number::rho)]
    rho: Vec<f64>,
    /// Write the picture here (SVG).
    #[arg(long)]
    svg: Option<std::path::PathBuf>,
    /// Write the pitch of every run every 10 ms here (CSV, - for standard output).
    #[arg(long)]
    csv: Option<String>,
}

/// The controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ControllerArg {
    /// The LQR of Sec. 4.3 (the config's [lqr] section).
    Lqr,
    /// The SISO cascade of Sec. 4.4 (the thesis's controllers).
    Siso,
    /// Both.
    Both,
}

/// `bbr design check` arguments.
#[derive(Debug, Args)]
pub struct CheckArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Which controller.
    #[arg(long, value_enum, default_value = "both")]
    controller: ControllerArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Only the continuous loops, as the thesis judges them (default: the
    /// loops as implemented beside them: the discrete controller at the
    /// loop rate, the zero-order hold, `[controller]
    /// computation_delay_ticks`, the gyro average and the FIR when enabled).
    #[arg(long)]
    continuous: bool,
    /// The SISO cascade (default: the config's `[controller]
    /// siso_design`, shipped `implementable`; `thesis` for Sec. 4.4 as
    /// printed).
    #[arg(long, value_enum)]
    siso_design: Option<SisoDesignKind>,
}

/// The SISO design `arg` names, or the config's.
fn siso_design(loaded: &super::model::Loaded, arg: Option<SisoDesignKind>) -> SisoDesignKind {
    arg.unwrap_or(loaded.config.controller.siso_design)
}

/// How the configured loop runs, for the implemented loops' check: the
/// loop rate, the delay, the thesis's IMU (gyro at 760 Hz, averaged over
/// the tick when `average_gyro`), the FIR when `torque_filter`.
fn implementation(config: &crate::config::Config) -> Result<Implementation> {
    implementation_of(
        config,
        config.controller.average_gyro,
        config.controller.torque_filter,
    )
}

/// [`implementation`] with the gyro average and the FIR as a run chose them.
pub(crate) fn implementation_of(
    config: &crate::config::Config,
    average_gyro: bool,
    torque_filter: bool,
) -> Result<Implementation> {
    let imu = bbr_plant::sensors::profile::SensorProfile::thesis().imu;
    let rate_hz = config.lqr.loop_rate_hz;
    let gyro_average = (average_gyro && imu.oversampling).then(|| GyroAverage {
        raw_rate_hz: imu.raw_rate_hz,
        samples: (imu.raw_rate_hz / rate_hz).round().max(1.0) as usize,
    });
    let torque_fir = if torque_filter {
        Some(bbr_core::filter::fir_design::thesis_torque_fir()?.to_vec())
    } else {
        None
    };
    Ok(Implementation {
        dt_s: 1.0 / rate_hz,
        delay_ticks: config.controller.computation_delay_ticks as usize,
        gyro_average,
        torque_fir,
        gamma: bbr_robot::estimator::COMPLEMENTARY_GAMMA,
        extra_delay_s: 0.0,
    })
}

/// The controllers whose loops, as `choices` run them on `loaded`'s robot,
/// are unstable (`bbr design check`'s implemented loops: the LQR's, which
/// the MPC tracks with, and the SISO cascade's), each with the reason in
/// words. The daemon refuses to start with one and does not build one to
/// switch to: such a loop throws the robot over at the first arm (the SISO
/// cascade with the torque FIR's 10 ms, issue 14).
pub fn unstable_controllers(
    loaded: &super::model::Loaded,
    choices: &bbr_robot::assemble::LoopChoices,
) -> Result<Vec<(bbr_robot::control_loop::ControllerKind, String)>> {
    use bbr_robot::control_loop::ControllerKind;
    let imp = implementation_of(&loaded.config, choices.average_gyro, choices.torque_filter)?;
    let lqr = implemented_check::lqr_loops(&loaded.model, &loaded.config.lqr, &imp)?;
    let siso = implemented_check::siso_loops(&loaded.model, &choices.siso_design.spec(), &imp)?
        .into_iter()
        .map(|(s, l, _)| (s, l))
        .collect::<Vec<_>>();
    let why = |loops: &[(String, bbr_tools::design::implemented::DiscreteLoop)]| {
        loops.iter().find_map(|(subject, l)| {
            let r = l.spectral_radius(1.0);
            (r >= 1.0).then(|| {
                format!(
                    "the {} is unstable as this configuration runs it ({}; largest closed-loop |z| {r:.4}; see `bbr design check`)",
                    subject.trim_end_matches(", implemented"),
                    imp.describe()
                )
            })
        })
    };
    let mut out = Vec::new();
    if let Some(w) = why(&lqr) {
        out.push((ControllerKind::Lqr, w.clone()));
        out.push((ControllerKind::Mpc, w));
    }
    if let Some(w) = why(&siso) {
        out.push((ControllerKind::Siso, w));
    }
    Ok(out)
}

fn print_report(r: &Report) {
    println!(
        "{} controller{}, {} kinematics: {}",
        r.controller.to_uppercase(),
        r.design
            .as_ref()
            .map_or(String::new(), |d| format!(" ({d} design)")),
        r.kinematics,
        if r.pass() {
            "all requirements met"
        } else {
            "REQUIREMENTS NOT MET"
        }
    );
    for row in &r.rows {
        let value = row.value.map_or_else(
            || {
                if row.note.contains("infinite") {
                    "inf".to_string()
                } else {
                    "-".to_string()
                }
            },
            |v| format!("{v:.3}"),
        );
        println!(
            "  [{}] {:<4} R{} {:<32} {:<30} {:>9} {:<4} {:<28} {}",
            if row.pass { "ok" } else { "!!" },
            "",
            row.requirement,
            row.subject,
            row.quantity,
            value,
            row.unit,
            row.bound,
            row.note
        );
    }
}

/// The loop a command draws.
enum Chosen {
    /// The thesis's continuous loop gain.
    Continuous(bbr_core::TransferFunction),
    /// The loop as implemented, and how.
    Implemented(
        Box<bbr_tools::design::implemented::DiscreteLoop>,
        Implementation,
    ),
}

fn choose(sel: &LoopSelect) -> Result<(super::model::Loaded, Chosen)> {
    use bbr_tools::design::check::{LoopName, lqr_loop, siso_loop};
    let loaded = sel.model.load()?;
    let which = match sel.loop_name {
        LoopArg::Pitch => LoopName::Pitch,
        LoopArg::Yaw => LoopName::Yaw,
        LoopArg::Position => LoopName::Position,
    };
    if sel.controller == OneControllerArg::Lqr && which == LoopName::Position {
        anyhow::bail!(
            "the LQR has no separate position loop: its pitch-input loop (--loop pitch) includes the position feedback"
        );
    }
    let chosen = if sel.continuous {
        Chosen::Continuous(match sel.controller {
            OneControllerArg::Lqr => lqr_loop(&loaded.model, &loaded.config.lqr, which)?
                .ok_or_else(|| anyhow::anyhow!("no such LQR loop"))?,
            OneControllerArg::Siso => siso_loop(
                &loaded.model,
                &siso_design(&loaded, sel.siso_design).spec(),
                which,
            )?,
        })
    } else {
        let imp = implementation(&loaded.config)?;
        let loops = match sel.controller {
            OneControllerArg::Lqr => {
                implemented_check::lqr_loops(&loaded.model, &loaded.config.lqr, &imp)?
            }
            OneControllerArg::Siso => implemented_check::siso_loops(
                &loaded.model,
                &siso_design(&loaded, sel.siso_design).spec(),
                &imp,
            )?
            .into_iter()
            .map(|(s, l, _)| (s, l))
            .collect(),
        };
        let key = match which {
            LoopName::Pitch => "pitch",
            LoopName::Yaw => "yaw",
            LoopName::Position => "position",
        };
        let (_, l) = loops
            .into_iter()
            .find(|(s, _)| s.contains(key))
            .ok_or_else(|| anyhow::anyhow!("no implemented {key} loop"))?;
        Chosen::Implemented(Box::new(l), imp)
    };
    Ok((loaded, chosen))
}

fn title(sel: &LoopSelect, loaded: &super::model::Loaded) -> String {
    format!(
        "{:?} loop, {:?} controller, {} kinematics",
        sel.loop_name,
        sel.controller,
        loaded.model.kinematics().name()
    )
}

fn write_csv(csv: Option<&str>, text: &str) -> Result<()> {
    match csv {
        Some("-") => print!("{text}"),
        Some(path) => {
            std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {path}: {e}"))?
        }
        None => {}
    }
    Ok(())
}

fn sensitivity(args: &LoopPictureArgs) -> Result<ExitCode> {
    use bbr_core::siso::design::Requirements;
    use bbr_tools::design::sensitivity_plot::{
        continuous_rows, discrete_rows, max_s_db_up_to, to_csv, write_svg,
    };
    let (loaded, chosen) = choose(&args.select)?;
    let req = match args.select.loop_name {
        LoopArg::Position => Requirements::position(),
        _ => Requirements::attitude(),
    };
    let (rows, how) = match &chosen {
        Chosen::Continuous(l) => (
            continuous_rows(l, 10.0 * req.noise_band_hz),
            "continuous loop (the thesis's)".to_string(),
        ),
        Chosen::Implemented(l, imp) => (
            discrete_rows(l),
            format!("as implemented: {}", imp.describe()),
        ),
    };
    let title = title(&args.select, &loaded);
    if let Some(svg) = &args.svg {
        write_svg(&rows, &req, &title, svg)?;
    }
    write_csv(args.csv.as_deref(), &to_csv(&rows))?;
    if args.csv.as_deref() != Some("-") {
        println!("{title}");
        println!("  {how}");
        if let Some(s) = max_s_db_up_to(&rows, req.disturbance_band_hz) {
            println!(
                "  max |S| up to {} Hz: {s:.2} dB (requirement 2: <= {} dB)",
                req.disturbance_band_hz, req.max_sensitivity_db
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn rho_sweep(args: &RhoSweepArgs) -> Result<ExitCode> {
    use bbr_tools::design::rho_sweep::{THESIS_RHOS, legend, sweep, to_csv, write_svg};
    let loaded = args.model.load()?;
    let rhos = if args.rho.is_empty() {
        THESIS_RHOS.to_vec()
    } else {
        args.rho.clone()
    };
    let runs = sweep(
        &loaded.model,
        &loaded.config.lqr,
        &rhos,
        loaded.config.motors.max_torque_nm,
    )?;
    let title = format!(
        "LQR inverse step for several rho, {} kinematics",
        loaded.model.kinematics().name()
    );
    if let Some(svg) = &args.svg {
        write_svg(&runs, &title, svg)?;
    }
    // The linear step is sampled at 1 ms: every tenth sample is 10 ms.
    write_csv(args.csv.as_deref(), &to_csv(&runs, 10))?;
    if args.csv.as_deref() != Some("-") {
        println!("{title}");
        for r in &runs {
            println!(
                "  {} (peak wheel torque {:.2} N m)",
                legend(r),
                r.peak_wheel_nm
            );
            for f in &r.failed {
                println!("      fails {f}");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn bode(args: &LoopPictureArgs) -> Result<ExitCode> {
    use bbr_tools::design::bode_plot::{
        BodeMarkers, bode_rows, discrete_bode_rows, to_csv, write_svg,
    };
    use bbr_tools::design::check::loop_margins;
    let (loaded, chosen) = choose(&args.select)?;
    let (rows, markers, m) = match &chosen {
        Chosen::Continuous(l) => {
            // The loop is sampled at the loop rate: its Nyquist frequency ends the plot.
            let nyquist_hz = loaded.config.lqr.loop_rate_hz / 2.0;
            let m = loop_margins(l)?;
            (
                bode_rows(l, nyquist_hz),
                BodeMarkers::of(&m),
                Summary::of(&m),
            )
        }
        Chosen::Implemented(l, imp) => {
            let m = l.margins();
            (
                discrete_bode_rows(l),
                BodeMarkers::of_discrete(&m),
                Summary::of_discrete(&m, imp),
            )
        }
    };
    let title = title(&args.select, &loaded);
    if let Some(svg) = &args.svg {
        write_svg(&rows, &title, Some(&markers), svg)?;
    }
    write_csv(args.csv.as_deref(), &to_csv(&rows))?;
    if args.csv.as_deref() != Some("-") {
        println!("{title}");
        for line in &m.lines {
            println!("  {line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// What `bbr design bode` prints of a loop's margins.
struct Summary {
    lines: Vec<String>,
}

impl Summary {
    fn of(m: &bbr_core::lti::freq::Margins) -> Self {
        let gm = |g: Option<bbr_core::lti::freq::GainMargin>| {
            g.map_or("undefined (closed loop unstable)".to_string(), |g| {
                format!("{:.2} dB", g.db)
            })
        };
        Self {
            lines: vec![
                "continuous loop (the thesis's)".to_string(),
                format!("closed loop stable: {}", m.closed_loop_stable),
                format!(
                    "crossover: {}",
                    m.crossover_hz()
                        .map_or("none".into(), |f| format!("{f:.3} Hz"))
                ),
                format!("phase margin: {:.2} deg", m.phase_margin_deg),
                format!(
                    "gain margin: up {}, down {}",
                    gm(m.upward_gain_margin),
                    gm(m.downward_gain_margin)
                ),
                format!("modulus margin: {:.3}", m.modulus_margin),
            ],
        }
    }

    fn of_discrete(
        m: &bbr_tools::design::implemented::DiscreteMargins,
        imp: &Implementation,
    ) -> Self {
        let gm = |g: Option<f64>| {
            g.map_or("undefined (closed loop unstable)".to_string(), |g| {
                format!("{g:.2} dB")
            })
        };
        Self {
            lines: vec![
                format!("as implemented: {}", imp.describe()),
                format!(
                    "closed loop stable: {} (largest |z| {:.4})",
                    m.closed_loop_stable, m.spectral_radius
                ),
                format!(
                    "crossover: {}",
                    m.crossover_hz
                        .map_or("none".into(), |f| format!("{f:.3} Hz"))
                ),
                format!("phase margin: {:.2} deg", m.phase_margin_deg),
                format!(
                    "gain margin: up {}, down {}",
                    gm(m.gain_increase_db()),
                    gm(m.gain_decrease_db())
                ),
                format!("modulus margin: {:.3}", m.modulus_margin),
            ],
        }
    }
}

/// Runs `bbr design ...`.
pub fn run(cmd: &DesignCommand) -> Result<ExitCode> {
    match cmd {
        DesignCommand::Bode(args) => bode(args),
        DesignCommand::Sensitivity(args) => sensitivity(args),
        DesignCommand::RhoSweep(args) => rho_sweep(args),
        DesignCommand::Filter(args) => filter(args),
        DesignCommand::Check(args) => {
            let loaded = args.model.load()?;
            let imp = implementation(&loaded.config)?;
            let mut reports = Vec::new();
            if args.controller != ControllerArg::Siso {
                let mut r = check_lqr(
                    &loaded.model,
                    &loaded.config.lqr,
                    loaded.config.motors.max_torque_nm,
                )?
                .0;
                if !args.continuous {
                    r.rows.extend(implemented_check::check_lqr(
                        &loaded.model,
                        &loaded.config.lqr,
                        &imp,
                    )?);
                }
                reports.push(r);
            }
            if args.controller != ControllerArg::Lqr {
                let design = siso_design(&loaded, args.siso_design);
                let spec = design.spec();
                let mut r = check_siso(&loaded.model, &spec, loaded.config.motors.max_torque_nm)?.0;
                r.design = Some(design.name().to_string());
                if !args.continuous {
                    r.rows
                        .extend(implemented_check::check_siso(&loaded.model, &spec, &imp)?);
                }
                reports.push(r);
            }
            if args.json {
                println!("{}", serde_json::to_string_pretty(&reports)?);
            } else {
                for r in &reports {
                    print_report(r);
                }
            }
            Ok(if reports.iter().all(Report::pass) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
