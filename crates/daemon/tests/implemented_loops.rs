//! Issue 14, must-show 1: the loops as they run, judged by `bbr design
//! check` beside the continuous ones, and one discrete margin checked
//! against independent computations: the phase of the discretised open
//! loop at crossover, formed here as a product of the blocks' z-domain
//! responses (not from the assembled state space), and a closed-loop pole
//! test at the gain margin (bisection on the eigenvalues of the loop closed
//! with a gain, no frequency response).

#[path = "config_common/mod.rs"]
mod config_common;

use bbr_core::siso::design::SisoSpec;
use bbr_daemon::config::Config;
use bbr_plant::torque::decoupling_matrix;
use bbr_plant::{BallBot, Kinematics, LinearModel};
use bbr_robot::lqr_design::design as design_lqr;
use bbr_tools::design::implemented::{DiscreteLoop, GyroAverage, Implementation};
use bbr_tools::design::implemented_check::{lqr_loops, siso_loops};
use bbr_tools::design::plane::Plane;
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::PI;
use std::process::Command;

const BBR: &str = env!("CARGO_BIN_EXE_bbr");

fn config() -> Config {
    Config::load_or_embedded(None).unwrap()
}

fn model() -> BallBot {
    BallBot::new(config().robot_params().unwrap().model, Kinematics::Physical)
}

/// The shipped config's implementation: 200 Hz, one tick, the gyro's 4
/// samples at 760 Hz averaged, γ 0.99, no FIR.
fn shipped() -> Implementation {
    Implementation {
        dt_s: 0.005,
        delay_ticks: 1,
        gyro_average: Some(GyroAverage {
            raw_rate_hz: 760.0,
            samples: 4,
        }),
        torque_fir: None,
        gamma: 0.99,
        extra_delay_s: 0.0,
    }
}

fn with_fir(delay_ticks: usize) -> Implementation {
    Implementation {
        delay_ticks,
        torque_fir: Some(
            bbr_core::filter::fir_design::thesis_torque_fir()
                .unwrap()
                .to_vec(),
        ),
        ..shipped()
    }
}

fn all_loops(imp: &Implementation) -> Vec<(String, DiscreteLoop)> {
    let m = model();
    let mut v = lqr_loops(&m, &config().lqr, imp).unwrap();
    v.extend(
        siso_loops(&m, &SisoSpec::thesis(), imp)
            .unwrap()
            .into_iter()
            .map(|(s, l, _)| (s, l)),
    );
    // The implementable cascade differs in its position loop alone.
    v.extend(
        siso_loops(&m, &SisoSpec::implementable(), imp)
            .unwrap()
            .into_iter()
            .filter(|(s, _, _)| s.starts_with("SISO position"))
            .map(|(s, l, _)| (format!("{s} (implementable design)"), l)),
    );
    v
}

/// The LQR's y-plane loop at `f_hz`, as a product of the blocks:
/// the plant's ZOH response, the averaged gyro read from the last
/// interval, the complementary filter, the differenced odometry, the gains,
/// the FIR and the delay, each in z.
fn lqr_pitch_loop_by_blocks(imp: &Implementation, f_hz: f64) -> Complex<f64> {
    let m = model();
    let gains = design_lqr(&m, &config().lqr).unwrap();
    let lin = LinearModel::upright(&m).unwrap();
    let p = m.params();
    let dec = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let k = dec.try_inverse().unwrap() * gains.k_discrete;
    let (kp, kpsi, kv, kw) = (k[(0, 1)], k[(0, 2)], k[(0, 6)], k[(0, 7)]);
    let pl = Plane::y(&lin, &dec);
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            0.0, pl.c, 0.0, 0.0, //
            0.0, pl.a, 0.0, 0.0,
        ],
    );
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, pl.d, pl.b]);
    let hold = |t: f64| bbr_core::lti::discretize::zoh(&a, &b, t).unwrap();
    let t = imp.dt_s;
    let (phi, gam) = hold(t);
    let z = Complex::from_polar(1.0, 2.0 * PI * f_hz * t);
    let c = |x: f64| Complex::new(x, 0.0);
    // X = (zI − Φ)⁻¹ Γ per unit of the held torque U.
    let zi = DMatrix::<Complex<f64>>::from_fn(4, 4, |i, j| {
        (if i == j { z } else { c(0.0) }) - c(phi[(i, j)])
    });
    let g = DVector::<Complex<f64>>::from_fn(4, |i, _| c(gam[(i, 0)]));
    let x = zi.lu().solve(&g).unwrap();
    // The gyro: the mean of ψ̇(kT − τ_i) = [Φ(T − τ_i) X + Γ(T − τ_i) U] z⁻¹.
    let avg = imp.gyro_average.unwrap();
    let mut omega = c(0.0);
    for i in 0..avg.samples {
        let tau = i as f64 / avg.raw_rate_hz;
        let (ph, ga) = if tau == 0.0 {
            (phi.clone(), gam.clone())
        } else {
            hold(t - tau)
        };
        let mut row = c(ga[(3, 0)]);
        for j in 0..4 {
            row += c(ph[(3, j)]) * x[j];
        }
        omega += row / z;
    }
    omega /= avg.samples as f64;
    let (pos, tilt_acc) = (x[0], x[1]);
    let gm = imp.gamma;
    let tilt = (c(1.0 - gm) * tilt_acc + c(gm * t) * omega) / (c(1.0) - c(gm) / z);
    let vel = (c(1.0) - c(1.0) / z) * pos / t;
    let u_cmd_per_u_held = -(c(kp) * pos + c(kpsi) * tilt + c(kv) * vel + c(kw) * omega);
    // U_held = z^(−d) H(z) V.
    let taps = imp.torque_fir.clone().unwrap_or_else(|| vec![1.0]);
    let mut h = c(0.0);
    for (i, tap) in taps.iter().enumerate() {
        h += c(*tap) * z.powi(-(i as i32));
    }
    let path = h * z.powi(-(imp.delay_ticks as i32));
    -(u_cmd_per_u_held * path)
}

#[test]
fn the_phase_at_crossover_is_the_product_of_the_blocks() {
    for imp in [shipped(), with_fir(1), with_fir(2)] {
        let loops = lqr_loops(&model(), &config().lqr, &imp).unwrap();
        let (_, pitch) = &loops[0];
        let m = pitch.margins();
        let fc = m.crossover_hz.unwrap();
        let by_blocks = lqr_pitch_loop_by_blocks(&imp, fc);
        let assembled = pitch.response(fc);
        println!(
            "{}: crossover {fc:.3} Hz, PM {:.3} deg; by blocks |L| {:.6}, phase {:.4} deg",
            imp.describe(),
            m.phase_margin_deg,
            by_blocks.norm(),
            by_blocks.arg().to_degrees()
        );
        assert!(
            (by_blocks - assembled).norm() < 1e-9,
            "{by_blocks} vs {assembled}"
        );
        assert!((by_blocks.norm() - 1.0).abs() < 1e-9);
        let pm_by_blocks = 180.0 + by_blocks.arg().to_degrees();
        assert!((pm_by_blocks - m.phase_margin_deg).abs() < 1e-6);
        // Elsewhere too: the two agree over the band.
        for f in [0.01, 0.3, 2.0, 30.0, 99.0] {
            let (x, y) = (lqr_pitch_loop_by_blocks(&imp, f), pitch.response(f));
            assert!(
                (x - y).norm() < 1e-9 * x.norm().max(1.0),
                "{f} Hz: {x} vs {y}"
            );
        }
    }
}

/// The upward gain margin from the phase crossover against a bisection on
/// the closed loop's eigenvalues.
#[test]
fn at_the_gain_margin_a_closed_loop_pole_reaches_the_unit_circle() {
    let mut checked = 0;
    for (name, l) in all_loops(&shipped()) {
        let m = l.margins();
        assert!(m.closed_loop_stable, "{name}: |z| {}", m.spectral_radius);
    }
    for (name, l) in all_loops(&shipped())
        .iter()
        .chain(all_loops(&with_fir(1)).iter())
    {
        let m = l.margins();
        let Some(g) = m.gain_increase.filter(|g| g.is_finite()) else {
            // Unstable as it stands: no margin to check (below).
            continue;
        };
        // The least gain above 1 that destabilizes, by bisection on |z|.
        let (mut lo, mut hi) = (1.0, 1.0);
        while l.spectral_radius(hi) < 1.0 {
            hi *= 1.5;
            assert!(hi < 1e6, "{name}: never unstable, margin said {g}");
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if l.spectral_radius(mid) < 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        println!(
            "{name}: gain margin {:.4} dB from the phase crossover at {:.3} Hz, {:.4} dB by the poles",
            20.0 * g.log10(),
            m.gain_increase_hz.unwrap(),
            20.0 * lo.log10()
        );
        assert!((lo / g - 1.0).abs() < 1e-6, "{name}: {lo} vs {g}");
        checked += 1;
    }
    // The shipped loops' five margins are finite, and the LQR's two with
    // the FIR: at least those are checked.
    assert!(checked >= 7, "{checked}");
}

/// The torque FIR's 10 ms of group delay on top of the tick: the thesis's
/// SISO cascade no longer holds the pitch (bbr's finding: the thesis never
/// ran the cascade with the filter), and the LQR keeps 27° of phase margin
/// at 8.2 Hz, under requirement 1's 30°. Pinned from bbr's loops, whose
/// phase the test above checks by an independent product of the blocks.
#[test]
fn with_the_torque_fir_the_siso_pitch_loop_is_unstable_and_the_lqr_s_margin_short() {
    let loops = all_loops(&with_fir(1));
    let find = |s: &str| &loops.iter().find(|(n, _)| n.starts_with(s)).unwrap().1;
    let siso = find("SISO pitch loop").margins();
    println!(
        "SISO pitch loop with the FIR: largest |z| {:.4}",
        siso.spectral_radius
    );
    assert!(!siso.closed_loop_stable);
    let lqr = find("LQR pitch input").margins();
    assert!(lqr.closed_loop_stable);
    assert_eq!(format!("{:.1}", lqr.phase_margin_deg), "27.5");
    assert!(lqr.phase_margin_deg < 30.0);
}

/// A tick of delay in a loop broken at the torque leaves |L| as it is and
/// costs 360° f_c T of phase at the crossover: exactly, since z⁻¹ has unit
/// modulus. (The position loop is broken at the tilt reference: there the
/// delay sits inside the attitude loop and moves the crossover too.)
#[test]
fn one_more_tick_costs_360_f_t_degrees_at_the_crossover() {
    let at_the_torque = |v: Vec<(String, DiscreteLoop)>| -> Vec<(String, DiscreteLoop)> {
        v.into_iter()
            .filter(|(n, _)| !n.contains("position"))
            .collect()
    };
    let (one, two) = (
        at_the_torque(all_loops(&shipped())),
        at_the_torque(all_loops(&Implementation {
            delay_ticks: 2,
            ..shipped()
        })),
    );
    assert_eq!(one.len(), 4);
    for ((name, a), (_, b)) in one.iter().zip(&two) {
        let (ma, mb) = (a.margins(), b.margins());
        let (fa, fb) = (ma.crossover_hz.unwrap(), mb.crossover_hz.unwrap());
        assert!((fa - fb).abs() < 1e-9 * fa, "{name}: {fa} vs {fb}");
        let cost = 360.0 * fa * 0.005;
        println!(
            "{name}: PM {:.2} deg at {fa:.3} Hz with one tick, {:.2} deg with two (cost {cost:.2} deg)",
            ma.phase_margin_deg, mb.phase_margin_deg
        );
        assert!(
            (ma.phase_margin_deg - mb.phase_margin_deg - cost).abs() < 1e-6,
            "{name}"
        );
    }
}

fn design_check(args: &[&str]) -> String {
    let out = Command::new(BBR)
        .args(["design", "check"])
        .args(args)
        .output()
        .unwrap();
    String::from_utf8(out.stdout).unwrap()
}

/// `bbr design check` prints the implemented loops' rows beside the
/// continuous ones, with the implementation named; `--continuous` only
/// the thesis's.
#[test]
fn design_check_prints_the_implemented_margins_beside_the_continuous_ones() {
    let text = design_check(&[]);
    for subject in [
        "LQR pitch input, implemented",
        "LQR yaw input, implemented",
        "SISO pitch loop, implemented",
        "SISO yaw loop, implemented",
        "SISO position loop, implemented",
    ] {
        assert!(
            text.lines()
                .any(|l| l.contains(subject) && l.contains("phase margin")),
            "no implemented phase margin for {subject}:\n{text}"
        );
    }
    assert!(text.contains("200 Hz, 1 tick delay, gyro mean of 4 at 760 Hz, γ 0.99, no FIR"));
    assert!(text.contains("R1 LQR, loop at the pitch input     phase margin"));
    let thesis = design_check(&["--continuous"]);
    assert!(!thesis.contains("implemented"), "{thesis}");
    assert!(thesis.contains("SISO pitch loop"));
}

#[test]
fn a_computation_delay_beyond_five_ticks_is_refused_naming_the_field() {
    let e = config_common::refusal(&config_common::with("computation_delay_ticks", "6"));
    assert!(e.contains("controller.computation_delay_ticks"), "{e}");
    assert!(e.contains("at most 5"), "{e}");
}

/// README's figures of the loops as they run, to the digits it prints
/// (pinned from bbr's loops on the physical model; what makes them right is
/// checked above: the phase by the product of the blocks, the gain margins
/// by the poles, the delay's cost by 360° f_c T), beside the continuous
/// loops' from the thesis's check.
#[test]
fn readme_s_figures_of_the_loops_as_they_run() {
    let loops = all_loops(&shipped());
    let find = |s: &str| {
        loops
            .iter()
            .find(|(n, _)| n.starts_with(s))
            .unwrap()
            .1
            .margins()
    };
    let lqr = find("LQR pitch input");
    let siso = find("SISO pitch loop");
    let shown = |m: &bbr_tools::design::implemented::DiscreteMargins, f: usize| {
        [
            format!("{:.1}", m.phase_margin_deg),
            format!("{:.f$}", m.crossover_hz.unwrap()),
            format!("{:.1}", m.gain_increase_db().unwrap()),
        ]
    };
    assert_eq!(shown(&lqr, 2), ["55.4", "8.86", "10.0"]);
    assert_eq!(shown(&siso, 1), ["32.5", "11.4", "6.2"]);
    let two = all_loops(&Implementation {
        delay_ticks: 2,
        ..shipped()
    });
    let lqr_two = two[0].1.margins();
    assert_eq!(
        format!("{:.1}", lqr.phase_margin_deg - lqr_two.phase_margin_deg),
        "16.0"
    );
    // The continuous loops of the same design.
    let m = model();
    let (lqr_c, _) = bbr_tools::design::check::check_lqr(&m, &config().lqr, 3.75).unwrap();
    let (siso_c, _) = bbr_tools::design::check::check_siso(&m, &SisoSpec::thesis(), 3.75).unwrap();
    let pm = |r: &bbr_tools::design::check::Report, s: &str| {
        let row = r.find(1, s, "phase margin").unwrap();
        (format!("{:.1}", row.value.unwrap()), row.note.clone())
    };
    let (lqr_pm, lqr_note) = pm(&lqr_c, "LQR, loop at the pitch input");
    assert_eq!(lqr_pm, "85.1");
    assert!(lqr_note.contains("crossover 10.2"), "{lqr_note}");
    assert_eq!(pm(&siso_c, "SISO pitch loop").0, "61.2");
}

/// `bbr design bode` draws the loop as implemented by default (to the
/// Nyquist frequency, its 0 dB crossing at the check's crossover) and the
/// thesis's continuous loop with `--continuous`.
#[test]
fn design_bode_draws_the_implemented_loop_to_nyquist() {
    let csv = |extra: &[&str]| {
        let out = Command::new(BBR)
            .args([
                "design",
                "bode",
                "--loop",
                "pitch",
                "--controller",
                "lqr",
                "--csv",
                "-",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                (c[0], c[1])
            })
            .collect::<Vec<_>>()
    };
    let crossing = |rows: &[(f64, f64)]| {
        rows.windows(2)
            .find(|w| w[0].1 > 0.0 && w[1].1 <= 0.0)
            .map(|w| w[1].0)
            .unwrap()
    };
    let implemented = csv(&[]);
    let last = implemented.last().unwrap().0;
    assert!((last / 100.0 - 1.0).abs() < 2e-3, "ends at {last} Hz");
    let f = crossing(&implemented);
    assert!((f - 8.863).abs() < 0.1, "0 dB at {f} Hz");
    let continuous = crossing(&csv(&["--continuous"]));
    assert!(
        (continuous - 10.203).abs() < 0.15,
        "0 dB at {continuous} Hz"
    );
}

/// Issue 14, must-show 3, for the implementable cascade that bbr runs by
/// default and for the thesis's as printed (since the estimators take the
/// torque acting on the wheels, the leads' high-frequency gain no longer
/// drives the motors to their limit): each meets requirements 1 and 2 on
/// every implemented loop, its inverse step saturates for 0.135 s at most
/// at a stretch (under 0.3 s), and in station keeping under the thesis's
/// noise its RMS wheel torque is within 2× the LQR's (seed 1). What both
/// lack is robustness to the FIR's delay (above: unstable with it).
#[test]
fn the_implementable_and_the_thesis_cascade_meet_must_show_3_as_they_run() {
    use bbr_robot::settings::SisoDesignKind;
    for (design, pins) in [
        (SisoDesignKind::Implementable, ["0.135", "0.341", "0.465"]),
        (SisoDesignKind::Thesis, ["0.135", "0.341", "0.465"]),
    ] {
        must_show_3(design, pins);
    }
}

fn must_show_3(design: bbr_robot::settings::SisoDesignKind, pins: [&str; 3]) {
    use bbr_plant::sensors::profile::SensorProfile;
    use bbr_robot::assemble::LoopChoices;
    use bbr_robot::control_loop::ControllerKind;
    use bbr_robot::estimator::EstimatorKind;
    use bbr_sim::run::{SimSetup, run};
    use bbr_sim::scenario::{Scenario, ScenarioKind};
    let rows =
        bbr_tools::design::implemented_check::check_siso(&model(), &design.spec(), &shipped())
            .unwrap();
    assert!(rows.len() >= 15, "{}", rows.len());
    for r in &rows {
        assert!(r.pass, "{} {}: {:?}", r.subject, r.quantity, r.value);
    }
    let c = config();
    let limits = c.reference.limits().unwrap();
    let go = |controller, estimator, profile: SensorProfile, noise: &str, kind| {
        let setup = SimSetup {
            params: c.robot_params().unwrap().model,
            kinematics: Kinematics::Physical,
            lqr: c.lqr.clone(),
            choices: LoopChoices {
                controller,
                estimator,
                siso_design: design,
                ..LoopChoices::default()
            },
            profile,
            noise_name: noise.into(),
            seed: 1,
            safety: bbr_robot::safety::SafetyLimits::default(),
            reference: limits,
            effects: bbr_plant::effects::PlantEffects::off(),
            plant_params: None,
        };
        let sc = Scenario::new(kind, None, None, None, &limits).unwrap();
        let (mut n, mut w2, mut stretch, mut longest) = (0.0f64, 0.0f64, 0usize, 0usize);
        let s = run(&setup, &sc, |r| {
            n += 1.0;
            w2 += r.tau_applied_nm.iter().map(|w| w * w).sum::<f64>() / 3.0;
            stretch = if r.saturated { stretch + 1 } else { 0 };
            longest = longest.max(stretch);
        })
        .unwrap();
        assert!(!s.fell);
        ((w2 / n).sqrt(), longest as f64 / c.lqr.loop_rate_hz, s)
    };
    let (_, longest_s, step) = go(
        ControllerKind::Siso,
        EstimatorKind::Truth,
        SensorProfile::off(),
        "off",
        ScenarioKind::InverseStep,
    );
    println!(
        "{} SISO inverse step: saturated {longest_s:.3} s at most at a stretch, settles {:?}",
        design.name(),
        step.settling_time_s
    );
    assert!(longest_s < 0.3, "{longest_s} s");
    assert!(step.settling_time_s.is_some());
    let station = |controller| {
        go(
            controller,
            EstimatorKind::Complementary,
            SensorProfile::thesis(),
            "thesis",
            ScenarioKind::Station,
        )
        .0
    };
    let (siso, lqr) = (station(ControllerKind::Siso), station(ControllerKind::Lqr));
    println!(
        "{} station keeping, thesis noise: RMS wheel torque SISO {siso:.3} N m, LQR {lqr:.3} N m",
        design.name()
    );
    assert!(siso < 2.0 * lqr, "SISO {siso}, LQR {lqr}");
    // README's figures, pinned from bbr (seed 1; no thesis figure).
    assert_eq!(
        [
            format!("{longest_s:.3}"),
            format!("{siso:.3}"),
            format!("{lqr:.3}")
        ],
        pins,
        "{}",
        design.name()
    );
}

/// The torque-noise budget that `bbr design check` prints (N m of RMS
/// torque per rad/s of white noise on the tick's gyro rate, from the
/// discrete Lyapunov equation of the assembled loop) against Parseval's
/// theorem on the product of the blocks: the gyro's noise n reaches the
/// command through the complementary filter and the rate gain,
/// N(z) = −(k_ψ γT/(1 − γz⁻¹) + k_ω), and the applied torque is
/// z^(−d) H(z) N(z) n / (1 + L(z)); its variance is
/// (1/π) ∫₀^π |·|² dθ.
#[test]
fn the_torque_noise_budget_is_parseval_on_the_blocks() {
    let m = model();
    let gains = design_lqr(&m, &config().lqr).unwrap();
    let p = m.params();
    let dec = decoupling_matrix(p.alpha_rad, p.beta_rad);
    let k = dec.try_inverse().unwrap() * gains.k_discrete;
    let (kpsi, kw) = (k[(0, 2)], k[(0, 7)]);
    for imp in [shipped(), with_fir(1)] {
        let loops = lqr_loops(&m, &config().lqr, &imp).unwrap();
        let budget = loops[0].1.torque_noise_per_gyro().unwrap();
        let t = imp.dt_s;
        let nyq = 0.5 / t;
        let points = 20_000;
        let mut sum = 0.0;
        for i in 0..=points {
            let f = nyq * i as f64 / points as f64;
            let z = Complex::from_polar(1.0, 2.0 * PI * f * t);
            let l = lqr_pitch_loop_by_blocks(&imp, f.max(1e-9));
            let n = -(Complex::new(kpsi * imp.gamma * t, 0.0)
                / (Complex::new(1.0, 0.0) - Complex::new(imp.gamma, 0.0) / z)
                + Complex::new(kw, 0.0));
            let taps = imp.torque_fir.clone().unwrap_or_else(|| vec![1.0]);
            let mut h = Complex::new(0.0, 0.0);
            for (j, tap) in taps.iter().enumerate() {
                h += Complex::new(*tap, 0.0) * z.powi(-(j as i32));
            }
            let path = h * z.powi(-(imp.delay_ticks as i32));
            let w = if i == 0 || i == points { 0.5 } else { 1.0 };
            sum += w * (path * n / (Complex::new(1.0, 0.0) + l)).norm_sqr();
        }
        let parseval = (sum / points as f64).sqrt();
        println!(
            "{}: budget {budget:.4} N m/(rad/s), Parseval {parseval:.4}",
            imp.describe()
        );
        assert!(
            (budget - parseval).abs() < 1e-4 * parseval,
            "{budget} vs {parseval}"
        );
    }
    // README's figures, pinned from bbr (no thesis figure): the LQR's
    // pitch input against the SISO cascade's pitch loop.
    let shipped_loops = all_loops(&shipped());
    let find = |s: &str| {
        shipped_loops
            .iter()
            .find(|(n, _)| n.starts_with(s))
            .unwrap()
            .1
            .torque_noise_per_gyro()
            .unwrap()
    };
    assert_eq!(
        [
            format!("{:.1}", find("LQR pitch input")),
            format!("{:.1}", find("SISO pitch loop"))
        ],
        ["22.2", "16.0"]
    );
}

/// Why the implementable cascade keeps the thesis's leads without a
/// roll-off: the loop as it runs has no phase to give. Requirement 2 holds
/// the pitch crossover near 11.4 Hz, where one tick of delay and the gyro
/// average take 29° of the lead's 62°; a first-order roll-off at 60 Hz
/// costs atan(11.4/60) = 10.8° more, and the implemented loop misses
/// requirement 1 (phase margin 22.4°, gain margin 4.0 dB).
#[test]
fn a_roll_off_on_the_thesis_lead_breaks_requirement_1_as_it_runs() {
    use bbr_core::lti::tustin::{Prewarp, tustin_state_space};
    use bbr_core::siso::design::design_siso;
    use bbr_core::siso::position::first_order_lowpass;
    use bbr_tools::design::implemented::{Block, Plant, assemble};
    let m = model();
    let design = design_siso(
        &bbr_robot::assemble::siso_plants(&m).unwrap(),
        &SisoSpec::implementable(),
    )
    .unwrap();
    let lin = LinearModel::upright(&m).unwrap();
    let p = m.params();
    let plane = Plane::y(&lin, &decoupling_matrix(p.alpha_rad, p.beta_rad));
    let imp = shipped();
    let rolled = design
        .pitch
        .transfer_function()
        .series(&first_order_lowpass(60.0).unwrap());
    let block = tustin_state_space::<2>(&rolled, imp.dt_s, Prewarp::AtHz(9.0)).unwrap();
    let l = assemble(
        &Plant::tilt(plane),
        &Block::plane_tilt_compensator(&block, &imp),
        &imp,
    )
    .unwrap();
    let mg = l.margins();
    println!(
        "thesis lead with a 60 Hz roll-off, as it runs: PM {:.1} deg at {:.2} Hz, GM {:.2} dB",
        mg.phase_margin_deg,
        mg.crossover_hz.unwrap(),
        mg.gain_increase_db().unwrap()
    );
    assert!(mg.closed_loop_stable);
    assert!(mg.phase_margin_deg < 30.0);
    assert!(mg.gain_increase_db().unwrap() < 6.0);
    assert_eq!(
        [
            format!("{:.1}", mg.phase_margin_deg),
            format!("{:.1}", mg.gain_increase_db().unwrap())
        ],
        ["22.4", "4.0"]
    );
}
