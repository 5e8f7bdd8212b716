//! The planner: the QP of the module documentation built once from the model
//! and the settings, and solved on each plan by the solver the settings
//! choose ([`MpcSolverKind`]): bbr's Riccati interior-point method (no
//! allocation in a solve, warm started from the previous plan) or clarabel
//! (allocates while it solves: its planner belongs on its own thread, not
//! in the 200 Hz loop).

use super::clarabel_qp::ClarabelQp;
use super::qp::{MpcQp, NX};
use super::riccati_ipm::{IpmStatus, RiccatiIpm};
use super::{
    MAX_HORIZON, MpcError, MpcModel, MpcSettings, MpcSolverKind, PLANAR_STATES, Plan, PlanarState,
    ReferencePreview,
};
use crate::control::StateVector;
use nalgebra::SMatrix;

/// The solver behind a planner.
enum Backend {
    Riccati(Box<RiccatiIpm>),
    Clarabel {
        qp: Box<MpcQp>,
        solver: Box<ClarabelQp>,
    },
}

/// Counts of a planner's solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MpcSolveCounts {
    /// Solves that returned a plan.
    pub solved: u64,
    /// Solves stopped at the iteration (or time) limit.
    pub capped: u64,
    /// Solves that failed otherwise.
    pub failed: u64,
}

/// The linear MPC of [`super`] for one model and one set of settings.
pub struct MpcPlanner {
    settings: MpcSettings,
    backend: Backend,
    /// The time of the last solve that gave a plan (the warm start's
    /// origin).
    last_t0_s: Option<f64>,
    counts: MpcSolveCounts,
    /// The plan begun and not yet ended.
    pending: Option<Pending>,
}

/// A plan begun: its time, first state and step filled in; clarabel's
/// input kept for its one-call solve.
struct Pending {
    plan: Plan,
    preview: Option<ReferencePreview>,
}

impl MpcPlanner {
    /// Sets the QP up for `model` (continuous time, discretized with a
    /// zero-order hold at `settings.step_s`) in the solver `settings.solver`.
    pub fn new(model: &MpcModel, settings: &MpcSettings) -> Result<Self, MpcError> {
        settings.validate()?;
        let qp = MpcQp::new(model, settings)?;
        let backend = match settings.solver {
            MpcSolverKind::Riccati => Backend::Riccati(Box::new(RiccatiIpm::new(
                qp,
                settings.max_iterations,
                settings.tolerance,
            ))),
            MpcSolverKind::Clarabel => Backend::Clarabel {
                solver: Box::new(ClarabelQp::new(&qp, settings)?),
                qp: Box::new(qp),
            },
        };
        Ok(Self {
            settings: *settings,
            backend,
            last_t0_s: None,
            counts: MpcSolveCounts::default(),
            pending: None,
        })
    }

    fn qp(&self) -> &MpcQp {
        match &self.backend {
            Backend::Riccati(s) => s.qp(),
            Backend::Clarabel { qp, .. } => qp,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The solver in use.
    pub fn solver(&self) -> MpcSolverKind {
        self.settings.solver
    }

    /// The discretized planar state matrix A (at the step).
    pub fn a_discrete(&self) -> &SMatrix<f64, NX, NX> {
        &self.qp().a_d
    }

    /// The terminal weight P (the DARE's solution).
    pub fn terminal_weight(&self) -> &SMatrix<f64, NX, NX> {
        &self.qp().p_terminal
    }

    /// The solves so far: planned, capped, failed.
    pub fn counts(&self) -> MpcSolveCounts {
        self.counts
    }

    /// Forgets the last plan: the next solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.last_t0_s = None;
        self.pending = None;
        if let Backend::Riccati(s) = &mut self.backend {
            s.reset();
        }
    }

    /// Plans from the estimate `x0` (10 states; yaw is ignored) at `t0_s`
    /// along `preview` (at least `horizon_steps` samples). The Riccati
    /// solver starts from the last plan shifted by the steps since it (when
    /// that is fewer than the horizon). A solve stopped by the iteration
    /// limit returns [`MpcError::Capped`] (and is counted in
    /// [`counts`](Self::counts)): no plan, the caller falls back.
    pub fn solve(
        &mut self,
        t0_s: f64,
        x0: &StateVector,
        preview: &ReferencePreview,
    ) -> Result<Plan, MpcError> {
        self.begin(t0_s, x0, preview)?;
        match self.advance(u32::MAX) {
            Some(result) => result,
            None => Err(MpcError::Numerical("the solve did not end")),
        }
    }

    /// Starts a plan as [`solve`](Self::solve) does, without solving: the
    /// solve goes on in [`advance`](Self::advance), a bounded number of
    /// iterations per call, so that the 200 Hz loop can spread one plan over
    /// the ticks between plans on a fixed schedule. A plan begun replaces
    /// one under way. An input that cannot be planned from is refused
    /// here (and counted as failed).
    pub fn begin(
        &mut self,
        t0_s: f64,
        x0: &StateVector,
        preview: &ReferencePreview,
    ) -> Result<(), MpcError> {
        self.pending = None;
        let result = self.begin_checked(t0_s, x0, preview);
        if result.is_err() {
            self.counts.failed += 1;
            self.last_t0_s = None;
        }
        result
    }

    fn begin_checked(
        &mut self,
        t0_s: f64,
        x0: &StateVector,
        preview: &ReferencePreview,
    ) -> Result<(), MpcError> {
        let n = self.settings.horizon_steps;
        if preview.len < n {
            return Err(MpcError::PreviewTooShort {
                len: preview.len,
                horizon: n,
            });
        }
        if !t0_s.is_finite() {
            return Err(MpcError::NonFinite("time"));
        }
        let x0p: PlanarState = PLANAR_STATES.map(|i| x0[i]);
        if !x0p.iter().all(|v| v.is_finite()) {
            return Err(MpcError::NonFinite("estimate"));
        }
        if !(preview.position_m[..n]
            .iter()
            .flatten()
            .all(|v| v.is_finite())
            && preview.velocity_m_s[..n]
                .iter()
                .flatten()
                .all(|v| v.is_finite()))
        {
            return Err(MpcError::NonFinite("reference preview"));
        }
        let mut plan = Plan {
            t0_s,
            step_s: self.settings.step_s,
            len: n,
            ..Plan::default()
        };
        plan.states[0] = x0p;
        match &mut self.backend {
            Backend::Clarabel { .. } => {
                // clarabel solves at once: it keeps the input until
                // `advance`.
                self.pending = Some(Pending {
                    plan,
                    preview: Some(*preview),
                });
            }
            Backend::Riccati(s) => {
                // Steps since the last plan, if that is a whole number of
                // them (to a microsecond) and not in the past.
                let shift = self.last_t0_s.and_then(|t| {
                    let steps = (t0_s - t) / self.settings.step_s;
                    let k = steps.round();
                    ((steps - k).abs() * self.settings.step_s < 1e-6 && k >= 0.0)
                        .then_some(k as usize)
                });
                s.start(&x0p.into(), preview, shift)
                    .map_err(MpcError::Numerical)?;
                self.pending = Some(Pending {
                    plan,
                    preview: None,
                });
            }
        }
        Ok(())
    }

    /// Whether a plan begun is still being solved.
    pub fn is_solving(&self) -> bool {
        self.pending.is_some()
    }

    /// Goes on with the plan begun for at most `max_iterations` iterations
    /// (the Riccati solver; clarabel solves the whole plan in one call):
    /// the plan (or why there is none) once the solve has ended, `None`
    /// while it goes on, and `Some(Err)` with no plan begun. Spread over
    /// calls, the plan is the very one a single call gives, to the bit.
    /// A solve stopped by the iteration limit is
    /// [`MpcError::Capped`]. Allocation-free with the Riccati solver.
    pub fn advance(&mut self, max_iterations: u32) -> Option<Result<Plan, MpcError>> {
        let Some(pending) = self.pending.as_mut() else {
            return Some(Err(MpcError::Numerical("no plan begun")));
        };
        let (plan, result) = match &mut self.backend {
            Backend::Clarabel { qp, solver } => {
                let mut plan = pending.plan;
                let preview = pending.preview.unwrap_or_default();
                let x0p = plan.states[0];
                let result = solver.solve(qp, &x0p, &preview, &mut plan);
                (plan, result)
            }
            Backend::Riccati(s) => {
                let (status, iterations) = s.resume(max_iterations)?;
                let mut plan = pending.plan;
                let result = Self::write_solution(s, status, iterations, &mut plan);
                (plan, result)
            }
        };
        self.pending = None;
        match &result {
            Ok(()) => {
                self.counts.solved += 1;
                self.last_t0_s = Some(plan.t0_s);
            }
            Err(e) => {
                if e.is_capped() {
                    self.counts.capped += 1;
                } else {
                    self.counts.failed += 1;
                }
                self.last_t0_s = None;
            }
        }
        Some(result.map(|()| plan))
    }

    /// The ended Riccati solve's plan into `plan`, or why there is none.
    fn write_solution(
        s: &mut RiccatiIpm,
        status: IpmStatus,
        iterations: u32,
        plan: &mut Plan,
    ) -> Result<(), MpcError> {
        let n = plan.len;
        debug_assert!(n <= MAX_HORIZON);
        match status {
            IpmStatus::Solved => {}
            IpmStatus::Capped => return Err(MpcError::Capped { iterations }),
            IpmStatus::Failed(why) => return Err(MpcError::Numerical(why)),
        }
        let (xs, us) = (s.states(), s.inputs());
        if !(xs.iter().all(|x| x.iter().all(|v| v.is_finite()))
            && us.iter().all(|u| u.iter().all(|v| v.is_finite())))
        {
            s.reset();
            return Err(MpcError::NonFinite("solution"));
        }
        plan.iterations = iterations;
        for k in 1..=n {
            plan.states[k].copy_from_slice(xs[k - 1].as_slice());
            plan.inputs_nm[k - 1] = [us[k - 1][0], us[k - 1][1]];
        }
        Ok(())
    }
}
