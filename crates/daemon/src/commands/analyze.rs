//! `bbr analyze`: robustness of the designed controllers to parameter
//! changes (chapter 6): sweeps of any parameter, and the thesis's whole
//! chapter with a report.

use super::model::{ConfigArg, KinematicsArg, ModelArgs};
use crate::config::Config;
use anyhow::{Context, Result, bail};
use bbr_core::siso::design::SisoSpec;
use bbr_plant::Kinematics;
use bbr_tools::analyze::plot::{Curves, GridMap, write_picture};
use bbr_tools::analyze::report::write_thesis_report;
use bbr_tools::analyze::thesis::{ThesisOptions, run_study};
use bbr_tools::analyze::worst_case::PlantForm;
use bbr_tools::analyze::{
    Axis, BodyRule, Controller, Nominal, Parameter, Rules, StepOptions, Sweep, SweepSpec, run_sweep,
};
use clap::{Args, Subcommand, ValueEnum};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// `bbr analyze ...`
#[derive(Debug, Subcommand)]
pub enum AnalyzeCommand {
    /// Sweeps one parameter, or two (a grid): whole-loop stability, the
    /// balancing loop's margins and the slowest pole at each point, the
    /// controllers designed once at the nominal parameters.
    Sweep(SweepArgs),
    /// Every sweep of chapter 6 for both controllers and both kinematics,
    /// with pictures like Fig. 6.1-6.16 and DIR/report.md.
    Thesis(ThesisArgs),
    /// The largest extra delay of the wheel torques each controller takes,
    /// from its implemented loops and in the nonlinear simulation.
    DelayMargin(super::analyze_delay::DelayMarginArgs),
    /// For each effect the thesis's model leaves out (slip, losses, the
    /// drive, sensor errors, deformation), the value at which each
    /// controller stops meeting requirement 4 or falls, in the nonlinear
    /// simulation.
    Effects(super::analyze_effects::EffectsArgs),
}

/// The controller on the command line.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ControllerArg {
    /// The LQR of Sec. 4.3 (the config's [lqr] section).
    Lqr,
    /// The SISO cascade of Sec. 4.4 (the thesis's design).
    Siso,
}

/// How m_b1 and l reach the model.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum BodyArg {
    /// Eq. 3.30-3.34 with l set directly: I_B' from the cuboids with the new
    /// m_b1, i_b_x = I_B' - m_b l^2 (the thesis's grid; negative above about 0.5 m).
    Thesis,
    /// The body's inertia about its centre of mass held; m_b1 changes m_b, l changes l.
    FixedInertia,
}

/// `bbr analyze sweep` arguments.
#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// The parameter: a key of `bbr model params --json` (SI, radians), or alpha_deg.
    #[arg(long)]
    param: String,
    /// First value (with --relative: a factor of the nominal value).
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::sweep_value)]
    from: f64,
    /// Last value.
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::sweep_value)]
    to: f64,
    /// Number of values.
    #[arg(long, default_value_t = 21, value_parser = super::number::sweep_steps)]
    steps: usize,
    /// --from and --to are factors of the nominal value (0.2 to 5 for 20%-500%).
    #[arg(long)]
    relative: bool,
    /// A second parameter, for a grid.
    #[arg(long, requires_all = ["from2", "to2"])]
    param2: Option<String>,
    /// First value of the second parameter.
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::sweep_value)]
    from2: Option<f64>,
    /// Last value of the second parameter.
    #[arg(long, allow_hyphen_values = true, value_parser = super::number::sweep_value)]
    to2: Option<f64>,
    /// Number of values of the second parameter.
    #[arg(long, default_value_t = 21, value_parser = super::number::sweep_steps)]
    steps2: usize,
    /// --from2 and --to2 are factors of the nominal value.
    #[arg(long)]
    relative2: bool,
    /// Which controller.
    #[arg(long, value_enum, default_value = "lqr")]
    controller: ControllerArg,
    /// How m_b1 and l reach the model.
    #[arg(long, value_enum, default_value = "thesis")]
    body: BodyArg,
    /// With m_s: I_S = 2/3 m_S r_S^2 follows it (Eq. 2.53), as the thesis's sweep did.
    #[arg(long)]
    i_s_follows_m_s: bool,
    /// Also run the nonlinear inverse step (10 deg, torques clipped at 3.75 N m) at every point.
    #[arg(long)]
    simulate: bool,
    /// With --simulate: run it on the linearized plant instead.
    #[arg(long, requires = "simulate")]
    linear_plant: bool,
    /// With --simulate and the SISO controller: keep the position loops running.
    #[arg(long, requires = "simulate")]
    position_control: bool,
    /// Write the rows as CSV (- for standard output).
    #[arg(long)]
    csv: Option<String>,
    /// Draw the sweep (PNG or SVG by the extension): margin curves, or the stability map of a grid.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `bbr analyze thesis` arguments.
#[derive(Debug, Args)]
pub struct ThesisArgs {
    #[command(flatten)]
    config: ConfigArg,
    /// Only this kinematics (default: both, the thesis's and the physical one).
    #[arg(long, value_enum)]
    kinematics: Option<KinematicsArg>,
    /// The report's directory.
    #[arg(long, default_value = "analyze-thesis")]
    out: PathBuf,
    /// A coarser grid (2 kg x 2 cm) for a quick look.
    #[arg(long)]
    quick: bool,
}

fn progress() -> bool {
    std::io::stderr().is_terminal()
}

fn fmt(v: f64, digits: usize) -> String {
    if v.is_nan() {
        "-".into()
    } else if v.is_infinite() {
        "inf".into()
    } else {
        format!("{v:.digits$}")
    }
}

fn print_sweep(s: &Sweep) {
    println!(
        "{} controller, {} kinematics; loop: {}",
        s.controller.name().to_uppercase(),
        s.kinematics,
        match s.controller {
            Controller::Lqr => "broken at the pitch plant input (whole state feedback)",
            Controller::Siso => "the pitch loop P K",
        }
    );
    println!("holds fixed: {}", s.holds_fixed());
    println!(
        "nominal: stable {}, gain margin {} dB, phase margin {} deg, slowest pole {} {:+.4}i rad/s",
        s.nominal.stable,
        fmt(s.nominal.balancing.gain_margin_db, 2),
        fmt(s.nominal.balancing.phase_margin_deg, 2),
        fmt(s.nominal.slowest_pole.re, 4),
        s.nominal.slowest_pole.im
    );
    let keys = s.keys();
    let mut head: Vec<String> = keys.iter().map(|k| format!("{k:>12}")).collect();
    head.extend(
        [
            "stable",
            "slowest re",
            "slowest im",
            "GM up dB",
            "GM dn dB",
            "PM deg",
            "alt PM",
        ]
        .iter()
        .map(|h| format!("{h:>10}")),
    );
    let simulated = s.rows.iter().any(|r| r.step.is_some());
    if simulated {
        head.push(format!(
            "{:>10} {:>9} {:>9}",
            "balances", "max tilt", "peak N m"
        ));
    }
    println!("{}", head.join(" "));
    for r in &s.rows {
        let mut c: Vec<String> = keys
            .iter()
            .map(|k| format!("{:>12}", fmt(r.value(k).unwrap_or(f64::NAN), 4)))
            .collect();
        match &r.result {
            Some(p) => {
                c.push(format!("{:>10}", if p.stable { "yes" } else { "NO" }));
                for (v, d) in [
                    (p.slowest_pole.re, 4),
                    (p.slowest_pole.im, 4),
                    (p.balancing.gain_margin_db, 2),
                    (p.balancing.gain_margin_down_db, 2),
                    (p.balancing.phase_margin_deg, 2),
                    (p.alternative.phase_margin_deg, 2),
                ] {
                    c.push(format!("{:>10}", fmt(v, d)));
                }
            }
            None => c.push(format!("{:>10}", "infeasible")),
        }
        if let Some(st) = &r.step {
            c.push(format!(
                "{:>10} {:>9} {:>9}",
                match st.breakdown_tilt_deg {
                    Some(_) => "breakdown",
                    None if st.balances => "yes",
                    None => "NO",
                },
                fmt(st.max_tilt_deg, 2),
                fmt(st.peak_demanded_nm, 2)
            ));
        }
        if !r.note.is_empty() {
            c.push(format!("  ({})", r.note));
        }
        println!("{}", c.join(" "));
    }
}

fn sweep(args: &SweepArgs) -> Result<ExitCode> {
    let loaded = args.model.load()?;
    let base = &loaded.params;
    let parameter = Parameter::parse(&args.param).context("--param")?;
    let axis = Axis::new(
        parameter,
        args.from,
        args.to,
        args.steps,
        args.relative,
        base,
    )?;
    let axis2 = match &args.param2 {
        Some(name) => {
            let (Some(from), Some(to)) = (args.from2, args.to2) else {
                bail!("--param2 needs --from2 and --to2");
            };
            let p = Parameter::parse(name).context("--param2")?;
            if p.key() == parameter.key() {
                bail!("--param2 must differ from --param ({name})");
            }
            Some(Axis::new(p, from, to, args.steps2, args.relative2, base)?)
        }
        None => None,
    };
    let spec = SweepSpec {
        axis,
        axis2,
        rules: Rules {
            body: match args.body {
                BodyArg::Thesis => BodyRule::Thesis,
                BodyArg::FixedInertia => BodyRule::FixedInertia,
            },
            i_s_follows_m_s: args.i_s_follows_m_s,
        },
    };
    let controller = match args.controller {
        ControllerArg::Lqr => Controller::Lqr,
        ControllerArg::Siso => Controller::Siso,
    };
    let nominal = Nominal::design(
        &base.model,
        loaded.model.kinematics(),
        &loaded.config.lqr,
        &SisoSpec::thesis(),
    )?;
    let opts = StepOptions {
        plant: if args.linear_plant {
            PlantForm::Linear
        } else {
            PlantForm::Nonlinear
        },
        siso_position_control: args.position_control,
        max_torque_nm: loaded.config.motors.max_torque_nm,
        ..StepOptions::default()
    };
    let s = run_sweep(
        base,
        &nominal,
        controller,
        &spec,
        args.simulate.then_some(&opts),
        progress(),
    )?;
    if let Some(path) = &args.plot {
        if s.spec.axis2.is_some() {
            write_picture(
                path,
                &GridMap {
                    title: format!(
                        "{} controller, {} kinematics: {} x {}",
                        controller.name().to_uppercase(),
                        s.kinematics,
                        s.keys().join(" x "),
                        spec.rules.body.name()
                    ),
                    sweep: &s,
                },
            )?;
        } else {
            write_picture(
                path,
                &Curves::of_sweep(
                    &s,
                    &format!(
                        "{} controller, {} kinematics: phase margin over {}",
                        controller.name().to_uppercase(),
                        s.kinematics,
                        parameter.key()
                    ),
                ),
            )?;
        }
    }
    match args.csv.as_deref() {
        Some("-") => print!("{}", s.to_csv()),
        Some(path) => {
            std::fs::write(path, s.to_csv()).with_context(|| format!("cannot write {path}"))?
        }
        None => {}
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&s.to_json())?);
    } else if args.csv.as_deref() != Some("-") {
        print_sweep(&s);
    }
    Ok(ExitCode::SUCCESS)
}

fn thesis(args: &ThesisArgs) -> Result<ExitCode> {
    let config = Config::load_or_embedded(args.config.config.as_deref())?;
    let base = config.robot_params()?;
    let kinematics = match args.kinematics {
        Some(KinematicsArg::Thesis) => vec![Kinematics::Thesis],
        Some(KinematicsArg::Physical) => vec![Kinematics::Physical],
        None => vec![Kinematics::Thesis, Kinematics::Physical],
    };
    let opts = ThesisOptions {
        progress: progress(),
        ..if args.quick {
            ThesisOptions {
                mass_step_kg: 2.0,
                l_step_m: 0.02,
                inertia_steps: 25,
                m_s_steps: 10,
                alpha_steps: 45,
                balance_scan_step_m: 0.1,
                progress: false,
            }
        } else {
            ThesisOptions::default()
        }
    };
    let mut studies = Vec::new();
    for k in kinematics {
        if opts.progress {
            eprintln!("chapter 6 with the {} kinematics", k.name());
        }
        studies.push(run_study(
            &base,
            k,
            &config.lqr,
            &SisoSpec::thesis(),
            &opts,
        )?);
    }
    let files = write_thesis_report(&args.out, &studies)?;
    println!("wrote {} files into {}", files.len(), args.out.display());
    if let Some(r) = files.first() {
        println!("report: {}", r.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `bbr analyze ...`.
pub fn run(cmd: &AnalyzeCommand) -> Result<ExitCode> {
    match cmd {
        AnalyzeCommand::Sweep(args) => sweep(args),
        AnalyzeCommand::Thesis(args) => thesis(args),
        AnalyzeCommand::DelayMargin(args) => {
            super::analyze_delay::run(args).map(|()| ExitCode::SUCCESS)
        }
        AnalyzeCommand::Effects(args) => {
            super::analyze_effects::run(args).map(|()| ExitCode::SUCCESS)
        }
    }
}
