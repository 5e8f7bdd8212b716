//! The SISO loop-shaping design of Sec. 4.4 against the thesis's printed
//! figures, on the thesis's plant transfer functions (Eq. 4.16, 4.26).
//!
//! Run with `--nocapture` to see every figure next to the printed one.

use bbr_core::TransferFunction;
use bbr_core::lti::freq::{
    FrequencyGrid, margins, max_complementary_above, max_sensitivity_up_to, to_db,
};
use bbr_core::lti::ss::{ContinuousStateSpace, DiscreteStateSpace};
use bbr_core::lti::tustin::{Prewarp, tustin, tustin_state_space};
use bbr_core::reference::{
    MotionProfile, PlanarMotionProfile, ReferenceGenerator, ReferenceLimits, ReferenceSample,
    ReferenceSettings,
};
use bbr_core::siso::design::{
    LowpassPlacement, PositionSpec, Requirements, SisoPlants, SisoSpec, analyze_loop, design_siso,
    max_gain_for_modulus_margin,
};
use bbr_core::siso::lead::{GainSign, LeadCompensator, design_lead};
use bbr_core::siso::position::{PositionController, smallest_rhp_zero_hz};
use nalgebra::{Complex, DVector};
use std::f64::consts::PI;

const HZ: f64 = 2.0 * PI;

fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
    TransferFunction::from_coeffs(num, den).unwrap()
}

/// The thesis's plants (Eq. 4.16, 4.26).
fn plants() -> SisoPlants {
    SisoPlants {
        pitch: tf(&[-3.544], &[1.0, 0.0, -11.49]),
        roll: tf(&[3.544], &[1.0, 0.0, -11.49]),
        yaw: tf(&[26.5], &[1.0, 0.0, 0.0]),
        angle_to_position: tf(&[-0.8485, 0.0, 4.029], &[1.0, 0.0, 0.0]),
    }
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Poles sorted by real part, then imaginary part.
fn sorted(mut p: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    p.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    p
}

/// The largest relative distance from each printed pole to the nearest
/// computed one.
fn worst_pole_error(computed: &[Complex<f64>], printed: &[Complex<f64>]) -> f64 {
    printed
        .iter()
        .map(|p| {
            computed
                .iter()
                .map(|c| (c - p).norm() / p.norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

fn real(v: &[f64]) -> Vec<Complex<f64>> {
    v.iter().map(|x| Complex::new(*x, 0.0)).collect()
}

// ---------------------------------------------------------------------------
// (a) Eq. 4.19-4.20: the pitch loop.
// ---------------------------------------------------------------------------

#[test]
fn pitch_loop_eq_4_19_4_20() {
    let p = plants();
    let designed = design_lead(&p.pitch, 9.0, 4.0, GainSign::Negative).unwrap();
    eprintln!(
        "pitch gain for |L(j2π·9)| = 1: {:.4} (thesis −226, rel {:.2e})",
        designed.gain(),
        rel(designed.gain(), -226.0)
    );
    assert!(rel(designed.gain(), -226.0) < 0.002);
    // docs/thesis-errata.md: the unity-crossover gain is -226.39, not -226.
    assert!(
        (designed.gain() + 226.39).abs() < 0.005,
        "{}",
        designed.gain()
    );
    // The printed time constants are these, rounded to 4 digits.
    assert!(rel(designed.tau_zero_s(), 0.07074) < 1e-4);
    assert!(rel(designed.tau_pole_s(), 0.004421) < 1e-5);

    let printed = real(&[-147.6878, -57.4668, -21.0401]);
    // The thesis's hand-rounded gain −226 with the exact time constants
    // reproduces every printed digit of Eq. 4.20.
    let k = designed.with_gain(-226.0).unwrap();
    let l = p.pitch.series(&k.transfer_function());
    let poles = sorted(l.closed_loop_poles().unwrap());
    eprintln!("Eq. 4.20 with k = −226: {poles:?}");
    assert_eq!(poles.len(), 3);
    for (c, t) in poles.iter().zip(&printed) {
        assert!(c.im.abs() < 1e-9);
        assert!((c.re - t.re).abs() <= 0.5e-4, "{} vs {}", c.re, t.re);
    }
    // With the exact unity-crossover gain the poles move by up to 0.50 %.
    let le = p.pitch.series(&designed.transfer_function());
    let e = worst_pole_error(&le.closed_loop_poles().unwrap(), &printed);
    eprintln!("Eq. 4.20 with the exact gain: worst rel error {e:.4}");
    assert!(e < 0.0051);

    let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
    eprintln!(
        "pitch: PM {:.3}° at {:.4} Hz (thesis 62°), upward GM {:?}, downward GM {:?}, MM {:.4}",
        m.phase_margin_deg,
        m.crossover_hz().unwrap(),
        m.upward_gain_margin,
        m.downward_gain_margin,
        m.modulus_margin
    );
    assert!(m.closed_loop_stable);
    assert!((m.phase_margin_deg - 62.0).abs() < 1.0);
    // README: 61.9°.
    assert_eq!(format!("{:.1}", m.phase_margin_deg), "61.9");
    assert_eq!(m.gain_crossovers.len(), 1);
    assert!((m.crossover_hz().unwrap() - 8.986).abs() < 1e-3);
    // "Infinite gain margin" holds upward only: the open loop has a RHP
    // pole, and lowering the gain by |L(0)| = 69.71 (36.87 dB) destabilises.
    assert_eq!(m.upward_gain_margin.unwrap().db, f64::INFINITY);
    let down = m.downward_gain_margin.unwrap();
    assert_eq!(down.omega_rad_s, Some(0.0));
    let l0 = l.dc_gain().unwrap();
    assert!((l0 + 69.708).abs() < 1e-3, "{l0}");
    assert!((down.db - to_db(l0)).abs() < 1e-12);
    assert!((down.db - 36.866).abs() < 1e-3);
    assert!((m.modulus_margin - 0.8347).abs() < 1e-4);
    // The roll loop (K_ψy = −K_ψx, plant +3.544/(s² − 11.49)) is the same loop.
    let roll = p.roll.series(&k.negated().transfer_function());
    for w in [0.1, 10.0, 56.0, 1000.0] {
        assert!((roll.eval_jw(w) - l.eval_jw(w)).norm() < 1e-12 * l.eval_jw(w).norm());
    }
}

// ---------------------------------------------------------------------------
// (a) Eq. 4.23-4.25: the yaw loop.
// ---------------------------------------------------------------------------

#[test]
fn yaw_loop_eq_4_23_to_4_25() {
    let p = plants();
    let designed = design_lead(&p.yaw, 9.0, 4.0, GainSign::Positive).unwrap();
    eprintln!(
        "yaw gain: {:.4} (thesis 30.15, rel {:.2e})",
        designed.gain(),
        rel(designed.gain(), 30.15)
    );
    assert!(rel(designed.gain(), 30.15) < 6e-4);
    // Eq. 4.23: the 3 Hz starting point, gain 3.35, 0.2122 s, 0.01326 s.
    let k3 = design_lead(&p.yaw, 3.0, 4.0, GainSign::Positive).unwrap();
    eprintln!(
        "yaw at 3 Hz: gain {:.4} (3.35), τz {:.5} (0.2122), τp {:.6} (0.01326)",
        k3.gain(),
        k3.tau_zero_s(),
        k3.tau_pole_s()
    );
    assert!(rel(k3.gain(), 3.35) < 1e-3);
    assert!(rel(k3.tau_zero_s(), 0.2122) < 1e-4);
    assert!(rel(k3.tau_pole_s(), 0.01326) < 1e-3);

    let printed = real(&[-148.1320, -56.4505, -21.6122]);
    let l = p
        .yaw
        .series(&designed.with_gain(30.15).unwrap().transfer_function());
    let poles = sorted(l.closed_loop_poles().unwrap());
    eprintln!("Eq. 4.25 with k = 30.15: {poles:?}");
    for (c, t) in poles.iter().zip(&printed) {
        assert!((c.re - t.re).abs() <= 0.5e-4, "{} vs {}", c.re, t.re);
    }
    let le = p.yaw.series(&designed.transfer_function());
    let e = worst_pole_error(&le.closed_loop_poles().unwrap(), &printed);
    eprintln!("Eq. 4.25 with the exact gain: worst rel error {e:.5}");
    assert!(e < 0.002);

    let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
    eprintln!(
        "yaw: PM {:.3}° at {:.4} Hz, GM up {:?}, down {:?}",
        m.phase_margin_deg,
        m.crossover_hz().unwrap(),
        m.upward_gain_margin,
        m.downward_gain_margin
    );
    assert!((m.phase_margin_deg - 62.0).abs() < 1.0);
    // README: 61.9°.
    assert_eq!(format!("{:.1}", m.phase_margin_deg), "61.9");
    // A double integrator with a lead: stable for every positive gain.
    assert_eq!(m.upward_gain_margin.unwrap().db, f64::INFINITY);
    assert_eq!(m.downward_gain_margin.unwrap().db, f64::INFINITY);
}

// ---------------------------------------------------------------------------
// (b) The lead's maximum phase is at ω_B.
// ---------------------------------------------------------------------------

#[test]
fn lead_has_its_maximum_phase_at_the_bandwidth() {
    for (bw, n) in [(9.0, 4.0), (3.0, 2.0), (0.5, 6.0)] {
        let k = LeadCompensator::new(-2.0, bw, n).unwrap();
        let g = k.transfer_function().scale(-1.0);
        // Dense scan of the phase, two decades either side.
        let (mut best_f, mut best_phase) = (0.0, f64::NEG_INFINITY);
        let steps = 40_000;
        for i in 0..=steps {
            let f = bw * 10f64.powf(-2.0 + 4.0 * i as f64 / steps as f64);
            let ph = g.eval_hz(f).arg().to_degrees();
            if ph > best_phase {
                best_phase = ph;
                best_f = f;
            }
        }
        assert!(rel(best_f, bw) < 3e-4, "max at {best_f} Hz, not {bw} Hz");
        assert!((best_phase - k.max_phase_lead_deg()).abs() < 1e-6);
    }
    // The printed Eq. 4.18 (zero at ω_B, pole at n ω_B) would peak at √n ω_B.
    let printed = tf(&[1.0 / (HZ * 9.0), 1.0], &[1.0 / (HZ * 36.0), 1.0]);
    let at_b = printed.eval_hz(9.0).arg();
    let at_18 = printed.eval_hz(18.0).arg();
    assert!(at_18 > at_b);
}

// ---------------------------------------------------------------------------
// (c) Requirements 1-3 on the pitch loop.
// ---------------------------------------------------------------------------

#[test]
fn pitch_loop_requirements() {
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    let r = analyze_loop(&d.pitch_loop, &Requirements::attitude()).unwrap();
    eprintln!(
        "pitch: max|S| up to 2 Hz = {:.3} dB at {:.3} Hz; max|T| above 100 Hz = {:.3} dB at {:.1} Hz; peak |S| {:.3} dB at {:.2} Hz",
        r.sensitivity_in_band.db(),
        r.sensitivity_in_band.frequency_hz(),
        r.complementary_above_band.db(),
        r.complementary_above_band.frequency_hz(),
        r.margins.peak_sensitivity.db(),
        r.margins.peak_sensitivity.frequency_hz()
    );
    assert!(r.meets_requirements);
    // Requirement 2: |S| ≤ −14 dB up to 2 Hz (measured −14.91 dB, at 2 Hz).
    assert!((r.sensitivity_in_band.db() + 14.914).abs() < 0.01);
    assert!((r.sensitivity_in_band.frequency_hz() - 2.0).abs() < 1e-9);
    // Requirement 3: |T| ≤ −14 dB above 100 Hz; the thesis: "at least
    // −30 dB" (measured −30.05 dB, at 100 Hz).
    assert!((r.complementary_above_band.db() + 30.045).abs() < 0.01);
    // Peak sensitivity 1.57 dB at 20.7 Hz.
    assert!((r.margins.peak_sensitivity.db() - 1.569).abs() < 0.01);
    // Yaw meets them too.
    let y = analyze_loop(&d.yaw_loop, &Requirements::attitude()).unwrap();
    eprintln!(
        "yaw: max|S| up to 2 Hz = {:.3} dB, max|T| above 100 Hz = {:.3} dB",
        y.sensitivity_in_band.db(),
        y.complementary_above_band.db()
    );
    assert!(y.meets_requirements);
    assert!((y.sensitivity_in_band.db() + 15.575).abs() < 0.01);
    // At 3 Hz (Eq. 4.23) the yaw loop fails requirement 2, as Fig. 4.16 shows.
    let k3 = design_lead(&plants().yaw, 3.0, 4.0, GainSign::Positive).unwrap();
    let l3 = plants().yaw.series(&k3.transfer_function());
    let s3 = max_sensitivity_up_to(&l3, HZ * 2.0).unwrap();
    eprintln!("yaw at 3 Hz: max|S| up to 2 Hz = {:.2} dB", s3.db());
    assert!(s3.db() > -14.0);
    let t = max_complementary_above(&d.pitch_loop, HZ * 100.0).unwrap();
    assert_eq!(t, r.complementary_above_band);
}

// ---------------------------------------------------------------------------
// (a) Eq. 4.26-4.36: the position loop.
// ---------------------------------------------------------------------------

#[test]
fn position_plant_eq_4_26_to_4_29() {
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    // T_ψy of Eq. 4.26: (12815 s + 181169)/(s³ + 226.2 s² + 12804 s + 178570).
    let t = &d.roll_closed_loop;
    let printed_num = [12815.0, 181169.0];
    let printed_den = [1.0, 226.2, 12804.0, 178570.0];
    eprintln!("T_ψy = {:?} / {:?}", t.num().coeffs(), t.den().coeffs());
    for (c, p) in t.num().coeffs().iter().zip(&printed_num) {
        assert!(rel(*c, *p) < 1e-5, "{c} vs {p}");
    }
    for (c, p) in t.den().coeffs().iter().zip(&printed_den) {
        assert!(rel(*c, *p) < 1e-4, "{c} vs {p}");
    }
    // Eq. 4.28: zeros ±0.34683 Hz and −2.25 Hz; Eq. 4.29: poles 0, 0,
    // −3.3486, −9.1461, −23.505 Hz.
    let p = &d.position_plant;
    let mut z: Vec<f64> = p.zeros().iter().map(|z| z.re / HZ).collect();
    z.sort_by(f64::total_cmp);
    eprintln!("P_xS zeros (Hz) {z:?}");
    assert!(rel(z[0], -2.25) < 1e-3);
    assert!(rel(z[1], -0.34683) < 1e-4 && rel(z[2], 0.34683) < 1e-4);
    let rhp = smallest_rhp_zero_hz(p).unwrap();
    assert!(rel(rhp, 0.34683) < 1e-4);
    let mut q: Vec<f64> = p.poles().iter().map(|z| z.re / HZ).collect();
    q.sort_by(f64::total_cmp);
    eprintln!("P_xS poles (Hz) {q:?}");
    for (c, t) in q.iter().zip(&[-23.505, -9.1461, -3.3486]) {
        assert!(rel(*c, *t) < 1e-4, "{c} vs {t}");
    }
    assert!(q[3].abs() < 1e-12 && q[4].abs() < 1e-12);
}

#[test]
fn position_controller_eq_4_34_and_feedforward_eq_4_35() {
    // K2 built from its parts with the printed 0.35 Hz low-pass and the
    // lead's pole at 2 Hz is Eq. 4.34: (5.454 s + 1.713)/(s² + 14.77 s + 27.63).
    let k2 = PositionController {
        gain: 0.062,
        lowpass_hz: 0.35,
        lead_zero_hz: 0.05,
        lead_pole_hz: 2.0,
    }
    .transfer_function()
    .unwrap();
    eprintln!(
        "K2 (0.35 Hz) = {:?} / {:?}",
        k2.num().coeffs(),
        k2.den().coeffs()
    );
    for (c, p) in k2.num().coeffs().iter().zip(&[5.454, 1.713]) {
        assert!((c - p).abs() < 0.5e-3, "{c} vs {p}");
    }
    for (c, p) in k2.den().coeffs().iter().zip(&[1.0, 14.77, 27.63]) {
        assert!((c - p).abs() < 0.5e-2, "{c} vs {p}");
    }
    // The printed Eq. 4.32 (pole at the zero's frequency) is no lead at all:
    // the lead factor cancels to 1.
    let printed = PositionController {
        gain: 0.062,
        lowpass_hz: 0.35,
        lead_zero_hz: 0.05,
        lead_pole_hz: 0.05,
    }
    .transfer_function()
    .unwrap()
    .minreal(1e-9);
    assert_eq!(printed.den().degree(), 1);

    // With the low-pass at the exact RHP zero (0.34681 Hz) K2 differs from
    // Eq. 4.34 by 0.9 %: Eq. 4.34 used the rounded 0.35 Hz.
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    let k = &d.position_controller;
    eprintln!(
        "K2 (RHP zero, {:.5} Hz) = {:?} / {:?}",
        d.position.lowpass_hz,
        k.num().coeffs(),
        k.den().coeffs()
    );
    assert!(rel(k.num().coeffs()[0], 5.454) > 0.008);

    // Eq. 4.35: 0.25 s² · 0.8883/(s² + 1.333 s + 0.8883).
    let ff = d.feedforward.from_position().unwrap();
    eprintln!("K_FF = {:?} / {:?}", ff.num().coeffs(), ff.den().coeffs());
    assert!((ff.num().coeffs()[0] - 0.25 * 0.8883).abs() < 0.5e-4 * 0.25);
    assert!((ff.den().coeffs()[1] - 1.333).abs() < 0.5e-3);
    assert!((ff.den().coeffs()[2] - 0.8883).abs() < 0.5e-4);
    assert_eq!(ff.num().coeffs()[1..], [0.0, 0.0]);
}

#[test]
fn position_loop_eq_4_36() {
    let printed = vec![
        Complex::new(-0.61324, 0.31637),
        Complex::new(-0.61324, -0.31637),
        Complex::new(-7.4705, 0.0),
        Complex::new(-15.512, 0.0),
        Complex::new(-72.624, 0.0),
        Complex::new(-141.93, 0.0),
    ];
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    let l = &d.position_loop;
    // The loop has 7 closed-loop poles; one of them, at the low-pass pole
    // −2π·0.34681 = −2.1791 rad/s, is cancelled by the LHP zero −√(4.029/0.8485)
    // of P_ψy→xS and is the one missing from Eq. 4.36.
    let all = sorted(l.closed_loop_poles().unwrap());
    eprintln!("position loop, all closed-loop poles: {all:?}");
    assert_eq!(all.len(), 7);
    let cancelled = -(4.029f64 / 0.8485).sqrt();
    assert!(
        all.iter()
            .any(|p| (p.re - cancelled).abs() < 1e-6 && p.im == 0.0)
    );
    let minimal = l.minreal(1e-6);
    assert_eq!(minimal.den().degree(), 6);
    let poles = sorted(minimal.closed_loop_poles().unwrap());
    let e = worst_pole_error(&poles, &printed);
    eprintln!("Eq. 4.36 (minimal loop): {poles:?}, worst rel error {e:.2e}");
    assert!(e < 2e-4);

    let m = margins(l, &FrequencyGrid::covering(l)).unwrap();
    eprintln!(
        "position: PM {:.3}° at {:.4} Hz (thesis 44°), GM up {:?} ({:.3} Hz), down {:?}, MM {:.4} (peak |S| {:.3} dB)",
        m.phase_margin_deg,
        m.crossover_hz().unwrap(),
        m.upward_gain_margin,
        m.upward_gain_margin.unwrap().omega_rad_s.unwrap() / HZ,
        m.downward_gain_margin,
        m.modulus_margin,
        m.peak_sensitivity.db()
    );
    assert!(m.closed_loop_stable);
    assert!((m.phase_margin_deg - 44.0).abs() < 1.0);
    // README: 44.0°.
    assert_eq!(format!("{:.1}", m.phase_margin_deg), "44.0");
    assert!((m.crossover_hz().unwrap() - 0.147).abs() < 1e-3);
    // The thesis: "infinite gain margin". It is finite: 8.1 dB at 0.745 Hz.
    let gm = m.upward_gain_margin.unwrap();
    assert!((gm.db - 8.115).abs() < 0.01, "{gm:?}");
    assert!((gm.omega_rad_s.unwrap() / HZ - 0.7449).abs() < 1e-3);
    // Downward the gain can go to zero: below the crossover the phase of
    // L stays above −180° (the lead's zero at 0.05 Hz acts before the
    // low-pass, and the RHP zero pair ±2.179 adds no phase on the jω axis).
    assert_eq!(m.downward_gain_margin.unwrap().db, f64::INFINITY);
    // The modulus margin meets the thesis's 0.5 (|S| ≤ 6 dB).
    assert!((m.modulus_margin - 0.5787).abs() < 1e-3);
    assert!((m.peak_sensitivity.db() - 4.751).abs() < 0.01);
    let r = analyze_loop(l, &Requirements::position()).unwrap();
    assert!(r.meets_requirements);

    // With the printed 0.35 Hz (Eq. 4.32, 4.34) instead, Eq. 4.36 is missed
    // by up to 1.4 % (the pole at −7.4705 comes out at −7.363), and no
    // pole cancels.
    let spec = SisoSpec {
        position: PositionSpec {
            lowpass: LowpassPlacement::AtHz(0.35),
            ..PositionSpec::thesis_k2()
        },
        ..SisoSpec::thesis()
    };
    let d35 = design_siso(&plants(), &spec).unwrap();
    let p35 = d35.position_loop.closed_loop_poles().unwrap();
    let e35 = worst_pole_error(&p35, &printed);
    let m35 = margins(
        &d35.position_loop,
        &FrequencyGrid::covering(&d35.position_loop),
    )
    .unwrap();
    eprintln!(
        "with 0.35 Hz: {:?}, worst rel error {e35:.4}, PM {:.3}°, GM {:?}",
        sorted(p35),
        m35.phase_margin_deg,
        m35.upward_gain_margin
    );
    assert!((0.0135..0.0145).contains(&e35), "{e35}");
    assert_eq!(d35.position_loop.minreal(1e-6).den().degree(), 7);
}

/// The closed-loop step response by RK4 on the controllable canonical
/// realization, sampled every `dt_s`.
fn step_response(g: &TransferFunction, dt_s: f64, duration_s: f64, substeps: usize) -> Vec<f64> {
    let ss = ContinuousStateSpace::from_tf(g).unwrap();
    let mut x = DVector::<f64>::zeros(ss.order());
    let h = dt_s / substeps as f64;
    let n = (duration_s / dt_s).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    for _ in 0..=n {
        out.push(ss.output(&x, 1.0));
        for _ in 0..substeps {
            let k1 = ss.derivative(&x, 1.0);
            let k2 = ss.derivative(&(&x + &k1 * (h / 2.0)), 1.0);
            let k3 = ss.derivative(&(&x + &k2 * (h / 2.0)), 1.0);
            let k4 = ss.derivative(&(&x + &k3 * h), 1.0);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
    out
}

#[test]
fn position_controllers_k1_k2_k3() {
    // The thesis: bandwidths (crossovers) about 0.12, 0.15, 0.18 Hz;
    // overshoot about 20, 30, 40 %; settling (2.5 %) 10-11, 7-8, 5-6 s.
    // Settling: K3's is within the thesis's 5-6 s; K1's and K2's are not
    // within theirs, and bbr pins its own (E14: 12.9 s and 8.2 s of the
    // linear step response, docs/thesis-errata.md).
    let cases = [
        (
            PositionSpec::thesis_k1(),
            0.12,
            20.0,
            (10.0, 11.0),
            Some(12.85),
        ),
        (
            PositionSpec::thesis_k2(),
            0.15,
            30.0,
            (7.0, 8.0),
            Some(8.17),
        ),
        (PositionSpec::thesis_k3(), 0.18, 40.0, (5.0, 6.0), None),
    ];
    for (spec, bw, overshoot, (settle_lo, settle_hi), settle_e14) in cases {
        let d = design_siso(
            &plants(),
            &SisoSpec {
                position: spec,
                ..SisoSpec::thesis()
            },
        )
        .unwrap();
        let l = &d.position_loop;
        let m = margins(l, &FrequencyGrid::covering(l)).unwrap();
        let t = l.minreal(1e-6).feedback().unwrap();
        let dt = 0.01;
        let y = step_response(&t, dt, 40.0, 10);
        let peak = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let under = y.iter().copied().fold(f64::INFINITY, f64::min);
        let last_out = y.iter().rposition(|v| (v - 1.0).abs() > 0.025).unwrap();
        let settle = (last_out + 1) as f64 * dt;
        // The thesis's modulus-margin rule: the largest gain with MM ≥ 0.5.
        let unit = l.scale(1.0 / spec.gain);
        let gmax = max_gain_for_modulus_margin(&unit, 0.5, 1.0)
            .unwrap()
            .unwrap();
        eprintln!(
            "zero {:.2} Hz, gain {}: crossover {:.4} Hz (thesis {bw}), PM {:.2}°, GM {:.2} dB, MM {:.3}, overshoot {:.1} % (thesis {overshoot}), undershoot {:.1} %, settling {:.2} s; largest gain with MM ≥ 0.5: {:.4}",
            spec.lead_zero_hz,
            spec.gain,
            m.crossover_hz().unwrap(),
            m.phase_margin_deg,
            m.gain_margin_db().unwrap(),
            m.modulus_margin,
            100.0 * (peak - 1.0),
            -100.0 * under,
            settle,
            gmax
        );
        assert!(m.closed_loop_stable && m.modulus_margin >= 0.5);
        assert!((m.crossover_hz().unwrap() - bw).abs() < 0.005);
        assert!((100.0 * (peak - 1.0) - overshoot).abs() < 1.0);
        assert!(gmax >= spec.gain);
        let in_thesis_range = (settle_lo..=settle_hi).contains(&settle);
        match settle_e14 {
            // E14: outside the thesis's range, at bbr's own figure.
            Some(bbr_s) => {
                assert!(!in_thesis_range, "settling {settle} s");
                assert!((settle - bbr_s).abs() < 0.015, "settling {settle} s");
            }
            None => assert!(in_thesis_range, "settling {settle} s"),
        }
    }
    // K1 as printed in Eq. 4.32 (lead pole at 0.05 Hz, not 2 Hz) leaves
    // almost no phase margin and crosses over at 0.07 Hz, not 0.12 Hz.
    let printed_k1 = PositionSpec {
        lead_pole_hz: 0.05,
        ..PositionSpec::thesis_k1()
    };
    let d = design_siso(
        &plants(),
        &SisoSpec {
            position: printed_k1,
            ..SisoSpec::thesis()
        },
    )
    .unwrap();
    let m = margins(&d.position_loop, &FrequencyGrid::covering(&d.position_loop)).unwrap();
    eprintln!(
        "K1 as printed: PM {:.2}° at {:.4} Hz",
        m.phase_margin_deg,
        m.crossover_hz().unwrap()
    );
    assert!(m.phase_margin_deg < 1.0);
    assert!((m.crossover_hz().unwrap() - 0.0707).abs() < 1e-3);
}

// ---------------------------------------------------------------------------
// (d) Tustin against the continuous controllers at 200 Hz.
// ---------------------------------------------------------------------------

const TS: f64 = 0.005;

/// The worst relative error of the discrete against the continuous
/// frequency response up to `f_max_hz`, and the worst phase error, degrees.
fn response_error(g: &TransferFunction, f_max_hz: f64, prewarp_hz: f64) -> (f64, f64) {
    let h = tustin(g, TS, Prewarp::AtHz(prewarp_hz)).unwrap();
    let (mut em, mut ep) = (0.0f64, 0.0f64);
    for i in 0..=2000 {
        let f = f_max_hz * 10f64.powf(-3.0 * (1.0 - i as f64 / 2000.0));
        let (c, d) = (g.eval_hz(f), h.eval_hz(f));
        em = em.max((d.norm() - c.norm()).abs() / c.norm());
        ep = ep.max((d / c).arg().to_degrees().abs());
    }
    (em, ep)
}

#[test]
fn tustin_matches_the_continuous_controllers() {
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    let pitch = d.pitch.transfer_function();
    let pos = d.position_controller.clone();
    let ff = d.feedforward.from_acceleration().unwrap();
    let wc_pitch = d.pitch.bandwidth_hz();
    let m = margins(&d.position_loop, &FrequencyGrid::covering(&d.position_loop)).unwrap();
    let wc_pos = m.crossover_hz().unwrap();
    // Tolerances below 20 Hz and below 2 Hz: relative magnitude, phase (°).
    for (name, g, f0, tol_20, tol_2) in [
        ("pitch lead", &pitch, wc_pitch, (0.025, 0.6), (0.004, 0.2)),
        ("K_xS", &pos, wc_pos, (0.04, 0.3), (3e-4, 0.02)),
        ("K_FF/s²", &ff, wc_pos, (0.07, 0.05), (1e-3, 0.005)),
    ] {
        let h = tustin(g, TS, Prewarp::AtHz(f0)).unwrap();
        // Exact at the prewarp frequency, up to the rounding of the z-domain
        // coefficients (poles at z ≈ 1 − ω_n T: 4e-12 for the 0.15 Hz filter).
        let e0 = (h.eval_hz(f0) - g.eval_hz(f0)).norm() / g.eval_hz(f0).norm();
        eprintln!("{name}: relative error at the prewarp frequency {e0:.1e}");
        assert!(e0 < 1e-10, "{name}: {e0}");
        // DC gain exact.
        assert!(rel(h.dc_gain(), g.dc_gain().unwrap()) < 1e-10);
        for (f_max, (tol_mag, tol_deg)) in [(20.0, tol_20), (2.0, tol_2)] {
            let (em, ep) = response_error(g, f_max, f0);
            eprintln!(
                "{name}: prewarp {f0:.4} Hz, below {f_max} Hz: |Δ|/|G| ≤ {em:.2e}, phase ≤ {ep:.3}°"
            );
            assert!(em < tol_mag && ep < tol_deg, "{name}: {em} {ep}");
        }
    }
    // Without prewarping the response at the crossover is off (mostly in
    // magnitude: the lead's phase is flat at its maximum, 9 Hz).
    let plain = tustin(&pitch, TS, Prewarp::None).unwrap();
    let off = (plain.eval_hz(9.0) - pitch.eval_hz(9.0)).norm() / pitch.eval_hz(9.0).norm();
    eprintln!("pitch lead, plain Tustin: relative error at 9 Hz {off:.2e}");
    assert!(off > 1e-3);
}

#[test]
fn tustin_step_responses_match_the_continuous_ones() {
    let d = design_siso(&plants(), &SisoSpec::thesis()).unwrap();
    let m = margins(&d.position_loop, &FrequencyGrid::covering(&d.position_loop)).unwrap();
    let wc_pos = m.crossover_hz().unwrap();
    // Position controller (order 2), 10 s.
    let mut k: DiscreteStateSpace<2> =
        tustin_state_space(&d.position_controller, TS, Prewarp::AtHz(wc_pos)).unwrap();
    // The continuous response at every half sample.
    let yc = step_response(&d.position_controller, TS / 2.0, 10.0, 10);
    let peak = yc.iter().copied().fold(0.0, f64::max);
    let (mut at_samples, mut shifted): (f64, f64) = (0.0, 0.0);
    for k_index in 0..(yc.len() - 1) / 2 {
        let y = k.step(1.0);
        at_samples = at_samples.max((y - yc[2 * k_index]).abs());
        shifted = shifted.max((y - yc[2 * k_index + 1]).abs());
    }
    eprintln!(
        "K_xS step: peak {peak:.4}, worst |Δ| at the samples {at_samples:.2e}, against the response half a sample later {shifted:.2e}"
    );
    // The trapezoidal rule answers a step as the continuous system answers
    // a ramp over the preceding sample: half a sample of lag.
    assert!(at_samples < 0.05 * peak);
    assert!(shifted < 0.01 * peak);
    // Pitch lead (order 1): its step response jumps to K(∞) = 16 k and
    // decays to k with τ_p = 4.4 ms, faster than the sample time. The
    // Tustin feedthrough is K(s = c) ≈ 0.66 K(∞); from the second sample on
    // the responses agree within 1.5 % of the jump, against the continuous
    // response half a sample later.
    let lead = d.pitch.transfer_function();
    let mut kd: DiscreteStateSpace<1> = tustin_state_space(&lead, TS, Prewarp::AtHz(9.0)).unwrap();
    let yc = step_response(&lead, TS / 2.0, 0.5, 50);
    let jump = lead.high_frequency_gain().abs();
    let kdc = lead.dc_gain().unwrap().abs();
    let (mut first, mut shifted): (f64, f64) = (0.0, 0.0);
    for k_index in 0..(yc.len() - 1) / 2 {
        let y = kd.step(1.0);
        if k_index == 0 {
            first = (y - yc[0]).abs() / jump;
        } else {
            shifted = shifted.max((y - yc[2 * k_index + 1]).abs() / jump);
        }
    }
    eprintln!(
        "pitch lead step: jump {jump:.1}, first sample |Δ|/jump {first:.3}, then against the response half a sample later ≤ {shifted:.2e}"
    );
    assert!(first < 0.4);
    assert!(shifted < 0.015);
    // The final value is the DC gain exactly.
    for _ in 0..400 {
        kd.step(1.0);
    }
    assert!((kd.step(1.0) - lead.dc_gain().unwrap()).abs() < 1e-9 * kdc);
    // Feedforward filter (order 2): steady state set without transient.
    let ff = d.feedforward.from_acceleration().unwrap();
    let mut kf: DiscreteStateSpace<2> = tustin_state_space(&ff, TS, Prewarp::AtHz(wc_pos)).unwrap();
    assert!(kf.set_steady_state(4.0));
    let y = kf.step(4.0);
    assert!((y - 1.0).abs() < 1e-9, "{y}");
}

// ---------------------------------------------------------------------------
// (e) The reference generator.
// ---------------------------------------------------------------------------

fn check_profile(limits: &ReferenceLimits, start: f64, target: f64) -> MotionProfile {
    let p = MotionProfile::plan(start, target, limits).unwrap();
    let tol = 1e-9;
    let n = 20_000;
    let t_end = p.duration_s();
    let mut prev: Option<ReferenceSample> = None;
    for i in 0..=n {
        let t = t_end * i as f64 / n as f64;
        let r = p.sample(t);
        assert!(r.velocity_m_s.abs() <= limits.velocity_m_s() * (1.0 + tol));
        assert!(r.acceleration_m_s2.abs() <= limits.acceleration_m_s2() * (1.0 + tol));
        assert!(r.jerk_m_s3.abs() <= limits.jerk_m_s3() * (1.0 + tol));
        assert!(r.snap_m_s4.abs() <= limits.snap_m_s4() * (1.0 + tol));
        // Monotone towards the target, within the interval.
        let (lo, hi) = (start.min(target), start.max(target));
        assert!(r.position_m >= lo - 1e-12 && r.position_m <= hi + 1e-12);
        if let Some(q) = prev {
            let dir = (target - start).signum();
            assert!(dir * (r.position_m - q.position_m) >= -1e-12);
            // Continuity of position, velocity, acceleration, jerk.
            let dt = t_end / n as f64;
            assert!((r.position_m - q.position_m).abs() <= limits.velocity_m_s() * dt * 1.0001);
            assert!(
                (r.velocity_m_s - q.velocity_m_s).abs() <= limits.acceleration_m_s2() * dt * 1.0001
            );
            assert!(
                (r.acceleration_m_s2 - q.acceleration_m_s2).abs()
                    <= limits.jerk_m_s3() * dt * 1.0001
            );
            assert!((r.jerk_m_s3 - q.jerk_m_s3).abs() <= limits.snap_m_s4() * dt * 1.0001);
        }
        // Symmetry: x(t) + x(T − t) = start + target, v(t) = v(T − t).
        let m = p.sample(t_end - t);
        assert!((r.position_m + m.position_m - start - target).abs() < 1e-12);
        assert!((r.velocity_m_s - m.velocity_m_s).abs() < 1e-12);
        assert!((r.acceleration_m_s2 + m.acceleration_m_s2).abs() < 1e-12);
        prev = Some(r);
    }
    let end = p.sample(t_end);
    assert_eq!(end.position_m, target);
    assert_eq!(end.velocity_m_s, 0.0);
    assert_eq!(p.sample(t_end + 1.0).position_m, target);
    assert_eq!(p.sample(0.0).position_m, start);
    p
}

#[test]
fn reference_generator_long_and_short_moves() {
    let limits = ReferenceLimits::builder().build().unwrap();
    // 3 m: every bound is reached.
    let p = check_profile(&limits, 0.0, 3.0);
    eprintln!(
        "3 m: T = {:.4} s, durations {:?}, peaks v {:.4} a {:.4} j {:.4}",
        p.duration_s(),
        p.segment_durations_s(),
        p.peak_velocity_m_s(),
        p.peak_acceleration_m_s2(),
        p.peak_jerk_m_s3()
    );
    assert!((p.peak_velocity_m_s() - 1.0).abs() < 1e-12);
    assert!((p.peak_acceleration_m_s2() - 4.0).abs() < 1e-12);
    assert!((p.duration_s() - 3.38).abs() < 1e-9);
    // 0.01 m: only snap segments; v_max and a_max are never reached.
    let q = check_profile(&limits, 0.0, 0.01);
    eprintln!(
        "0.01 m: T = {:.4} s, durations {:?}, peaks v {:.4} a {:.4} j {:.4}",
        q.duration_s(),
        q.segment_durations_s(),
        q.peak_velocity_m_s(),
        q.peak_acceleration_m_s2(),
        q.peak_jerk_m_s3()
    );
    assert!(q.peak_velocity_m_s() < 0.5 && q.peak_acceleration_m_s2() < 4.0);
    let [t1, t2, t3, t4] = q.segment_durations_s();
    assert!(t2 == 0.0 && t3 == 0.0 && t4 == 0.0);
    assert!((t1 - (0.01f64 / 8000.0).powf(0.25)).abs() < 1e-15);
    // Backwards, from a non-zero start, and with other limits.
    check_profile(&limits, 1.5, -0.75);
    let tight = ReferenceLimits::new(0.3, 1.0, 3.0, 100.0).unwrap();
    for d in [0.001, 0.05, 0.2, 1.0, 5.0] {
        check_profile(&tight, 0.0, d);
    }
}

#[test]
fn reference_generator_at_the_loop_rate() {
    let settings = ReferenceSettings {
        limits: ReferenceLimits::builder().build().unwrap(),
        sample_time_s: TS,
    };
    let mut g = ReferenceGenerator::new(settings, 0.5).unwrap();
    g.set_target(3.5).unwrap();
    let steps = (g.profile().duration_s() / TS).ceil() as usize;
    let mut last = ReferenceSample::default();
    for _ in 0..=steps {
        last = g.step();
    }
    assert!(g.is_at_rest());
    assert_eq!(last.position_m, 3.5);
    assert_eq!(g.step().position_m, 3.5);
    // A second move starts from the held set point.
    g.set_target(3.49).unwrap();
    assert_eq!(g.step().position_m, 3.5);
    assert!(g.step().position_m < 3.5);

    // The thesis's (0, 0) → (3, 1) move along the line: the vector speed
    // stays within v_max.
    let p = PlanarMotionProfile::plan([0.0, 0.0], [3.0, 1.0], &settings.limits).unwrap();
    let t_end = p.along().duration_s();
    for i in 0..=1000 {
        let [x, y] = p.sample(t_end * i as f64 / 1000.0);
        assert!(x.velocity_m_s.hypot(y.velocity_m_s) <= 1.0 + 1e-12);
    }
    let [x, y] = p.sample(t_end);
    assert_eq!((x.position_m, y.position_m), (3.0, 1.0));
}

/// The x plane of the thesis's plants as a state space `(x_S, ψy, ẋ_S,
/// ψ̇y)`: ψ̈y = 11.49 ψy + 3.544 τy and, from Eq. 4.27's
/// (−0.8485 s² + 4.029)/s² per ψy, ẍ_S = c ψy + d τy with d = −0.8485 ·
/// 3.544 and c = 4.029 + d · 11.49/3.544.
fn x_plane_step(s: &mut [f64; 4], tau: f64, dt: f64) {
    let (a, b) = (11.49, 3.544);
    let d = -0.8485 * b;
    let c = 4.029 + d * a / b;
    // 0.1 ms substeps of semi-implicit Euler over the tick (the torque held).
    let n = (dt / 1e-4).round() as usize;
    let h = dt / n as f64;
    for _ in 0..n {
        s[2] += h * (c * s[1] + d * tau);
        s[3] += h * (a * s[1] + b * tau);
        s[0] += h * s[2];
        s[1] += h * s[3];
    }
}

/// The ball's position error after `seconds` of the SISO law `spec` on the
/// thesis's x plane, holding x_S = 0 with a tilt estimate biased by
/// `bias_rad` (the accelerometer's bias in the complementary filter).
fn position_error_with_tilt_bias(spec: &SisoSpec, bias_rad: f64, seconds: f64) -> f64 {
    use bbr_core::control::{ControlLaw, Reference, SisoLaw};
    let dt = 0.005;
    let mut law = SisoLaw::new(&design_siso(&plants(), spec).unwrap(), dt).unwrap();
    let r = Reference {
        state: Default::default(),
        accel_m_s2: [0.0; 2],
    };
    let mut s = [0.0; 4];
    for _ in 0..(seconds / dt).round() as usize {
        let mut x = bbr_core::control::StateVector::zeros();
        x[0] = s[0];
        x[3] = s[1] + bias_rad;
        x[8] = s[3];
        let tau = law.update(&x, &r);
        x_plane_step(&mut s, tau[1], dt);
    }
    s[0]
}

/// A constant tilt bias δ leaves the thesis's cascade off its reference by
/// exactly δ / K_xS(0) (the attitude loop holds the measured tilt at its
/// reference, so at rest the position controller must put out δ: 0.3° over
/// 0.062 rad/m is 8.45 cm); the implementable design's integral takes the
/// offset away, holding δ itself.
#[test]
fn the_position_integral_removes_the_offset_of_a_tilt_bias() {
    let bias = 0.3f64.to_radians();
    let thesis = position_error_with_tilt_bias(&SisoSpec::thesis(), bias, 120.0);
    let expected = -bias / 0.062;
    println!("thesis: {thesis:.5} m off (δ/k = {expected:.5} m)");
    assert!(rel(thesis, expected) < 1e-3, "{thesis} vs {expected}");
    let integral = position_error_with_tilt_bias(&SisoSpec::implementable(), bias, 120.0);
    println!("implementable: {integral:.2e} m off");
    assert!(integral.abs() < 1e-4, "{integral}");
}

/// The integral holds at most its bound however long the error lasts (its
/// anti-windup), and a NaN error leaves it where it was.
#[test]
fn the_position_integral_is_bounded_and_survives_a_nan() {
    use bbr_core::control::{ControlLaw, Reference, SisoLaw};
    let spec = SisoSpec::implementable();
    let max = spec.position_integral.unwrap().max_tilt_rad;
    assert!((max.to_degrees() - 2.0).abs() < 1e-12);
    let mut law = SisoLaw::new(&design_siso(&plants(), &spec).unwrap(), 0.005).unwrap();
    let mut r = Reference {
        state: Default::default(),
        accel_m_s2: [0.0; 2],
    };
    r.state[0] = 5.0;
    r.state[1] = -5.0;
    let x = bbr_core::control::StateVector::zeros();
    for _ in 0..20_000 {
        law.update(&x, &r);
    }
    let [ix, iy] = law.integral_tilt_rad();
    assert_eq!([ix, iy], [max, -max]);
    let mut bad = x;
    bad[0] = f64::NAN;
    law.update(&bad, &r);
    assert_eq!(law.integral_tilt_rad()[0], max);
    law.reset();
    assert_eq!(law.integral_tilt_rad(), [0.0, 0.0]);
    // The thesis's design has none.
    let thesis =
        SisoLaw::new(&design_siso(&plants(), &SisoSpec::thesis()).unwrap(), 0.005).unwrap();
    assert_eq!(thesis.integral_tilt_rad(), [0.0, 0.0]);
}

/// A bound beyond 5° (a wind-up, not a bias) is refused, naming it.
#[test]
fn an_integral_bound_beyond_5_degrees_is_refused() {
    let mut spec = SisoSpec::implementable();
    for bad in [6f64.to_radians(), f64::NAN, f64::INFINITY, 0.0, -0.01] {
        spec.position_integral.as_mut().unwrap().max_tilt_rad = bad;
        let e = design_siso(&plants(), &spec).unwrap_err().to_string();
        assert!(e.contains("integral tilt bound"), "{bad}: {e}");
    }
}
