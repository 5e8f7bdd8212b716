//! The Riccati solvers and the zero-order hold against scipy.
//!
//! Fixtures: `tests/fixtures/riccati_random.json` and
//! `tests/fixtures/riccati_robot.json`, made by
//! `scripts/gen_riccati_fixtures.py` (scipy's `solve_continuous_are`,
//! `solve_discrete_are` and `cont2discrete(method='zoh')`, fixed seed). Each
//! case also holds a reference `P` refined with residuals in 50-digit
//! arithmetic, so that the tests can tell our error from scipy's.

use bbr_core::lti::discretize::zoh;
use bbr_core::riccati::{RiccatiError, RiccatiMatrix, RiccatiSolution, solve_care, solve_dare};
use nalgebra::{Complex, DMatrix};
use serde::Deserialize;

/// `‖P − P_scipy‖_F / ‖P_scipy‖_F` allowed.
const MAX_P_DIFFERENCE: f64 = 1e-8;
/// Relative residual allowed in the tests (the solvers accept up to 1e-9).
const MAX_TEST_RESIDUAL: f64 = 1e-10;
/// Agreement of our zero-order hold with scipy's.
const MAX_ZOH_DIFFERENCE: f64 = 1e-12;

#[derive(Deserialize)]
struct Fixture {
    seed: u64,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Continuous {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    dt_s: f64,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    kind: String,
    n: usize,
    m: usize,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    p: Vec<Vec<f64>>,
    p_reference: Vec<Vec<f64>>,
    scipy_relative_error: f64,
    continuous: Option<Continuous>,
}

fn mat(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let nrows = rows.len();
    let ncols = rows.first().map_or(0, Vec::len);
    DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j])
}

fn load(text: &str) -> Fixture {
    serde_json::from_str(text).expect("fixture parses")
}

fn rel_diff(x: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    (x - reference).norm() / reference.norm()
}

/// The relative residual recomputed here, independently of the solver, with
/// the normalisation documented in `bbr_core::riccati`.
fn independent_residual(
    kind: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let r_inv = r.clone().try_inverse().expect("R invertible");
    if kind == "care" {
        let atp = a.transpose() * p;
        let pa = p * a;
        let pgp = p * b * &r_inv * b.transpose() * p;
        let res = &atp + &pa - &pgp + q;
        res.norm() / (atp.norm() + pa.norm() + pgp.norm() + q.norm())
    } else {
        let apa = a.transpose() * p * a;
        let s_inv = (r + b.transpose() * p * b)
            .try_inverse()
            .expect("S invertible");
        let coupling = a.transpose() * p * b * s_inv * b.transpose() * p * a;
        let res = &apa - p - &coupling + q;
        res.norm() / (apa.norm() + p.norm() + coupling.norm() + q.norm())
    }
}

fn solve(
    kind: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, RiccatiError> {
    match kind {
        "care" => solve_care(a, b, q, r),
        "dare" => solve_dare(a, b, q, r),
        other => panic!("unknown kind {other}"),
    }
}

/// Checks everything we promise about one solution; returns
/// (difference to scipy, difference to the reference, residual).
fn check_solution(
    case: &Case,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    sol: &RiccatiSolution,
) -> (f64, f64, f64) {
    let q = mat(&case.q);
    let r = mat(&case.r);
    let p_scipy = mat(&case.p);
    let p_ref = mat(&case.p_reference);
    let diff = rel_diff(&sol.p, &p_scipy);
    let diff_ref = rel_diff(&sol.p, &p_ref);
    let residual = independent_residual(&case.kind, a, b, &q, &r, &sol.p);
    assert!(
        diff < MAX_P_DIFFERENCE,
        "{}: |P - P_scipy|/|P_scipy| = {diff:e}",
        case.name
    );
    assert!(
        sol.relative_residual < MAX_TEST_RESIDUAL,
        "{}: solver residual {:e}",
        case.name,
        sol.relative_residual
    );
    assert!(
        residual < MAX_TEST_RESIDUAL,
        "{}: recomputed residual {residual:e}",
        case.name
    );
    // P symmetric.
    assert!(
        (&sol.p - sol.p.transpose()).norm() <= 1e-14 * sol.p.norm(),
        "{}: P not symmetric",
        case.name
    );
    // The gain formula.
    let k = if case.kind == "care" {
        r.clone().try_inverse().expect("R invertible") * b.transpose() * &sol.p
    } else {
        (&r + b.transpose() * &sol.p * b)
            .try_inverse()
            .expect("S invertible")
            * b.transpose()
            * &sol.p
            * a
    };
    assert!(
        rel_diff(&sol.k, &k) < 1e-10,
        "{}: K = {:e} off",
        case.name,
        rel_diff(&sol.k, &k)
    );
    // Closed-loop eigenvalues: stable, and those of A − B K.
    let ac = a - b * &sol.k;
    let mut expected: Vec<Complex<f64>> = ac.complex_eigenvalues().iter().copied().collect();
    let mut got = sol.closed_loop_eigenvalues.clone();
    assert_eq!(got.len(), case.n);
    for l in &got {
        if case.kind == "care" {
            assert!(l.re < 0.0, "{}: closed-loop eigenvalue {l}", case.name);
        } else {
            assert!(l.norm() < 1.0, "{}: closed-loop eigenvalue {l}", case.name);
        }
    }
    let by_parts =
        |x: &Complex<f64>, y: &Complex<f64>| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im));
    expected.sort_by(by_parts);
    got.sort_by(by_parts);
    let scale = ac.norm();
    for (x, y) in got.iter().zip(&expected) {
        // Eigenvalues of defective closed loops are sensitive; 1e-6 relative
        // is far below any control-design concern and catches a wrong set.
        assert!(
            (x - y).norm() <= 1e-6 * scale.max(1.0),
            "{}: eigenvalue {x} vs {y}",
            case.name
        );
    }
    (diff, diff_ref, residual)
}

struct Worst {
    label: &'static str,
    diff: (f64, String),
    diff_ref: (f64, String),
    residual: (f64, String),
    recomputed: (f64, String),
}

impl Worst {
    fn new(label: &'static str) -> Self {
        Self {
            label,
            diff: (0.0, String::new()),
            diff_ref: (0.0, String::new()),
            residual: (0.0, String::new()),
            recomputed: (0.0, String::new()),
        }
    }
    fn update(&mut self, name: &str, (d, dr, recomputed): (f64, f64, f64), own: f64) {
        if recomputed >= self.recomputed.0 {
            self.recomputed = (recomputed, name.to_string());
        }
        let res = own;
        if d >= self.diff.0 {
            self.diff = (d, name.to_string());
        }
        if dr >= self.diff_ref.0 {
            self.diff_ref = (dr, name.to_string());
        }
        if res >= self.residual.0 {
            self.residual = (res, name.to_string());
        }
    }
    fn report(&self) {
        eprintln!(
            "{}: worst |P - P_scipy|/|P_scipy| = {:.2e} ({}), worst |P - P_ref|/|P_ref| = {:.2e} ({}), worst relative residual = {:.2e} ({}), recomputed here {:.2e} ({})",
            self.label,
            self.diff.0,
            self.diff.1,
            self.diff_ref.0,
            self.diff_ref.1,
            self.residual.0,
            self.residual.1,
            self.recomputed.0,
            self.recomputed.1
        );
    }
}

#[test]
fn random_systems_agree_with_scipy() {
    let fixture = load(include_str!("fixtures/riccati_random.json"));
    assert_eq!(fixture.seed, 20240613);
    let cares = fixture.cases.iter().filter(|c| c.kind == "care").count();
    let dares = fixture.cases.iter().filter(|c| c.kind == "dare").count();
    assert!(
        cares >= 20 && dares >= 20,
        "{cares} CARE and {dares} DARE cases"
    );
    assert!(fixture.cases.iter().any(|c| c.n == 12));
    let mut worst_care = Worst::new("random CARE");
    let mut worst_dare = Worst::new("random DARE");
    for case in &fixture.cases {
        let (a, b, q, r) = (mat(&case.a), mat(&case.b), mat(&case.q), mat(&case.r));
        assert_eq!((a.nrows(), b.ncols()), (case.n, case.m));
        // Only cases where scipy itself is accurate are meaningful at 1e-8.
        assert!(case.scipy_relative_error < 1e-9, "{}", case.name);
        let sol =
            solve(&case.kind, &a, &b, &q, &r).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let stats = check_solution(case, &a, &b, &sol);
        eprintln!(
            "{:40} |dP|/|P_scipy| {:.1e} |dP|/|P_ref| {:.1e} residual {:.1e} (recomputed {:.1e}, of P_ref {:.1e}) doubling {} newton {}",
            case.name,
            stats.0,
            stats.1,
            sol.relative_residual,
            stats.2,
            independent_residual(&case.kind, &a, &b, &q, &r, &mat(&case.p_reference)),
            sol.doubling_steps,
            sol.newton_steps
        );
        if case.kind == "care" {
            worst_care.update(&case.name, stats, sol.relative_residual);
        } else {
            worst_dare.update(&case.name, stats, sol.relative_residual);
        }
    }
    worst_care.report();
    worst_dare.report();
}

/// The robot model built here from its equations, to check the fixture
/// script's matrices independently: in each vertical plane
/// `M [s̈; ψ̈] = [0; K ψ] + [±1/r_W; ∓r_S/r_W] τ`, and `ψ̈z = 26.5 τz`.
fn robot_model(m: [[f64; 2]; 2]) -> (DMatrix<f64>, DMatrix<f64>) {
    let (k, r_w, r_s) = (39.7305, 0.05, 0.115);
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let m_inv = [
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ];
    let apply = |v: [f64; 2]| {
        [
            m_inv[0][0] * v[0] + m_inv[0][1] * v[1],
            m_inv[1][0] * v[0] + m_inv[1][1] * v[1],
        ]
    };
    let mut a = DMatrix::<f64>::zeros(10, 10);
    let mut b = DMatrix::<f64>::zeros(10, 3);
    for i in 0..5 {
        a[(i, i + 5)] = 1.0;
    }
    let lean = apply([0.0, k]);
    // y plane: (y_S, ψx) = states 1, 2, rates 6, 7, torque τx.
    a[(6, 2)] = lean[0];
    a[(7, 2)] = lean[1];
    let by = apply([1.0 / r_w, -r_s / r_w]);
    b[(6, 0)] = by[0];
    b[(7, 0)] = by[1];
    // x plane: (x_S, ψy) = states 0, 3, rates 5, 8, torque τy.
    a[(5, 3)] = lean[0];
    a[(8, 3)] = lean[1];
    let bx = apply([-1.0 / r_w, r_s / r_w]);
    b[(5, 1)] = bx[0];
    b[(8, 1)] = bx[1];
    b[(9, 2)] = 26.5;
    (a, b)
}

#[test]
fn robot_model_care_dare_and_zoh_agree_with_scipy() {
    let fixture = load(include_str!("fixtures/riccati_robot.json"));
    assert_eq!(fixture.cases.len(), 4);
    let deg = std::f64::consts::PI / 180.0;
    let maxima = [0.5, 0.5, 10.0 * deg, 10.0 * deg, 60.0 * deg];
    let q_bryson = DMatrix::from_fn(10, 10, |i, j| {
        if i != j {
            0.0
        } else if i < 5 {
            1.0 / (maxima[i] * maxima[i])
        } else {
            1.0 / (3.0 * maxima[i - 5]).powi(2)
        }
    });
    let r_bryson = DMatrix::<f64>::identity(3, 3) * (0.25 / (3.75 * 3.75));
    let mut worst = Worst::new("robot");
    for case in &fixture.cases {
        let (a, b, q, r) = (mat(&case.a), mat(&case.b), mat(&case.q), mat(&case.r));
        assert!(rel_diff(&q, &q_bryson) < 1e-15, "{}: Q", case.name);
        assert!(rel_diff(&r, &r_bryson) < 1e-15, "{}: R", case.name);
        let masses = if case.name.contains("thesis") {
            [[16.0923, 8.0126], [8.0126, 7.44705]]
        } else {
            [[16.0923, 3.9626], [3.9626, 2.5263]]
        };
        let (a_c, b_c) = robot_model(masses);
        let sol =
            solve(&case.kind, &a, &b, &q, &r).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let stats = check_solution(case, &a, &b, &sol);
        eprintln!(
            "{:24} |dP|/|P_scipy| {:.1e} |dP|/|P_ref| {:.1e} residual {:.1e} (recomputed {:.1e}) doubling {} newton {}",
            case.name,
            stats.0,
            stats.1,
            sol.relative_residual,
            stats.2,
            sol.doubling_steps,
            sol.newton_steps
        );
        worst.update(&case.name, stats, sol.relative_residual);
        if case.kind == "care" {
            assert!(rel_diff(&a, &a_c) < 1e-14, "{}: A", case.name);
            assert!(rel_diff(&b, &b_c) < 1e-14, "{}: B", case.name);
            continue;
        }
        let cont = case
            .continuous
            .as_ref()
            .expect("dare robot cases keep the continuous model");
        let (a_cont, b_cont) = (mat(&cont.a), mat(&cont.b));
        assert!(
            rel_diff(&a_cont, &a_c) < 1e-14,
            "{}: continuous A",
            case.name
        );
        assert!(
            rel_diff(&b_cont, &b_c) < 1e-14,
            "{}: continuous B",
            case.name
        );
        assert_eq!(cont.dt_s, 0.005);
        // Our zero-order hold against scipy's cont2discrete.
        let (ad, bd) = zoh(&a_cont, &b_cont, cont.dt_s).expect("zoh");
        let ad_diff = (&ad - &a).amax();
        let bd_diff = (&bd - &b).amax();
        eprintln!(
            "{:24} zoh max |Ad - Ad_scipy| = {ad_diff:.1e}, max |Bd - Bd_scipy| = {bd_diff:.1e}",
            case.name
        );
        assert!(
            ad_diff < MAX_ZOH_DIFFERENCE && rel_diff(&ad, &a) < MAX_ZOH_DIFFERENCE,
            "{}: Ad",
            case.name
        );
        assert!(
            bd_diff < MAX_ZOH_DIFFERENCE && rel_diff(&bd, &b) < MAX_ZOH_DIFFERENCE,
            "{}: Bd",
            case.name
        );
        // The DARE on our own discretization gives the same P.
        let own = solve_dare(&ad, &bd, &q, &r).expect("DARE on our ZOH");
        assert!(
            rel_diff(&own.p, &mat(&case.p)) < MAX_P_DIFFERENCE,
            "{}: P from our ZOH",
            case.name
        );
    }
    worst.report();
}

// ---------------------------------------------------------------------------
// Refusals.
// ---------------------------------------------------------------------------

fn eye(n: usize) -> DMatrix<f64> {
    DMatrix::identity(n, n)
}

#[test]
fn unstabilizable_pair_is_refused() {
    // Mode 1 (unstable in continuous time, outside the unit circle in
    // discrete time) is not reachable from the input.
    let a = DMatrix::from_row_slice(3, 3, &[1.5, 0.0, 0.0, 0.0, -0.5, 1.0, 0.0, 0.0, 0.2]);
    let b = DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 1.0]);
    for (kind, result) in [
        ("care", solve_care(&a, &b, &eye(3), &eye(1))),
        ("dare", solve_dare(&a, &b, &eye(3), &eye(1))),
    ] {
        match result {
            Err(e @ RiccatiError::NotStabilizable { eigenvalue, .. }) => {
                assert!(
                    (eigenvalue.re - 1.5).abs() < 1e-12 && eigenvalue.im == 0.0,
                    "{kind}: {eigenvalue}"
                );
                assert!(
                    e.to_string().contains("pair (A, B) is not stabilizable"),
                    "{kind}: {e}"
                );
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
    // The same with a singular Q (detectable: it sees the unstable state), so
    // that the Hautus tests run before solving.
    let q_singular = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    for result in [
        solve_care(&a, &b, &q_singular, &eye(1)),
        solve_dare(&a, &b, &q_singular, &eye(1)),
    ] {
        assert!(
            matches!(result, Err(RiccatiError::NotStabilizable { .. })),
            "{result:?}"
        );
    }
    // A stable but marginal uncontrollable mode (−1e−12) would give a
    // "strictly stable" closed loop: it is refused too.
    let a = DMatrix::from_row_slice(2, 2, &[-1e-12, 0.0, 0.0, -1.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    match solve_care(&a, &b, &eye(2), &eye(1)) {
        Err(RiccatiError::NotStabilizable { eigenvalue, .. }) => {
            assert!(eigenvalue.re.abs() < 1e-11)
        }
        other => panic!("{other:?}"),
    }
    // An undamped oscillator the input does not reach (marginal modes count).
    let a = DMatrix::from_row_slice(3, 3, &[0.0, 3.0, 0.0, -3.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
    let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
    assert!(matches!(
        solve_care(&a, &b, &eye(3), &eye(1)),
        Err(RiccatiError::NotStabilizable { .. })
    ));
}

#[test]
fn undetectable_pair_is_refused() {
    // Q sees only the stable state; the unstable one is invisible to the cost.
    let a = DMatrix::from_row_slice(2, 2, &[1.2, 0.0, 0.0, 0.3]);
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    for (kind, result) in [
        ("care", solve_care(&a, &b, &q, &eye(1))),
        ("dare", solve_dare(&a, &b, &q, &eye(1))),
    ] {
        match result {
            Err(e @ RiccatiError::NotDetectable { eigenvalue, .. }) => {
                assert!((eigenvalue.re - 1.2).abs() < 1e-12, "{kind}: {eigenvalue}");
                assert!(
                    e.to_string().contains("pair (A, Q^1/2) is not detectable"),
                    "{kind}: {e}"
                );
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
    // The double integrator weighted on velocity only: position undetectable.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        solve_care(&a, &b, &q, &eye(1)),
        Err(RiccatiError::NotDetectable { .. })
    ));
    // Weighted on position it is fine, and gives the textbook gain [1, √2].
    let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let sol = solve_care(&a, &b, &q, &eye(1)).expect("double integrator");
    assert!(
        (sol.k[(0, 0)] - 1.0).abs() < 1e-14 && (sol.k[(0, 1)] - 2f64.sqrt()).abs() < 1e-14,
        "{}",
        sol.k
    );
}

#[test]
fn bad_weights_are_refused() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 2.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 1.0, 0.5]);
    // Non-symmetric Q.
    let q_bad = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    for result in [
        solve_care(&a, &b, &q_bad, &eye(2)),
        solve_dare(&a, &b, &q_bad, &eye(2)),
    ] {
        match result {
            Err(
                e @ RiccatiError::NotSymmetric {
                    matrix: RiccatiMatrix::Q,
                    ..
                },
            ) => {
                assert!(
                    e.to_string().starts_with("matrix Q is not symmetric"),
                    "{e}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
    // Non-symmetric R.
    let r_bad = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
    assert!(matches!(
        solve_care(&a, &b, &eye(2), &r_bad),
        Err(RiccatiError::NotSymmetric {
            matrix: RiccatiMatrix::R,
            ..
        })
    ));
    // Indefinite R.
    let r_indef = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    for result in [
        solve_care(&a, &b, &eye(2), &r_indef),
        solve_dare(&a, &b, &eye(2), &r_indef),
    ] {
        match result {
            Err(
                e @ RiccatiError::NotPositiveDefinite {
                    matrix: RiccatiMatrix::R,
                    min_eigenvalue,
                    ..
                },
            ) => {
                assert!((min_eigenvalue + 1.0).abs() < 1e-12);
                assert!(
                    e.to_string()
                        .starts_with("matrix R is not positive definite"),
                    "{e}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
    // Singular R.
    let r_sing = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    assert!(matches!(
        solve_dare(&a, &b, &eye(2), &r_sing),
        Err(RiccatiError::NotPositiveDefinite { .. })
    ));
    // Indefinite Q.
    let q_indef = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1e-3]);
    match solve_care(&a, &b, &q_indef, &eye(2)) {
        Err(
            e @ RiccatiError::NotPositiveSemidefinite {
                matrix: RiccatiMatrix::Q,
                ..
            },
        ) => {
            assert!(
                e.to_string()
                    .starts_with("matrix Q is not positive semidefinite"),
                "{e}"
            );
        }
        other => panic!("{other:?}"),
    }
    // Non-finite entries.
    let mut a_nan = a.clone();
    a_nan[(1, 0)] = f64::NAN;
    assert!(matches!(
        solve_care(&a_nan, &b, &eye(2), &eye(2)),
        Err(RiccatiError::NonFinite {
            matrix: RiccatiMatrix::A,
            row: 1,
            col: 0
        })
    ));
}

#[test]
fn mismatched_dimensions_are_refused() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 2.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let cases: Vec<(RiccatiMatrix, Result<RiccatiSolution, RiccatiError>, &str)> = vec![
        (
            RiccatiMatrix::A,
            solve_care(&DMatrix::zeros(2, 3), &b, &eye(2), &eye(1)),
            "matrix A is 2x3, expected 2x2",
        ),
        (
            RiccatiMatrix::B,
            solve_care(&a, &DMatrix::zeros(3, 1), &eye(2), &eye(1)),
            "matrix B is 3x1, expected 2x1",
        ),
        (
            RiccatiMatrix::Q,
            solve_dare(&a, &b, &eye(3), &eye(1)),
            "matrix Q is 3x3, expected 2x2",
        ),
        (
            RiccatiMatrix::R,
            solve_dare(&a, &b, &eye(2), &eye(2)),
            "matrix R is 2x2, expected 1x1",
        ),
    ];
    for (which, result, message) in cases {
        match result {
            Err(e @ RiccatiError::DimensionMismatch { matrix, .. }) => {
                assert_eq!(matrix, which);
                assert_eq!(e.to_string(), message);
            }
            other => panic!("{which}: {other:?}"),
        }
    }
    assert!(matches!(
        solve_care(
            &DMatrix::zeros(0, 0),
            &DMatrix::zeros(0, 1),
            &eye(0),
            &eye(1)
        ),
        Err(RiccatiError::Empty {
            matrix: RiccatiMatrix::A,
            ..
        })
    ));
    assert!(matches!(
        solve_care(&a, &DMatrix::zeros(2, 0), &eye(2), &eye(0)),
        Err(RiccatiError::Empty {
            matrix: RiccatiMatrix::B,
            ..
        })
    ));
}

#[test]
fn scalar_equations_have_their_closed_forms() {
    // CARE: 2ap − p²b²/r + q = 0  →  p = r(a + √(a² + b²q/r))/b².
    let (a, b, q, r) = (0.7_f64, 1.3_f64, 2.0_f64, 0.4_f64);
    let p = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    let sol = solve_care(&m(a), &m(b), &m(q), &m(r)).expect("scalar CARE");
    assert!((sol.p[(0, 0)] - p).abs() < 1e-14 * p);
    assert!((sol.closed_loop_eigenvalues[0].re + (a * a + b * b * q / r).sqrt()).abs() < 1e-13);
    // DARE with b = r = q = 1: p² − a²p − 1 = 0 … for a = 2: p = (a² + √(a⁴ + 4))/2 … with
    // p = a²p/(1 + p) + 1  ⇔  p² − a² p − 1 = 0.
    let a = 2.0_f64;
    let p = (a * a + (a.powi(4) + 4.0).sqrt()) / 2.0;
    let sol = solve_dare(&m(a), &m(1.0), &m(1.0), &m(1.0)).expect("scalar DARE");
    assert!(
        (sol.p[(0, 0)] - p).abs() < 1e-14 * p,
        "{} vs {p}",
        sol.p[(0, 0)]
    );
}

#[test]
fn structured_plants_that_stall_plain_qr_are_solved() {
    // A cyclic shift of order 8 (eigenvalues: the 8th roots of unity) stalls
    // a Francis iteration without exceptional shifts.
    let n = 8;
    let a = DMatrix::from_fn(n, n, |i, j| if i == (j + 1) % n { 1.0 } else { 0.0 });
    let b = DMatrix::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    for kind in ["care", "dare"] {
        let sol = solve(kind, &a, &b, &eye(n), &eye(1)).unwrap_or_else(|e| panic!("{kind}: {e}"));
        let res = independent_residual(kind, &a, &b, &eye(n), &eye(1), &sol.p);
        assert!(res < MAX_TEST_RESIDUAL, "{kind}: {res:e}");
    }
}

#[test]
fn a_shift_that_hits_an_eigenvalue_falls_back_to_the_safe_one() {
    // Decoupled scalar CAREs a, q with b = r = 1 have the closed-loop poles
    // −√(a² + q): here 4/3 and 3, whose geometric mean 2 is the eigenvalue
    // a₂ = 2 of A, so A − γI is singular for the first Cayley shift.
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 2.0]);
    let q = DMatrix::from_row_slice(2, 2, &[16.0 / 9.0, 0.0, 0.0, 5.0]);
    let sol = solve_care(&a, &eye(2), &q, &eye(2)).expect("CARE with an unlucky shift");
    // p = a + √(a² + q) for each scalar equation.
    assert!((sol.p[(0, 0)] - 4.0 / 3.0).abs() < 1e-13, "{}", sol.p);
    assert!((sol.p[(1, 1)] - 5.0).abs() < 1e-13, "{}", sol.p);
    assert!(sol.p[(0, 1)].abs() < 1e-13);
}
