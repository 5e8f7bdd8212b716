//! The CARE on examples of the CAREX collection, against scipy.
//!
//! Sources of the problems (our own copies, written from the published
//! definitions):
//!
//! * P. Benner, A. J. Laub and V. Mehrmann, "A collection of benchmark
//!   examples for the numerical solution of algebraic Riccati equations I:
//!   continuous-time case", Technical Report SPC 95_22, TU Chemnitz-Zwickau,
//!   1995;
//! * J. Abels and P. Benner, "CAREX — a collection of benchmark examples for
//!   continuous-time algebraic Riccati equations (version 2.0)", SLICOT
//!   Working Note 1999-14, 1999, whose data and closed-form solutions are
//!   those of SLICOT's generator `BB01AD` (read, not copied, for Ex. 1.1, 1.2,
//!   2.1, 2.3, 2.4, 2.6, 2.8, 3.2 and 4.1, with several parameters each:
//!   sixteen cases).
//!
//! The fixture `tests/fixtures/riccati_carex.json` is written by
//! `scripts/gen_riccati_fixtures.py carex`: the float64 data, scipy's
//! `solve_continuous_are` (with its default `balanced=True`), and the
//! stabilizing solution of the float64 data computed by Newton steps in
//! 80-digit arithmetic from the published closed form (from scipy's answer
//! for Ex. 2.8 and 4.1, which have none), with scipy's relative error
//! against it.
//!
//! The test asserts, for every case whose closed loop is outside the
//! round-off band of the stability boundary (`min |Re λ| / ‖A‖_F` of the
//! reference above twice `MARGINAL_BAND_ULPS · ε ‖A − B K‖_F / ‖A‖_F`):
//! `err_bbr ≤ max(10 · err_scipy, floor)` (and, as a regression bound on
//! what the solver achieves, `err_bbr ≤ floor`), where `floor` =
//! [`ROUNDING_FLOOR_ULPS`]` · n · ε`: rounding the exact solution to float64
//! alone costs up to `ε/2` relative, and evaluating the residual of a
//! well-conditioned problem a few `n ε` more, so no float64 solver can
//! promise less than a small multiple of `n ε`; where scipy is already at
//! that level, ten times its error would demand better than the arithmetic
//! allows. Near-marginal cases solved (`min |Re λ| < 10⁻¹¹ ‖A − B K‖_F`:
//! Ex. 2.3 with `ε = 5·10⁻¹³`, Ex. 2.8 with `ε = 10⁻⁶`, closed loops at
//! `−5·10⁻¹³`) must report the closed-loop eigenvalue nearest the axis to
//! `10 ε ‖A − B K‖_F` and a residual of at most 10⁻¹⁴. A case inside half the
//! band (Ex. 2.8 with `ε = 10⁻⁷`: `−4.8·10⁻¹⁵ ± i`, where scipy's error is
//! `10⁻²`) must be refused, with a reported margin inside the band.

use bbr_core::riccati::{MARGINAL_BAND_ULPS, RiccatiError, RiccatiSolution, solve_care};
use nalgebra::DMatrix;
use serde::Deserialize;

/// Multiple of `n ε` below which no error is asked for (see the module
/// documentation).
const ROUNDING_FLOOR_ULPS: f64 = 8.0;

/// How many times scipy's error bbr may have.
const SCIPY_FACTOR: f64 = 10.0;

#[derive(Deserialize)]
struct Fixture {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    description: String,
    n: usize,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    p_reference: Vec<Vec<f64>>,
    p_reference_lo: Vec<Vec<f64>>,
    scipy_relative_error: f64,
    published_solution: bool,
    closed_loop_min_abs_re_over_norm_a: f64,
    closed_loop_eigenvalues_re: Vec<f64>,
}

fn mat(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let nrows = rows.len();
    let ncols = rows.first().map_or(0, Vec::len);
    DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j])
}

fn fixture() -> Fixture {
    serde_json::from_str(include_str!("fixtures/riccati_carex.json")).expect("fixture parses")
}

#[test]
fn carex_problems_are_solved_within_ten_times_scipys_error() {
    let fixture = fixture();
    assert!(fixture.cases.len() >= 6);
    // The collection's ill-conditioned and near-marginal cases are there.
    assert!(fixture.cases.iter().any(|c| c.scipy_relative_error > 1e-12));
    assert!(fixture.cases.iter().any(|c| {
        c.closed_loop_eigenvalues_re
            .iter()
            .any(|re| re.abs() < 1e-12)
    }));
    assert!(
        fixture
            .cases
            .iter()
            .filter(|c| c.published_solution)
            .count()
            >= 6
    );
    let mut failures = Vec::new();
    for case in &fixture.cases {
        let (a, b, q, r) = (mat(&case.a), mat(&case.b), mat(&case.q), mat(&case.r));
        let p_ref = mat(&case.p_reference);
        let p_ref_lo = mat(&case.p_reference_lo);
        let floor = ROUNDING_FLOOR_ULPS * case.n as f64 * f64::EPSILON;
        let bound = (SCIPY_FACTOR * case.scipy_relative_error).max(floor);
        // Inside the round-off band around the axis (see
        // `MARGINAL_BAND_ULPS`) the solver must refuse, well outside it solve.
        let k_ref = r.clone().try_inverse().expect("R invertible") * b.transpose() * &p_ref;
        let band = MARGINAL_BAND_ULPS * f64::EPSILON * (&a - &b * &k_ref).norm() / a.norm();
        let margin = case.closed_loop_min_abs_re_over_norm_a;
        let result = solve_care(&a, &b, &q, &r);
        if margin < 0.5 * band {
            match &result {
                Err(
                    e @ (RiccatiError::MarginallyStable {
                        relative_margin, ..
                    }
                    | RiccatiError::NotStabilizing {
                        relative_margin, ..
                    }),
                ) => {
                    eprintln!("{:22} refused as it must be: {e}", case.name);
                    // The message says how close to marginal: a margin
                    // (either side of the axis) inside the band too.
                    if relative_margin.is_nan() || relative_margin.abs() > band {
                        failures.push(format!(
                            "{}: reported margin {relative_margin:e}, band {band:e}",
                            case.name
                        ));
                    }
                }
                other => failures.push(format!(
                    "{}: margin {margin:.1e} inside the band {band:.1e}, not refused: {other:?}",
                    case.name
                )),
            }
            continue;
        }
        match result {
            Ok(sol) if margin < 2.0 * band => {
                eprintln!(
                    "{:22} near the band, solved: residual {:.1e}",
                    case.name, sol.relative_residual
                );
            }
            Err(e) if margin < 2.0 * band => {
                eprintln!("{:22} near the band, refused: {e}", case.name);
            }
            Ok(sol) => {
                // ‖P − (hi + lo)‖ / ‖hi‖, the difference taken in float64
                // first (exact for the entries that agree to a few ulps).
                let err = (&sol.p - &p_ref - &p_ref_lo).norm() / p_ref.norm();
                failures.extend(near_marginal_failure(case, &sol, &a));
                let max_re = sol
                    .closed_loop_eigenvalues
                    .iter()
                    .map(|l| l.re)
                    .fold(f64::NEG_INFINITY, f64::max);
                eprintln!(
                    "{:22} bbr {err:.2e} scipy {:.2e} bound {bound:.1e} residual {:.1e} max Re(cl) {max_re:.3e} doubling {} newton {}  ({})",
                    case.name,
                    case.scipy_relative_error,
                    sol.relative_residual,
                    sol.doubling_steps,
                    sol.newton_steps,
                    case.description
                );
                if err.is_nan() || err > bound {
                    failures.push(format!("{}: error {err:.2e} > {bound:.2e}", case.name));
                }
                // What the doubled-precision Newton refinement achieves, kept
                // as a regression bound: the rounded solution, to the floor.
                if err > floor {
                    failures.push(format!(
                        "{}: error {err:.2e} above the rounding floor {floor:.2e}",
                        case.name
                    ));
                }
            }
            Err(e) => {
                eprintln!("{:22} refused: {e}", case.name);
                failures.push(format!("{}: refused: {e}", case.name));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Near-marginal problems are solved, not refused, and the solution reports
/// what tells how near: the closed-loop eigenvalues (the one nearest the
/// axis to within the accuracy its conditioning allows) and the residual.
/// The failure found, if any.
fn near_marginal_failure(case: &Case, sol: &RiccatiSolution, a: &DMatrix<f64>) -> Option<String> {
    let closed_loop_norm = (a - &case_b(case) * &sol.k).norm();
    let nearest = case
        .closed_loop_eigenvalues_re
        .iter()
        .fold(f64::INFINITY, |m, re| m.min(re.abs()));
    if nearest >= NEAR_MARGINAL * closed_loop_norm {
        return None;
    }
    let reference = case
        .closed_loop_eigenvalues_re
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let got = sol
        .closed_loop_eigenvalues
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    // ε‖A − BK‖ absolute on the eigenvalue, times a margin for its
    // condition number (the closed loops here are near-normal).
    let tolerance = 10.0 * f64::EPSILON * closed_loop_norm;
    eprintln!(
        "{:22} near-marginal: max Re(closed loop) {got:.4e}, reference {reference:.4e}, tolerance {tolerance:.1e}",
        case.name
    );
    if !(got < 0.0 && (got - reference).abs() <= tolerance) {
        return Some(format!(
            "{}: max Re(closed loop) {got:e}, reference {reference:e}",
            case.name
        ));
    }
    (sol.relative_residual > NEAR_MARGINAL_RESIDUAL)
        .then(|| format!("{}: residual {:e}", case.name, sol.relative_residual))
}

/// Largest relative residual accepted of a near-marginal solution (the
/// solver's own bound is 10⁻⁹; these are solved to round-off).
const NEAR_MARGINAL_RESIDUAL: f64 = 1e-14;

/// Below this `min |Re λ| / ‖A − B K‖_F` of the closed loop a case counts
/// as near-marginal (relative to the closed loop, which sets the round-off
/// of its eigenvalues: Ex. 2.3 with `ε = 5·10⁻¹³` has `‖A‖_F = ε`).
const NEAR_MARGINAL: f64 = 1e-11;

fn case_b(case: &Case) -> DMatrix<f64> {
    mat(&case.b)
}

/// A problem that is marginal, not just near it, is refused: here `A` has
/// an uncontrollable mode at `+10⁻¹³`, and the error names it (the message
/// of a closed loop found unstable, which says how far past the axis it is,
/// is tested in `bbr_core::riccati`'s unit tests).
#[test]
fn a_marginal_uncontrollable_mode_is_refused_by_name() {
    let a = DMatrix::from_row_slice(2, 2, &[1e-13, 0.0, 0.0, 1.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::identity(1, 1);
    match solve_care(&a, &b, &q, &r) {
        Err(RiccatiError::NotStabilizable { eigenvalue, .. }) => {
            assert_eq!(eigenvalue.re, 1e-13);
        }
        other => panic!("{other:?}"),
    }
}

/// README's figures of scipy on the collection come from the fixture (made
/// by `scripts/gen_riccati_fixtures.py carex`, 80-digit references): 16 cases
/// solved, scipy's error from 2.2e-16 to 7.8e-2 over them, and the
/// near-marginal Ex. 2.8 whose closed loops README quotes.
#[test]
fn readme_s_scipy_figures_are_the_fixture_s() {
    let fixture = fixture();
    assert_eq!(fixture.cases.len(), 17, "16 solved and one refused");
    let case = |name: &str| {
        fixture
            .cases
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no case {name}"))
    };
    let scipy = |name: &str| format!("{:.1e}", case(name).scipy_relative_error);
    assert_eq!(scipy("carex_2_1_eps1e-08"), "1.3e-8");
    assert_eq!(scipy("carex_2_4_eps1e-08"), "1.0e-9");
    assert_eq!(scipy("carex_4_1_n21"), "3.0e-7");
    assert_eq!(scipy("carex_2_8_eps1e-06"), "2.1e-4");
    assert_eq!(scipy("carex_2_8_eps1e-07"), "1.1e-2");
    let solved = fixture
        .cases
        .iter()
        .filter(|c| c.name != "carex_2_8_eps1e-07");
    let (lo, hi) = solved.fold((f64::INFINITY, 0.0f64), |(lo, hi), c| {
        (
            lo.min(c.scipy_relative_error),
            hi.max(c.scipy_relative_error),
        )
    });
    assert_eq!(
        (format!("{lo:.1e}"), format!("{hi:.1e}")),
        ("2.2e-16".into(), "7.8e-2".into())
    );
    let nearest = |name: &str| {
        case(name)
            .closed_loop_eigenvalues_re
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    };
    assert_eq!(format!("{:.1e}", nearest("carex_2_8_eps1e-06")), "-5.0e-13");
    assert_eq!(format!("{:.1e}", nearest("carex_2_8_eps1e-07")), "-4.8e-15");
    assert_eq!(ROUNDING_FLOOR_ULPS, 8.0);
}
