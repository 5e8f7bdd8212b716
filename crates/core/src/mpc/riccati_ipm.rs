//! bbr's solver of the planner's QP (`solver = "riccati"`): a primal-dual
//! interior-point method (infeasible start, Mehrotra predictor-corrector,
//! Nesterov–Todd scaling of the second-order cones; Vandenberghe, "The
//! CVXOPT linear and quadratic cone program solvers", 2010) whose Newton
//! steps are solved by a Riccati recursion over the horizon.
//!
//! # The QP in stage form
//!
//! Stage j = 0..N−1 holds u_j and x_{j+1} with its two slacks ε_{j+1}
//! (tilt, speed); the constraints of a stage touch only its own variables
//! (six wheel-torque half-spaces on u_j, ε ≥ 0, and the two cones
//! ‖(ψx, ψy)‖ ≤ ψ_max + ε, ‖(ẋ, ẏ)‖ ≤ v_max + ε' on x_{j+1}), and the
//! stages are coupled only by the dynamics x_{j+1} = A x_j + B u_j and, at
//! the end, the terminal set C x_N = 0 (ψ_N = 0, ψ̇_N = 0). The cones stay
//! second-order cones: the QP is the one clarabel solves, with no
//! polytopic approximation and so no conservatism.
//!
//! # The Newton step
//!
//! With the NT scaling W of each cone, the Newton system reduces to an
//! equality-constrained LQ problem in (Δx, Δu, Δε) with the stage Hessians
//! Q + GᵀW⁻²G (block diagonal per stage). The slacks appear in no dynamics
//! and are eliminated per stage (a 1×1 Schur complement each); what is left
//! is solved by the Riccati recursion: one backward pass of 8×8 matrices
//! per iteration (shared by predictor and corrector), and per right-hand
//! side a backward and a forward pass of vectors. The terminal equality is
//! carried by its multiplier ν: the cost-to-go's linear term is affine in ν
//! (its ν-part propagated backward as an 8×4 matrix, the state's sensitivity
//! to ν forward), and ν solves a 4×4 system at the end. Every step is
//! O(N); every buffer is a `Vec` of fixed-size nalgebra blocks allocated at
//! construction: a solve allocates nothing.
//!
//! # Warm start
//!
//! A solve may start from the previous solution shifted by the steps that
//! have passed (primal and dual; the tail extended with u = 0, which keeps
//! the terminal set), its cone pairs pushed back into the cones' interior
//! to a complementarity of [`WARM_GAP_SHARE`] of the last plan's cost per
//! pair. Relative to the cost, not fixed: with the bounds broken (a start
//! outside them) the cost is ~1e9 and the cones' multipliers sit at the
//! slacks' penalty, ~1e8, so a fixed complementarity of 1e-4 left their
//! slacks at 1e-12 and the steps blocked at the boundary (on the 1000 plans
//! of `tests/mpc_agreement.rs`, 245 warm starts did not converge in 12
//! iterations; now none in 30, the most 28). Without one (the first plan,
//! or after a failure) it starts from the CVXOPT initial point (the Newton
//! system with W = I, shifted into the cones).
//!
//! # Termination, and what is not right yet
//!
//! Solved when the primal residuals (dynamics, terminal set, cones) are
//! within `tolerance` of (1 + the data's size), the dual residuals within
//! [`DUAL_TOLERANCE_FACTOR`] × `tolerance` of the dual terms' size (per
//! block, as clarabel measures them) and the gap sᵀλ within
//! [`GAP_TOLERANCE_FACTOR`] × `tolerance` of (1 + the plan's cost). At the
//! iteration cap the status is [`IpmStatus::Capped`].
//!
//! The factors are there because the reduced Newton system loses the
//! multipliers of nearly active constraints: it forms W⁻² ~ λ/s, which
//! grows without bound as s → 0 (above all on ε ≥ 0, whose λ sits at the
//! 10⁸ penalty), so rounding in Δz reaches Δλ scaled by it, and the dual
//! residual, after falling to ~1e-13, climbs back once the gap is below
//! ~1e-7 of the cost. With the factors the solve stops before that. A step
//! of iterative refinement on the unreduced system did not recover it, and
//! on the 1000 plans it made the worst cost 7e-6 off clarabel's where
//! without it is 2e-7, at a tenth of the time: there is none. The worst
//! first input is 2.6e-3 off clarabel's at 1e-10, but that is not the
//! solver's error alone: the optimum is flat along the first input (its
//! weight r = 1 against a cost of 1e3 to 1e9), so a gap of δ leaves it
//! uncertain by √(2δ/r), and clarabel's own first input moves by 1.3e-4
//! between its tolerances 1e-10 and 1e-12 (see `tests/mpc_agreement.rs`).
//! Solving the unreduced (quasi-definite) system per stage instead would
//! avoid forming W⁻².

use super::ReferencePreview;
use super::cones::{self, NtScaling};
use super::qp::{InputVec, MpcQp, NU, NX, SPEED, StateVec, TERMINAL, TILT};
use nalgebra::{Matrix2, Matrix3, Matrix4, SMatrix, SVector, Vector2, Vector3, Vector4};

type Mat8 = SMatrix<f64, NX, NX>;
type Mat82 = SMatrix<f64, NX, NU>;
type Mat84 = SMatrix<f64, NX, 4>;
type Mat28 = SMatrix<f64, NU, NX>;
type Mat24 = SMatrix<f64, NU, 4>;
type Vec6 = SVector<f64, 6>;

/// The complementarity a warm start's cone pairs are pushed back to, as a
/// share of the last plan's cost spread over the pairs' degree (10 a stage).
const WARM_GAP_SHARE: f64 = 0.3;
/// The iterations a warm start is given before the solve starts again cold
/// (on the 1000 plans every warm start converges within 28).
const WARM_PATIENCE: u32 = 30;
/// The dual residual's tolerance relative to the primal's (see the module
/// documentation: the reduced system's multipliers stall).
const DUAL_TOLERANCE_FACTOR: f64 = 1e4;
/// The gap's tolerance relative to the primal's: below ~10⁻⁷ of the cost
/// the stalling multipliers (above) make further steps worthless.
const GAP_TOLERANCE_FACTOR: f64 = 1e2;
/// The share of a slack's penalty its cone's multiplier starts with (the
/// rest: its ε ≥ 0's), between a bound met (all on ε ≥ 0) and broken (all
/// on the cone).
const COLD_SHARE: f64 = 0.5;
/// The slacks' Hessian that holds them still (the cold start's first step).
const FROZEN: f64 = 1e300;
/// A cone's point is kept this far inside, relative to its size.
const CONE_MARGIN: f64 = 1e-13;
/// The fraction of the step to the cones' boundary taken.
const STEP_FRACTION: f64 = 0.99;
/// The cones' state-vector indices, tilt then speed.
const PAIRS: [[usize; 2]; 2] = [TILT, SPEED];

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum IpmStatus {
    /// Converged to the tolerance.
    Solved,
    /// Stopped at the iteration cap before converging.
    Capped,
    /// A numerical failure (a singular step, non-finite values).
    Failed(&'static str),
}

/// The iterate: primal, dual and the cones' slacks. Stage j holds u_j and
/// x_{j+1} (with its slacks and cones); `x[j]` is x_{j+1}.
#[derive(Debug, Clone)]
struct Iterate {
    x: Vec<StateVec>,
    u: Vec<InputVec>,
    /// The slacks (tilt, speed) of x_{j+1}.
    e: Vec<Vector2<f64>>,
    /// The dynamics' multipliers (row j: x_{j+1} − A x_j − B u_j).
    y: Vec<StateVec>,
    /// The terminal set's multiplier.
    yt: Vector4<f64>,
    /// Wheel-torque half-spaces: slack and multiplier.
    s_tq: Vec<Vec6>,
    l_tq: Vec<Vec6>,
    /// ε ≥ 0: slack and multiplier.
    s_e: Vec<Vector2<f64>>,
    l_e: Vec<Vector2<f64>>,
    /// The tilt and speed cones: slack and multiplier.
    s_soc: Vec<[Vector3<f64>; 2]>,
    l_soc: Vec<[Vector3<f64>; 2]>,
}

impl Iterate {
    fn new(n: usize) -> Self {
        Self {
            x: vec![StateVec::zeros(); n],
            u: vec![InputVec::zeros(); n],
            e: vec![Vector2::zeros(); n],
            y: vec![StateVec::zeros(); n],
            yt: Vector4::zeros(),
            s_tq: vec![Vec6::zeros(); n],
            l_tq: vec![Vec6::zeros(); n],
            s_e: vec![Vector2::zeros(); n],
            l_e: vec![Vector2::zeros(); n],
            s_soc: vec![[Vector3::zeros(); 2]; n],
            l_soc: vec![[Vector3::zeros(); 2]; n],
        }
    }
}

/// Residuals, or a direction's parts in the same layout (x, u, e; the
/// dynamics' and terminal rows; the cones').
#[derive(Debug, Clone)]
struct Blocks {
    x: Vec<StateVec>,
    u: Vec<InputVec>,
    e: Vec<Vector2<f64>>,
    dyn_: Vec<StateVec>,
    term: Vector4<f64>,
    tq: Vec<Vec6>,
    se: Vec<Vector2<f64>>,
    soc: Vec<[Vector3<f64>; 2]>,
}

impl Blocks {
    fn new(n: usize) -> Self {
        Self {
            x: vec![StateVec::zeros(); n],
            u: vec![InputVec::zeros(); n],
            e: vec![Vector2::zeros(); n],
            dyn_: vec![StateVec::zeros(); n],
            term: Vector4::zeros(),
            tq: vec![Vec6::zeros(); n],
            se: vec![Vector2::zeros(); n],
            soc: vec![[Vector3::zeros(); 2]; n],
        }
    }
}

/// A Newton direction.
#[derive(Debug, Clone)]
struct Direction {
    x: Vec<StateVec>,
    u: Vec<InputVec>,
    e: Vec<Vector2<f64>>,
    y: Vec<StateVec>,
    yt: Vector4<f64>,
    s_tq: Vec<Vec6>,
    l_tq: Vec<Vec6>,
    s_e: Vec<Vector2<f64>>,
    l_e: Vec<Vector2<f64>>,
    s_soc: Vec<[Vector3<f64>; 2]>,
    l_soc: Vec<[Vector3<f64>; 2]>,
}

impl Direction {
    fn new(n: usize) -> Self {
        let it = Iterate::new(n);
        Self {
            x: it.x,
            u: it.u,
            e: it.e,
            y: it.y,
            yt: it.yt,
            s_tq: it.s_tq,
            l_tq: it.l_tq,
            s_e: it.s_e,
            l_e: it.l_e,
            s_soc: it.s_soc,
            l_soc: it.l_soc,
        }
    }
}

/// The Riccati factorisation of one iteration's Newton system (it depends
/// on the scalings only, so predictor and corrector share it).
#[derive(Debug, Clone)]
struct Factor {
    /// The stage Hessian of x_{j+1} after the slacks' elimination.
    h_x: Vec<Mat8>,
    /// The input Hessian R + G_uᵀ W⁻² G_u.
    h_u: Vec<Matrix2<f64>>,
    /// The slacks' own Hessian (diagonal) and their coupling with the
    /// cone's two state entries.
    h_ee: Vec<Vector2<f64>>,
    h_xe: Vec<[Vector2<f64>; 2]>,
    /// The cost-to-go's Hessian at x_{j+1}.
    p: Vec<Mat8>,
    /// P_{j+1} B.
    pb: Vec<Mat82>,
    /// (R_j + Bᵀ P B)⁻¹.
    quu_inv: Vec<Matrix2<f64>>,
    /// The feedback u_j = K_j x_j + ….
    k: Vec<Mat28>,
    /// The cost-to-go's linear term's ν-part at x_{j+1}.
    pi: Vec<Mat84>,
    /// The input's ν-part.
    k_nu: Vec<Mat24>,
    /// (C Ξ_N)⁻¹, Ξ_N the terminal state's sensitivity to ν.
    s_inv: Matrix4<f64>,
}

/// Per right-hand side of the Newton system: the reduced gradients, the
/// dynamics' right-hand side, the cost-to-go's linear term and the
/// feed-forward.
#[derive(Debug, Clone)]
struct Sweep {
    g_x: Vec<StateVec>,
    g_u: Vec<InputVec>,
    g_e: Vec<Vector2<f64>>,
    p: Vec<StateVec>,
    kff: Vec<InputVec>,
}

/// The cones' NT scalings of the current iterate.
#[derive(Debug, Clone)]
struct Scalings {
    /// Wheel torques: W⁻² = diag(λ/s) (W itself is never needed).
    winv2_tq: Vec<Vec6>,
    /// ε ≥ 0: W⁻² = diag(λ/s).
    winv2_e: Vec<Vector2<f64>>,
    /// The cones.
    w_soc: Vec<[NtScaling; 2]>,
    /// Their W⁻².
    winv2_soc: Vec<[Matrix3<f64>; 2]>,
    /// The corrector's second-order term (W⁻¹Δs_a) ∘ (WΔλ_a) per cone.
    corr_tq: Vec<Vec6>,
    corr_e: Vec<Vector2<f64>>,
    corr_soc: Vec<[Vector3<f64>; 2]>,
}

/// A's non-zero entries (the planes' states do not mix: half of A is
/// zero), for the products of the Riccati recursion.
#[derive(Debug, Clone)]
struct SparseA {
    entries: [(usize, usize, f64); NX * NX],
    len: usize,
}

impl SparseA {
    fn new(a: &Mat8) -> Self {
        let mut entries = [(0, 0, 0.0); NX * NX];
        let mut len = 0;
        for i in 0..NX {
            for j in 0..NX {
                if a[(i, j)] != 0.0 {
                    entries[len] = (i, j, a[(i, j)]);
                    len += 1;
                }
            }
        }
        Self { entries, len }
    }

    /// A m.
    fn mul<const C: usize>(&self, m: &SMatrix<f64, NX, C>) -> SMatrix<f64, NX, C> {
        let mut out = SMatrix::<f64, NX, C>::zeros();
        for &(i, j, v) in &self.entries[..self.len] {
            for c in 0..C {
                out[(i, c)] += v * m[(j, c)];
            }
        }
        out
    }

    /// Aᵀ m.
    fn tr_mul<const C: usize>(&self, m: &SMatrix<f64, NX, C>) -> SMatrix<f64, NX, C> {
        let mut out = SMatrix::<f64, NX, C>::zeros();
        for &(i, j, v) in &self.entries[..self.len] {
            for c in 0..C {
                out[(j, c)] += v * m[(i, c)];
            }
        }
        out
    }

    /// m A.
    fn left<const R: usize>(&self, m: &SMatrix<f64, R, NX>) -> SMatrix<f64, R, NX> {
        let mut out = SMatrix::<f64, R, NX>::zeros();
        for &(i, j, v) in &self.entries[..self.len] {
            for r in 0..R {
                out[(r, j)] += m[(r, i)] * v;
            }
        }
        out
    }
}

/// A solve under way: what [`RiccatiIpm::resume`] carries from one call to
/// the next.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Progress {
    iterations: u32,
    /// Whether the iterate still descends from a warm start.
    warm: bool,
}

/// The solver for one QP, with every buffer allocated.
#[derive(Debug, Clone)]
pub(crate) struct RiccatiIpm {
    qp: MpcQp,
    /// A's non-zero entries.
    a_sparse: SparseA,
    /// The torque half-spaces G_u u ≤ h: rows ±(wheel i).
    g_u: SMatrix<f64, 6, NU>,
    max_iterations: u32,
    tolerance: f64,
    /// The estimate x₀ of the solve.
    x0: StateVec,
    /// The linear cost of x_{j+1}, and the cost's constant ½ Σ rᵀ W r.
    q_x: Vec<StateVec>,
    cost_constant: f64,
    it: Iterate,
    /// Whether `it` holds a solution to warm start from.
    has_solution: bool,
    /// The cost of the last iterate (the warm start's complementarity is
    /// relative to it).
    last_cost: f64,
    /// The solve under way, if any: its iterations so far and the best
    /// iterate's merit (see [`Self::resume`]).
    progress: Option<Progress>,
    /// The cold start's least-squares step holds the slacks at zero.
    freeze_slacks: bool,
    res: Blocks,
    /// The right-hand side's cone parts t = W⁻² r_s + W⁻¹ (v \ d_s).
    t: Blocks,
    sc: Scalings,
    fac: Factor,
    sweep: Sweep,
    dir: Direction,
}

/// The point h − G z of stage j's cone c (tilt, speed) that its slack
/// must equal: (bound + ε, the two state entries), x = x_{j+1}.
fn cone_point(qp: &MpcQp, j: usize, c: usize, x: &StateVec, e: &Vector2<f64>) -> Vector3<f64> {
    let bound = if c == 0 {
        qp.tilt_limit_rad
    } else {
        qp.speed_bound_m_s(j + 1)
    };
    let [a, b] = PAIRS[c];
    Vector3::new(bound + e[c], x[a], x[b])
}

/// The step keeps a cone's point inside in exact arithmetic; near the
/// boundary rounding can land it on or past it, where it has no scaling.
/// It is moved back by [`CONE_MARGIN`] of its size along e.
fn keep_inside(v: &mut Vector3<f64>) {
    let r = cones::radius(v);
    let min = r + CONE_MARGIN * v[0].abs().max(r);
    if v[0] < min {
        v[0] = min.max(f64::MIN_POSITIVE);
    }
}

/// The least of `alpha` and the largest step along `d` that keeps `x`
/// nonnegative. An entry is divided only if it would stop the step short of
/// `alpha` (the divisions were most of a step's search).
fn nonneg_step<const D: usize>(x: &SVector<f64, D>, d: &SVector<f64, D>, alpha: f64) -> f64 {
    let mut a = alpha;
    for i in 0..D {
        if d[i] < 0.0 && x[i] + a * d[i] < 0.0 {
            a = -x[i] / d[i];
        }
    }
    a
}

impl RiccatiIpm {
    /// The solver for `qp`.
    pub fn new(qp: MpcQp, max_iterations: u32, tolerance: f64) -> Self {
        let n = qp.n;
        let m = &qp.wheel_from_planar;
        let g_u = SMatrix::<f64, 6, NU>::from_fn(|r, c| {
            let sign = if r % 2 == 0 { 1.0 } else { -1.0 };
            sign * m[(r / 2, c)]
        });
        let it = Iterate::new(n);
        Self {
            a_sparse: SparseA::new(&qp.a_d),
            g_u,
            max_iterations,
            tolerance,
            x0: StateVec::zeros(),
            q_x: vec![StateVec::zeros(); n],
            cost_constant: 0.0,
            it,
            has_solution: false,
            last_cost: 0.0,
            progress: None,
            freeze_slacks: false,
            res: Blocks::new(n),
            t: Blocks::new(n),
            sc: Scalings {
                winv2_tq: vec![Vec6::zeros(); n],
                winv2_e: vec![Vector2::zeros(); n],
                w_soc: vec![[NtScaling::default(); 2]; n],
                winv2_soc: vec![[Matrix3::zeros(); 2]; n],
                corr_tq: vec![Vec6::zeros(); n],
                corr_e: vec![Vector2::zeros(); n],
                corr_soc: vec![[Vector3::zeros(); 2]; n],
            },
            fac: Factor {
                h_x: vec![Mat8::zeros(); n],
                h_u: vec![Matrix2::zeros(); n],
                h_ee: vec![Vector2::zeros(); n],
                h_xe: vec![[Vector2::zeros(); 2]; n],
                p: vec![Mat8::zeros(); n],
                pb: vec![Mat82::zeros(); n],
                quu_inv: vec![Matrix2::zeros(); n],
                k: vec![Mat28::zeros(); n],
                pi: vec![Mat84::zeros(); n],
                k_nu: vec![Mat24::zeros(); n],
                s_inv: Matrix4::zeros(),
            },
            sweep: Sweep {
                g_x: vec![StateVec::zeros(); n],
                g_u: vec![InputVec::zeros(); n],
                g_e: vec![Vector2::zeros(); n],
                p: vec![StateVec::zeros(); n],
                kff: vec![InputVec::zeros(); n],
            },
            dir: Direction::new(n),
            qp,
        }
    }

    /// The QP.
    pub fn qp(&self) -> &MpcQp {
        &self.qp
    }

    /// The planned states x₁..x_N of the last solve.
    pub fn states(&self) -> &[StateVec] {
        &self.it.x
    }

    /// The planned inputs u₀..u_{N−1} of the last solve.
    pub fn inputs(&self) -> &[InputVec] {
        &self.it.u
    }

    /// Forgets the last solution: the next solve starts cold.
    pub fn reset(&mut self) {
        self.has_solution = false;
        self.progress = None;
    }

    /// Starts a solve from `x0` along `preview` (checked by the caller:
    /// finite, at least N samples), warm started from the last solution
    /// shifted by `shift` steps if there is one and `shift` is below N
    /// (else cold), without iterating: the iterations follow in
    /// [`Self::resume`], as many per call as the caller's budget allows
    /// (the loop's planner spreads a plan over ticks this way).
    pub fn start(
        &mut self,
        x0: &StateVec,
        preview: &ReferencePreview,
        shift: Option<usize>,
    ) -> Result<(), &'static str> {
        let n = self.qp.n;
        self.x0 = *x0;
        self.cost_constant = 0.0;
        for k in 1..=n {
            self.q_x[k - 1] = self.qp.state_linear_cost(preview, k);
            let r = StateVec::from(MpcQp::reference(preview, k));
            // ½ rᵀ W r = −½ qᵀ r.
            self.cost_constant -= 0.5 * self.q_x[k - 1].dot(&r);
        }
        let warm = match shift {
            Some(s) if self.has_solution && s < n => {
                self.warm_start(s);
                true
            }
            _ => {
                if let Err(e) = self.cold_start() {
                    self.has_solution = false;
                    self.progress = None;
                    return Err(e);
                }
                false
            }
        };
        self.progress = Some(Progress {
            iterations: 0,
            warm,
        });
        Ok(())
    }

    /// Goes on with the solve under way for at most `budget` iterations:
    /// its status and the iterations it took in all once it has ended,
    /// `None` while it goes on (and, with no solve under way,
    /// `Failed`).
    pub fn resume(&mut self, budget: u32) -> Option<(IpmStatus, u32)> {
        let Some(progress) = self.progress else {
            return Some((IpmStatus::Failed("no solve under way"), 0));
        };
        let done = self.iterate(progress, budget);
        if let Some((status, _)) = done {
            self.has_solution = status == IpmStatus::Solved;
            self.progress = None;
        }
        done
    }

    /// Runs at most `budget` iterations from the current iterate: the end
    /// of the solve, or `None` (and the progress kept) when the budget ran
    /// out first.
    fn iterate(&mut self, progress: Progress, budget: u32) -> Option<(IpmStatus, u32)> {
        let n = self.qp.n;
        let degree = (10 * n) as f64;
        let Progress {
            mut iterations,
            mut warm,
        } = progress;
        let mut taken = 0u32;
        loop {
            let (pres, dres, gap, cost) = self.residuals();
            if !(pres.is_finite() && dres.is_finite() && gap.is_finite()) {
                break Some((IpmStatus::Failed("non-finite iterate"), iterations));
            }
            self.last_cost = cost;
            let tol = self.tolerance;
            let merit = (pres / tol)
                .max(dres / (DUAL_TOLERANCE_FACTOR * tol))
                .max(gap / (GAP_TOLERANCE_FACTOR * tol * (1.0 + cost.abs())));
            if merit <= 1.0 {
                break Some((IpmStatus::Solved, iterations));
            }
            if iterations >= self.max_iterations {
                break Some((IpmStatus::Capped, iterations));
            }
            if taken >= budget {
                // The budget is spent: the next call goes on from here (it
                // computes this iterate's residuals again, to the same
                // bits, so a solve spread over calls equals one made at
                // once).
                self.progress = Some(Progress { iterations, warm });
                break None;
            }
            taken += 1;
            if warm && iterations == WARM_PATIENCE {
                // A warm start that has not converged by now is a poor one
                // (the estimate moved the problem far from the last plan):
                // the solve starts again cold, and its iterations count on,
                // within the cap.
                warm = false;
                if let Err(e) = self.cold_start() {
                    break Some((IpmStatus::Failed(e), iterations));
                }
                continue;
            }
            let mu = gap / degree;
            if let Err(e) = self.scale() {
                break Some((IpmStatus::Failed(e), iterations));
            }
            if let Err(e) = self.factor() {
                break Some((IpmStatus::Failed(e), iterations));
            }
            iterations += 1;
            // Predictor (affine scaling): d_s = −v∘v.
            self.rhs_affine();
            self.newton();
            let alpha_aff = self.max_step().min(1.0);
            let sigma = self.sigma(alpha_aff, mu);
            // Corrector: d_s = −v∘v − (W⁻¹Δs_a)∘(WΔλ_a) + σμe.
            self.corrector_terms();
            self.rhs_combined(sigma * mu);
            self.newton();
            let alpha = (STEP_FRACTION * self.max_step()).min(1.0);
            if alpha.is_nan() || alpha <= 1e-12 {
                break Some((IpmStatus::Failed("no step"), iterations));
            }
            self.step(alpha);
        }
    }

    /// The residuals of the current iterate into `res`; returns the primal
    /// and dual residuals (relative), the gap sᵀλ and the plan's cost.
    fn residuals(&mut self) -> (f64, f64, f64, f64) {
        let qp = &self.qp;
        let n = qp.n;
        let it = &self.it;
        let r = &mut self.res;
        let (a, b) = (&qp.a_d, &qp.b_d);
        let at = a.transpose();
        let bt = b.transpose();
        let mut pres = 0.0f64;
        let mut dres_x = 0.0f64;
        let mut dres_e = 0.0f64;
        let mut qmax = 0.0f64;
        // The dual terms' sizes (the residuals are relative to them, as
        // clarabel's are).
        let mut dual_x = 0.0f64;
        let mut dual_e = 0.0f64;
        let mut bmax = qp
            .torque_limit_nm
            .max(qp.speed_limit_m_s)
            .max(qp.tilt_limit_rad);
        let mut gap = 0.0;
        let mut pcost = 0.0;
        for j in 0..n {
            let xprev = if j == 0 { self.x0 } else { it.x[j - 1] };
            let ax = a * xprev;
            if j == 0 {
                bmax = bmax.max(ax.amax());
            }
            r.dyn_[j] = it.x[j] - ax - b * it.u[j];
            pres = pres.max(r.dyn_[j].amax());
            // Dual, x_{j+1}.
            let hx = if j + 1 < n {
                StateVec::from_fn(|i, _| qp.q_diag[i] * it.x[j][i])
            } else {
                qp.p_terminal * it.x[j]
            };
            pcost += 0.5 * it.x[j].dot(&hx) + self.q_x[j].dot(&it.x[j]);
            qmax = qmax.max(self.q_x[j].amax());
            dual_x = dual_x
                .max(hx.amax())
                .max(it.y[j].amax())
                .max(it.l_tq[j].amax())
                .max(it.l_soc[j][0].amax())
                .max(it.l_soc[j][1].amax());
            dual_e = dual_e.max(it.l_e[j].amax());
            let mut gx = hx + self.q_x[j] + it.y[j];
            if j + 1 < n {
                gx -= at * it.y[j + 1];
            } else {
                for (o, &i) in TERMINAL.iter().enumerate() {
                    gx[i] += it.yt[o];
                }
            }
            for (c, pair) in PAIRS.iter().enumerate() {
                gx[pair[0]] -= it.l_soc[j][c][1];
                gx[pair[1]] -= it.l_soc[j][c][2];
            }
            r.x[j] = gx;
            dres_x = dres_x.max(gx.amax());
            // Dual, u_j.
            r.u[j] = qp.r * it.u[j] - bt * it.y[j] + self.g_u.transpose() * it.l_tq[j];
            dres_x = dres_x.max(r.u[j].amax());
            pcost += 0.5 * qp.r * it.u[j].norm_squared();
            // Dual, the slacks.
            for c in 0..2 {
                let ec = it.e[j][c];
                pcost += 0.5 * qp.slack_quadratic[c] * ec * ec + qp.slack_linear[c] * ec;
                r.e[j][c] = qp.slack_quadratic[c] * ec + qp.slack_linear[c]
                    - it.l_soc[j][c][0]
                    - it.l_e[j][c];
            }
            dres_e = dres_e.max(r.e[j].amax());
            // Cones.
            r.tq[j] = self.g_u * it.u[j] + it.s_tq[j] - Vec6::repeat(qp.torque_limit_nm);
            pres = pres.max(r.tq[j].amax());
            r.se[j] = it.s_e[j] - it.e[j];
            pres = pres.max(r.se[j].amax());
            for c in 0..2 {
                let h = cone_point(qp, j, c, &it.x[j], &it.e[j]);
                r.soc[j][c] = it.s_soc[j][c] - h;
                pres = pres.max(r.soc[j][c].amax());
                gap += it.s_soc[j][c].dot(&it.l_soc[j][c]);
            }
            gap += it.s_tq[j].dot(&it.l_tq[j]) + it.s_e[j].dot(&it.l_e[j]);
        }
        let xn = &it.x[n - 1];
        r.term = Vector4::from_fn(|o, _| xn[TERMINAL[o]]);
        pres = pres.max(r.term.amax());
        let slack_lin = qp.slack_linear[0].max(qp.slack_linear[1]);
        let dres =
            (dres_x / qmax.max(dual_x).max(1.0)).max(dres_e / slack_lin.max(dual_e).max(1.0));
        (pres / (1.0 + bmax), dres, gap, pcost + self.cost_constant)
    }

    /// The NT scalings of the current iterate.
    fn scale(&mut self) -> Result<(), &'static str> {
        let it = &self.it;
        let sc = &mut self.sc;
        for j in 0..self.qp.n {
            sc.winv2_tq[j] = it.l_tq[j].component_div(&it.s_tq[j]);
            sc.winv2_e[j] = it.l_e[j].component_div(&it.s_e[j]);
            for c in 0..2 {
                let w = NtScaling::new(&it.s_soc[j][c], &it.l_soc[j][c])
                    .ok_or("a cone's iterate left the cone")?;
                sc.w_soc[j][c] = w;
                sc.winv2_soc[j][c] = w.inverse_squared();
            }
        }
        Ok(())
    }

    /// Identity scalings (the cold start's least-squares step).
    fn scale_identity(&mut self) {
        let sc = &mut self.sc;
        for j in 0..self.qp.n {
            sc.winv2_tq[j] = Vec6::repeat(1.0);
            sc.winv2_e[j] = Vector2::repeat(1.0);
            for c in 0..2 {
                sc.w_soc[j][c] = NtScaling::default();
                sc.winv2_soc[j][c] = Matrix3::identity();
            }
        }
    }

    /// The Riccati factorisation of the Newton system for the scalings.
    fn factor(&mut self) -> Result<(), &'static str> {
        let qp = &self.qp;
        let n = qp.n;
        let b = &qp.b_d;
        let bt = b.transpose();
        let f = &mut self.fac;
        let sc = &self.sc;
        // Stage Hessians, the slacks eliminated.
        for j in 0..n {
            let mut h = if j + 1 < n {
                Mat8::from_diagonal(&StateVec::from(qp.q_diag))
            } else {
                qp.p_terminal
            };
            for (c, pair) in PAIRS.iter().enumerate() {
                let m = &sc.winv2_soc[j][c];

                let hee = if self.freeze_slacks {
                    FROZEN
                } else {
                    qp.slack_quadratic[c] + m[(0, 0)] + sc.winv2_e[j][c]
                };
                let hxe = Vector2::new(m[(1, 0)], m[(2, 0)]);
                f.h_ee[j][c] = hee;
                f.h_xe[j][c] = hxe;
                for (p, &i) in pair.iter().enumerate() {
                    for (q, &k) in pair.iter().enumerate() {
                        h[(i, k)] += m[(1 + p, 1 + q)] - hxe[p] * hxe[q] / hee;
                    }
                }
            }
            f.h_x[j] = h;
            let d = &sc.winv2_tq[j];
            let mut hu = Matrix2::from_diagonal_element(qp.r);
            for r in 0..6 {
                let g = self.g_u.row(r);
                hu += d[r] * g.transpose() * g;
            }
            f.h_u[j] = hu;
        }
        // Backward: the cost-to-go at x_{j+1} and the gains of u_j.
        f.p[n - 1] = f.h_x[n - 1];
        f.pi[n - 1] = Mat84::from_fn(|i, o| if TERMINAL[o] == i { 1.0 } else { 0.0 });
        let sa = &self.a_sparse;
        for j in (0..n).rev() {
            let p = f.p[j];
            let pb = p * b;
            let quu = f.h_u[j] + bt * pb;
            let quu_inv = quu.try_inverse().ok_or("a singular input Hessian")?;
            // Bᵀ P A.
            let qux = sa.left(&pb.transpose());
            let k = -(quu_inv * qux);
            let bt_pi = bt * f.pi[j];
            f.pb[j] = pb;
            f.quu_inv[j] = quu_inv;
            f.k[j] = k;
            f.k_nu[j] = -(quu_inv * bt_pi);
            if j > 0 {
                // Aᵀ P (A + B K) = Aᵀ (P A + (P B) K), A's zeros skipped
                // (the half of A that mixes the planes), and (A + B K)ᵀ Π
                // = Aᵀ Π + Kᵀ (Bᵀ Π).
                let p_acl = sa.left(&p) + pb * k;
                let pn = f.h_x[j - 1] + sa.tr_mul(&p_acl);
                f.p[j - 1] = 0.5 * (pn + pn.transpose());
                f.pi[j - 1] = sa.tr_mul(&f.pi[j]) + k.transpose() * bt_pi;
            }
        }
        // Forward: the terminal state's sensitivity to ν.
        let mut xi = Mat84::zeros();
        for j in 0..n {
            xi = sa.mul(&xi) + b * (f.k[j] * xi + f.k_nu[j]);
        }
        let s = Matrix4::from_fn(|o, c| xi[(TERMINAL[o], c)]);
        f.s_inv = s
            .try_inverse()
            .ok_or("the terminal set is not reachable in the horizon")?;
        Ok(())
    }

    /// t for the predictor: W⁻² r_s − λ.
    fn rhs_affine(&mut self) {
        let (it, r, sc, t) = (&self.it, &self.res, &self.sc, &mut self.t);
        for j in 0..self.qp.n {
            t.tq[j] = r.tq[j].component_mul(&sc.winv2_tq[j]) - it.l_tq[j];
            t.se[j] = r.se[j].component_mul(&sc.winv2_e[j]) - it.l_e[j];
            for c in 0..2 {
                t.soc[j][c] = sc.winv2_soc[j][c] * r.soc[j][c] - it.l_soc[j][c];
            }
        }
    }

    /// (W⁻¹Δs_a) ∘ (WΔλ_a) of the predictor's direction.
    fn corrector_terms(&mut self) {
        let (d, sc) = (&self.dir, &mut self.sc);
        for j in 0..self.qp.n {
            // Nonnegative: (Δs/w)(wΔλ) = Δs Δλ.
            sc.corr_tq[j] = d.s_tq[j].component_mul(&d.l_tq[j]);
            sc.corr_e[j] = d.s_e[j].component_mul(&d.l_e[j]);
            for c in 0..2 {
                let w = &sc.w_soc[j][c];
                sc.corr_soc[j][c] =
                    cones::jordan(&w.apply_inverse(&d.s_soc[j][c]), &w.apply(&d.l_soc[j][c]));
            }
        }
    }

    /// t for the corrector: W⁻² r_s − λ + W⁻¹ (v \ (σμe − corr)).
    fn rhs_combined(&mut self, sigma_mu: f64) {
        let (it, r, sc, t) = (&self.it, &self.res, &self.sc, &mut self.t);
        for j in 0..self.qp.n {
            for i in 0..6 {
                let (d, l, s) = (sc.winv2_tq[j][i], it.l_tq[j][i], it.s_tq[j][i]);
                t.tq[j][i] = r.tq[j][i] * d - l + (sigma_mu - sc.corr_tq[j][i]) / s;
            }
            for i in 0..2 {
                let (d, l, s) = (sc.winv2_e[j][i], it.l_e[j][i], it.s_e[j][i]);
                t.se[j][i] = r.se[j][i] * d - l + (sigma_mu - sc.corr_e[j][i]) / s;
            }
            for c in 0..2 {
                let w = &sc.w_soc[j][c];
                let v = w.apply(&it.l_soc[j][c]);
                let d = cones::identity() * sigma_mu - sc.corr_soc[j][c];
                let vd = cones::jordan_solve(&v, &d);
                t.soc[j][c] =
                    sc.winv2_soc[j][c] * r.soc[j][c] - it.l_soc[j][c] + w.apply_inverse(&vd);
            }
        }
    }

    /// The Newton direction for the right-hand side in `res` (dual and
    /// primal residuals) and `t` (the cones'), into `dir`.
    fn newton(&mut self) {
        solve_kkt(
            &self.qp,
            &self.g_u,
            &self.fac,
            &self.sc,
            &mut self.sweep,
            &self.res,
            &self.t,
            &mut self.dir,
        );
    }
}

/// The Newton direction for the dual and primal residuals `r` and the
/// cones' right-hand side `t` (t = W⁻² r_s + W⁻¹ c), into `d`.
#[allow(clippy::too_many_arguments)]
fn solve_kkt(
    qp: &MpcQp,
    g_u: &SMatrix<f64, 6, NU>,
    f: &Factor,
    sc: &Scalings,
    sw: &mut Sweep,
    r: &Blocks,
    t: &Blocks,
    d: &mut Direction,
) {
    {
        let n = qp.n;
        let (a, b) = (&qp.a_d, &qp.b_d);
        let at = a.transpose();
        let bt = b.transpose();
        // Reduced gradients g = r_z + Gᵀ t, the slacks eliminated.
        for j in 0..n {
            let mut gx = r.x[j];
            let mut ge = r.e[j];
            for (c, pair) in PAIRS.iter().enumerate() {
                let tc = &t.soc[j][c];
                ge[c] -= tc[0] + t.se[j][c];
                gx[pair[0]] -= tc[1];
                gx[pair[1]] -= tc[2];
                let hxe = f.h_xe[j][c];
                let ratio = ge[c] / f.h_ee[j][c];
                gx[pair[0]] -= hxe[0] * ratio;
                gx[pair[1]] -= hxe[1] * ratio;
            }
            sw.g_x[j] = gx;
            sw.g_e[j] = ge;
            sw.g_u[j] = r.u[j] + g_u.transpose() * t.tq[j];
        }
        // Backward: Δx_{j+1} = A Δx_j + B Δu_j + c_j, c_j = −r_dyn.
        sw.p[n - 1] = sw.g_x[n - 1];
        for j in (0..n).rev() {
            let w = f.p[j] * (-r.dyn_[j]) + sw.p[j];
            let kff = -(f.quu_inv[j] * (sw.g_u[j] + bt * w));
            sw.kff[j] = kff;
            if j > 0 {
                sw.p[j - 1] = sw.g_x[j - 1] + at * (w + f.pb[j] * kff);
            }
        }
        // Forward with ν = 0, for ν.
        let mut x = StateVec::zeros();
        for j in 0..n {
            let u = f.k[j] * x + sw.kff[j];
            x = a * x + b * u - r.dyn_[j];
        }
        let cx = Vector4::from_fn(|o, _| x[TERMINAL[o]]);
        let nu = f.s_inv * (-r.term - cx);
        // Forward with ν.
        let mut x = StateVec::zeros();
        for j in 0..n {
            let u = f.k[j] * x + sw.kff[j] + f.k_nu[j] * nu;
            x = a * x + b * u - r.dyn_[j];
            d.u[j] = u;
            d.x[j] = x;
            d.y[j] = -(f.p[j] * x + sw.p[j] + f.pi[j] * nu);
        }
        d.yt = nu;
        // The slacks, and the cones' Δs = −r_s − GΔz, Δλ = W⁻² GΔz + t.
        for j in 0..n {
            let dx = &d.x[j];
            for (c, pair) in PAIRS.iter().enumerate() {
                let hxe = f.h_xe[j][c];
                d.e[j][c] =
                    -(sw.g_e[j][c] + hxe[0] * dx[pair[0]] + hxe[1] * dx[pair[1]]) / f.h_ee[j][c];
                let gdz = -Vector3::new(d.e[j][c], dx[pair[0]], dx[pair[1]]);
                d.s_soc[j][c] = -r.soc[j][c] - gdz;
                d.l_soc[j][c] = sc.winv2_soc[j][c] * gdz + t.soc[j][c];
            }
            let gdz = g_u * d.u[j];
            d.s_tq[j] = -r.tq[j] - gdz;
            d.l_tq[j] = gdz.component_mul(&sc.winv2_tq[j]) + t.tq[j];
            let gdz = -d.e[j];
            d.s_e[j] = -r.se[j] - gdz;
            d.l_e[j] = gdz.component_mul(&sc.winv2_e[j]) + t.se[j];
        }
    }
}

impl RiccatiIpm {
    /// The largest step along `dir` that keeps s and λ in their cones.
    fn max_step(&self) -> f64 {
        let (it, d) = (&self.it, &self.dir);
        let mut a = f64::INFINITY;
        for j in 0..self.qp.n {
            a = nonneg_step(&it.s_tq[j], &d.s_tq[j], a);
            a = nonneg_step(&it.l_tq[j], &d.l_tq[j], a);
            a = nonneg_step(&it.s_e[j], &d.s_e[j], a);
            a = nonneg_step(&it.l_e[j], &d.l_e[j], a);
            for c in 0..2 {
                a = cones::max_step_within(&it.s_soc[j][c], &d.s_soc[j][c], a);
                a = cones::max_step_within(&it.l_soc[j][c], &d.l_soc[j][c], a);
            }
        }
        a
    }

    /// Mehrotra's centring: σ = (gap after the affine step / gap)³.
    fn sigma(&self, alpha: f64, mu: f64) -> f64 {
        let (it, d) = (&self.it, &self.dir);
        let mut gap = 0.0;
        for j in 0..self.qp.n {
            gap += (it.s_tq[j] + alpha * d.s_tq[j]).dot(&(it.l_tq[j] + alpha * d.l_tq[j]));
            gap += (it.s_e[j] + alpha * d.s_e[j]).dot(&(it.l_e[j] + alpha * d.l_e[j]));
            for c in 0..2 {
                gap += (it.s_soc[j][c] + alpha * d.s_soc[j][c])
                    .dot(&(it.l_soc[j][c] + alpha * d.l_soc[j][c]));
            }
        }
        let ratio = (gap / (mu * (10 * self.qp.n) as f64)).clamp(0.0, 1.0);
        ratio * ratio * ratio
    }

    /// The iterate moved by `alpha` along `dir`.
    fn step(&mut self, alpha: f64) {
        let (it, d) = (&mut self.it, &self.dir);
        for j in 0..self.qp.n {
            it.x[j] += alpha * d.x[j];
            it.u[j] += alpha * d.u[j];
            it.e[j] += alpha * d.e[j];
            it.y[j] += alpha * d.y[j];
            it.s_tq[j] += alpha * d.s_tq[j];
            it.l_tq[j] += alpha * d.l_tq[j];
            it.s_e[j] += alpha * d.s_e[j];
            it.l_e[j] += alpha * d.l_e[j];
            for c in 0..2 {
                it.s_soc[j][c] += alpha * d.s_soc[j][c];
                it.l_soc[j][c] += alpha * d.l_soc[j][c];
                keep_inside(&mut it.s_soc[j][c]);
                keep_inside(&mut it.l_soc[j][c]);
            }
        }
        it.yt += alpha * d.yt;
    }

    /// The CVXOPT initial point: the Newton step from zero with W = I (the
    /// least-squares problem min ½zᵀPz + qᵀz + ½‖Gz − h‖² on the dynamics
    /// and the terminal set), s = h − Gz and λ = Gz − h, each shifted into
    /// its cone. Except for the slacks: they are held at zero, and the
    /// pair of ε ≥ 0 starts where the exact penalty puts it (λ at the
    /// penalty, s at its inverse): in the least-squares step the penalty's
    /// 10⁸ would drive them far negative, and every later step would have to
    /// undo that.
    fn cold_start(&mut self) -> Result<(), &'static str> {
        let n = self.qp.n;
        {
            let it = &mut self.it;
            for j in 0..n {
                it.x[j] = StateVec::zeros();
                it.u[j] = InputVec::zeros();
                it.e[j] = Vector2::zeros();
                it.y[j] = StateVec::zeros();
                it.s_tq[j] = Vec6::zeros();
                it.l_tq[j] = Vec6::zeros();
                it.s_e[j] = Vector2::zeros();
                it.l_e[j] = Vector2::zeros();
                it.s_soc[j] = [Vector3::zeros(); 2];
                it.l_soc[j] = [Vector3::zeros(); 2];
            }
            it.yt = Vector4::zeros();
        }
        self.residuals();
        self.scale_identity();
        self.freeze_slacks = true;
        let factored = self.factor();
        self.freeze_slacks = false;
        factored?;
        // t = W⁻² r_s with W = I (no complementarity term).
        for j in 0..n {
            self.t.tq[j] = self.res.tq[j];
            self.t.se[j] = self.res.se[j];
            self.t.soc[j] = self.res.soc[j];
        }
        self.newton();
        let lin = self.qp.slack_linear;
        let (it, d) = (&mut self.it, &self.dir);
        let shift_nonneg = |v: f64| if v >= 1.0 { v } else { 1.0 };
        let shift_soc = |v: Vector3<f64>| {
            let m = v[0] - cones::radius(&v);
            if m >= 1.0 {
                v
            } else {
                v + cones::identity() * (1.0 - m)
            }
        };
        for j in 0..n {
            it.x[j] = d.x[j];
            it.u[j] = d.u[j];
            it.e[j] = d.e[j];
            it.y[j] = d.y[j];
            it.s_tq[j] = d.s_tq[j].map(shift_nonneg);
            it.l_tq[j] = d.l_tq[j].map(shift_nonneg);
            it.e[j] = Vector2::zeros();
            it.s_e[j] = Vector2::from(lin.map(|l| 1.0 / l));
            it.l_e[j] = Vector2::from(lin.map(|l| (1.0 - COLD_SHARE) * l));
            for (c, l) in lin.iter().enumerate() {
                it.s_soc[j][c] = shift_soc(d.s_soc[j][c]);
                it.l_soc[j][c] = shift_soc(d.l_soc[j][c]) + cones::identity() * (COLD_SHARE * l);
            }
        }
        it.yt = d.yt;
        Ok(())
    }

    /// The last solution shifted by `shift` steps (1..N), the tail extended
    /// with u = 0, the cone pairs pushed into the interior.
    fn warm_start(&mut self, shift: usize) {
        let n = self.qp.n;
        let a = self.qp.a_d;
        let it = &mut self.it;
        if shift > 0 {
            for j in 0..n {
                let src = j + shift;
                if src < n {
                    it.x[j] = it.x[src];
                    it.u[j] = it.u[src];
                    it.e[j] = it.e[src];
                    it.y[j] = it.y[src];
                    it.s_tq[j] = it.s_tq[src];
                    it.l_tq[j] = it.l_tq[src];
                    it.s_e[j] = it.s_e[src];
                    it.l_e[j] = it.l_e[src];
                    it.s_soc[j] = it.s_soc[src];
                    it.l_soc[j] = it.l_soc[src];
                } else {
                    // Rolling on in the terminal set with u = 0: the
                    // torques' slacks are the whole bound, the cones'
                    // slacks those of the rolled-on state (pushed inside
                    // below), the multipliers the last stage's.
                    it.x[j] = a * it.x[j - 1];
                    it.u[j] = InputVec::zeros();
                    it.e[j] = it.e[j - 1];
                    it.y[j] = it.y[j - 1];
                    it.s_tq[j] = Vec6::repeat(self.qp.torque_limit_nm);
                    it.l_tq[j] = it.l_tq[j - 1];
                    it.s_e[j] = it.s_e[j - 1];
                    it.l_e[j] = it.l_e[j - 1];
                    for c in 0..2 {
                        it.s_soc[j][c] = cone_point(&self.qp, j, c, &it.x[j], &it.e[j]);
                    }
                    it.l_soc[j] = it.l_soc[j - 1];
                }
            }
        }
        let mu = WARM_GAP_SHARE * (1.0 + self.last_cost.abs()) / (10 * n) as f64;
        let root = mu.sqrt();
        // New margins (a, b) with a b ≥ μ: the smaller raised to μ / the
        // larger, or both to √μ if even the larger is below it.
        let balance = |a: f64, b: f64| {
            if a * b >= mu {
                (a, b)
            } else if a.max(b) <= root {
                (root, root)
            } else if a < b {
                (mu / b, b)
            } else {
                (a, mu / a)
            }
        };
        let push = |s: &mut f64, l: &mut f64| {
            (*s, *l) = balance(s.max(0.0), l.max(0.0));
        };
        // The same on the cones' smallest eigenvalues t − ‖x‖.
        let push_soc = |s: &mut Vector3<f64>, l: &mut Vector3<f64>| {
            let ms = s[0] - cones::radius(s);
            let ml = l[0] - cones::radius(l);
            let (ms_new, ml_new) = balance(ms.max(0.0), ml.max(0.0));
            s[0] += ms_new - ms;
            l[0] += ml_new - ml;
        };
        for j in 0..n {
            for i in 0..6 {
                push(&mut it.s_tq[j][i], &mut it.l_tq[j][i]);
            }
            for i in 0..2 {
                push(&mut it.s_e[j][i], &mut it.l_e[j][i]);
            }
            for c in 0..2 {
                let (s, l) = (&mut it.s_soc[j][c], &mut it.l_soc[j][c]);
                push_soc(s, l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sparse_products_are_the_dense_ones() {
        let a = Mat8::from_fn(|i, j| {
            if (i + j) % 3 == 0 {
                0.0
            } else {
                (i * 8 + j) as f64 * 0.1 - 2.0
            }
        });
        let sa = SparseA::new(&a);
        assert!(sa.len < NX * NX);
        let m = Mat84::from_fn(|i, j| (i as f64 - j as f64 * 0.7).sin());
        let r = Mat28::from_fn(|i, j| (i as f64 * 1.3 + j as f64).cos());
        assert!((sa.mul(&m) - a * m).amax() < 1e-12);
        assert!((sa.tr_mul(&m) - a.transpose() * m).amax() < 1e-12);
        assert!((sa.left(&r) - r * a).amax() < 1e-12);
    }
}
