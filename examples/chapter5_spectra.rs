//! The chapter 5 story in simulation: the wheel torque's spectrum in station
//! keeping with the `thesis` gyro noise, raw, with the gyro averaged, and
//! with the average and the FIR. Writes docs/chapter5-torque-spectra.svg.
//! `cargo run --release --example chapter5_spectra`

use bbr_daemon::config::Config;
use bbr_plant::Kinematics;
use bbr_plant::sensors::profile::SensorProfile;
use bbr_robot::assemble::LoopChoices;
use bbr_sim::run::{SimSetup, run};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use bbr_tools::spectrum::{band_power_above, power_spectrum, write_spectra_svg};

fn main() -> anyhow::Result<()> {
    let config = Config::load_or_embedded(None)?;
    let params = config.robot_params()?.model;
    let scenario = Scenario::new(
        ScenarioKind::Station,
        Some(10.0),
        None,
        None,
        &config.reference.limits()?,
    )?;
    let mut spectra = Vec::new();
    let cases = [
        ("newest gyro sample, no filter", false, false),
        ("gyro averaged (760 Hz -> 200 Hz)", true, false),
        ("gyro averaged + FIR", true, true),
    ];
    for (name, average_gyro, torque_filter) in cases {
        let setup = SimSetup {
            params,
            kinematics: Kinematics::Physical,
            lqr: config.lqr.clone(),
            choices: LoopChoices {
                average_gyro,
                torque_filter,
                ..LoopChoices::default()
            },
            profile: SensorProfile::thesis(),
            noise_name: "thesis".into(),
            seed: 1,
            safety: bbr_robot::safety::SafetyLimits::default(),
            reference: bbr_robot::settings::ReferenceConfig::default()
                .limits()
                .expect("the default reference limits"),
        };
        let mut tau = Vec::new();
        let s = run(&setup, &scenario, |r| tau.push(r.tau_command_nm[0]))?;
        let spectrum = power_spectrum(&tau[200..], 200.0);
        println!(
            "{name}: power above 20 Hz {:.3e} N^2 m^2, fell {}",
            band_power_above(&spectrum, 20.0),
            s.fell
        );
        spectra.push((name, spectrum));
    }
    let series: Vec<(&str, &[(f64, f64)])> =
        spectra.iter().map(|(n, s)| (*n, s.as_slice())).collect();
    let out =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/chapter5-torque-spectra.svg");
    write_spectra_svg(
        &series,
        "Wheel 1 torque in station keeping, thesis gyro noise (LQR, rho = 0.25)",
        &out,
    )?;
    println!("wrote {}", out.display());
    Ok(())
}
