//! Adaptive integration of a hybrid system with located events, by one of three one-step
//! methods: explicit Kutta–Merson 4(3) or Dormand–Prince 5(4), or the linearly implicit
//! Rosenbrock-W method ROS34PW2 for a system whose stiff modes live in a small block of
//! second-order coordinates.
//!
//! **Why Kutta–Merson.** A system whose fastest modes are lightly damped oscillations (the
//! catcher bearings' races ringing after each impact) puts eigenvalues next to the imaginary
//! axis. Dormand–Prince's stability region barely covers it (|R(iy)| > 1 from y ≈ 1; at 1.3%
//! damping it holds to |hλ| ≈ 1.95, six evaluations a step); Kutta–Merson's reaches ±3.46i with
//! five. Its order 4 is then the better trade where the step is bound by stability or by
//! following the ringing, not by the smooth motion's accuracy.
//!
//! The system's right-hand side is smooth within a *mode* (which contacts touch, which slip or
//! roll); modes change only at events, each the falling zero crossing of an event function. After
//! every accepted step the integrator compares event values at both ends, locates the earliest
//! crossing on the 4th-order dense output (Illinois regula falsi), moves to the instant just
//! past it, lets the system switch its mode there and restarts. It never integrates across a
//! switch, so the error control only ever sees smooth dynamics.
//!
//! Everything is fixed-size: a step allocates nothing. [`Integrator::advance_to`] lands exactly on
//! the requested time, which is what the real-time rig calls once per tick.
//!
//! **Why a Rosenbrock-W method.** An explicit method's step is bounded by the stiffest mode of
//! the system whether that mode is excited or not. A W-method solves one linear system with
//! W = I − γ h A per stage, where A is *any* approximation of the Jacobian: its order conditions
//! hold for every A (Steihaug & Wolfbrandt 1979; Hairer & Wanner, *Solving ODEs II*, IV.7), so A
//! only decides stability. Here A holds the Jacobian's columns of a declared block of
//! second-order coordinates (the catcher bearings' races, whose 15–40 kHz modes bound the
//! explicit step), by finite differences, over every row, and is zero in all other columns. W is
//! then block lower triangular: one small solve for the block, a substitution for the rest. The
//! block is treated implicitly (the method is L-stable), everything else explicitly, and A may be
//! held over several steps. The columns must cover every row the block acts on: a block that
//! moved implicitly while, say, the contact's reaction on the rotor saw it explicitly would
//! leave the stiff mode's error in the rotor.
//! ROS34PW2 (Rang & Angermann, BIT 45, 2005): 4 stages, order 3 with an embedded order-2
//! solution, stiffly accurate, L-stable, W-method of order 3.

mod dense;
mod events;
mod explicit;
mod imex;
mod rosenbrock;
mod settings;
mod tableau;
#[cfg(test)]
mod test_systems;

use dense::dense_eval;
use rosenbrock::StiffBlockState;
pub use settings::{Method, Tolerances};

/// A hybrid ODE system with `N` states and `E` event functions.
pub trait HybridSystem<const N: usize, const E: usize> {
    type Modes: Copy + PartialEq + std::fmt::Debug;

    /// dy/dt at (t, y) in `modes`. Implementations may cache diagnostics of this evaluation.
    fn rhs(&mut self, t: f64, y: &[f64; N], modes: &Self::Modes, dy: &mut [f64; N]);

    /// Event values for the most recent [`HybridSystem::rhs`] call. An event fires when its value
    /// goes from ≥ 0 to < 0 across a step; inactive events return a positive constant.
    fn event_values(&self, modes: &Self::Modes, g: &mut [f64; E]);

    /// Event `which`'s value at (t, y) in `modes` when it follows from the state alone (a gap, a
    /// slip velocity), else `None`, the default. It must equal what [`HybridSystem::event_values`]
    /// gives after `rhs` at the same point: event location then bisects on it without evaluating
    /// the right-hand side.
    fn state_event_value(&self, _t: f64, _y: &[f64; N], _modes: &Self::Modes, _which: usize) -> Option<f64> {
        None
    }

    /// Switches the mode for event `which`, at (t, y) just past its crossing.
    fn handle_event(&mut self, t: f64, y: &[f64; N], modes: &mut Self::Modes, which: usize);

    /// Absolute tolerance of each state component, from the absolute tolerances by kind of
    /// component in `tol`.
    fn absolute_tolerance(&self, tol: &Tolerances, atol: &mut [f64; N]);

    /// Called at every accepted step end and event point. A system that refreshes a slowly
    /// varying sub-model there (a held linearisation) returns true; the integrator then
    /// re-evaluates the derivative before going on, so every step sees one smooth right-hand
    /// side.
    fn after_step(&mut self, _t: f64, _y: &[f64; N], _modes: &Self::Modes) -> bool {
        false
    }

    /// The stiff block for [`Method::RosenbrockW`]: fills `block` (its length is the
    /// integrator's block size) and returns true. The default has none.
    fn stiff_block(&self, _block: &mut [StiffCoordinate]) -> bool {
        false
    }

    /// Whether a switch at event `which` changes the stiff block's Jacobian enough that
    /// [`Method::RosenbrockW`] must re-evaluate it (a contact closing or opening does; a change
    /// of friction regime may not). The default: every event does.
    fn event_changes_stiffness(&self, _which: usize) -> bool {
        true
    }

    /// The stiff linear part [`Method::ImexArk4`] treats implicitly: up to
    /// [`MAX_LINEAR_BLOCKS`] pairs of state indices whose derivatives contain `m · y[pair]`
    /// with `m` constant until the next [`HybridSystem::after_step`] (a held linear damping).
    /// Fills `blocks` and returns how many; the default has none (the method is then the
    /// explicit ARK4(3)6L).
    fn linear_blocks(&self, _modes: &Self::Modes, _blocks: &mut [LinearBlock; MAX_LINEAR_BLOCKS]) -> usize {
        0
    }
}

/// Most linear blocks a system may declare ([`HybridSystem::linear_blocks`]).
pub const MAX_LINEAR_BLOCKS: usize = 4;

/// d(y[idx])/dt ∋ m · y[idx]: the part of a right-hand side an IMEX method solves implicitly.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinearBlock {
    pub idx: [usize; 2],
    pub m: [[f64; 2]; 2],
}

/// Why integration stopped with an error. Each carries the numbers that explain it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    #[error("step size collapsed to {step_s:.3e} s at t = {time_s:.9} s (error norm {error_norm:.3e})")]
    StepSizeTooSmall { time_s: f64, step_s: f64, error_norm: f64 },
    #[error("state component {component} is not finite at t = {time_s:.9} s")]
    NonFinite { time_s: f64, component: usize },
    #[error("{count} events at t = {time_s:.9} s without progress (Zeno behaviour)")]
    ZenoEvents { time_s: f64, count: u32 },
    #[error("target time {target_s} s is behind the current time {time_s} s")]
    TargetInPast { time_s: f64, target_s: f64 },
}

/// One coordinate of the stiff block: the state indices of a position and of its rate (the
/// system must have d(position)/dt = rate exactly).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StiffCoordinate {
    pub position: usize,
    pub rate: usize,
}

/// Why [`Integrator::advance_to`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The requested time was reached exactly.
    TimeReached,
}

/// Counters, for benchmarks and for explaining a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub rhs_evaluations: u64,
    pub events: u64,
    /// Block Jacobians evaluated (Rosenbrock-W).
    pub jacobians: u64,
    /// Events handled, by event index (indices ≥ 16 are counted in the last slot).
    pub events_by_index: [u64; 16],
    /// Fixed steps only: accepted steps whose error estimate exceeded the tolerance, the
    /// accuracy monitor of a step that no longer adapts (an adaptive run has none).
    pub over_tolerance_steps: u64,
    /// Right-hand-side evaluations spent locating events (included in `rhs_evaluations`).
    pub location_evaluations: u64,
}

/// What [`Integrator::advance_to`] shows its observer after each accepted step or event: the
/// step's span, the solution at its end, and the step's dense output for sampling inside it.
pub struct StepView<'a, const N: usize, M> {
    /// Start of the step [s].
    pub t_start: f64,
    /// End of the step (the event time for a step cut short by an event) [s].
    pub t_end: f64,
    /// Solution at `t_end` (after any mode switch there, which does not change the state).
    pub y_end: &'a [f64; N],
    /// The mode the step was integrated in (before a switch at `t_end`).
    pub modes_during: M,
    h: f64,
    dense: &'a [[f64; N]; 5],
}

impl<const N: usize, M> StepView<'_, N, M> {
    /// The solution at `t` ∈ [t_start, t_end] from the step's 4th-order dense output.
    pub fn interpolate(&self, t: f64, out: &mut [f64; N]) {
        if self.h <= 0.0 || t >= self.t_end {
            *out = *self.y_end;
            return;
        }
        let theta = ((t - self.t_start) / self.h).clamp(0.0, 1.0);
        dense_eval(self.dense, theta, out);
    }
}

/// A block size nalgebra can factorise on the stack (every size up to 127).
pub trait BlockDim<const B: usize>:
    nalgebra::DimMin<nalgebra::Const<B>, Output = nalgebra::Const<B>>
{
}
impl<const B: usize> BlockDim<B> for nalgebra::Const<B> where
    nalgebra::Const<B>: nalgebra::DimMin<nalgebra::Const<B>, Output = nalgebra::Const<B>>
{
}

/// The integrator's state: time, solution, mode, step size and the scratch of one step. `B` is
/// the size of the system's stiff block for [`Method::RosenbrockW`] (0: explicit only).
pub struct Integrator<const N: usize, const E: usize, M, const B: usize = 0>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    pub t: f64,
    pub y: [f64; N],
    pub modes: M,
    tol: Tolerances,
    atol: [f64; N],
    h: f64,
    k1: [f64; N],
    k2: [f64; N],
    k3: [f64; N],
    k4: [f64; N],
    k5: [f64; N],
    k6: [f64; N],
    k7: [f64; N],
    /// Rosenbrock-W stage increments.
    rk: [[f64; N]; 4],
    ytmp: [f64; N],
    ynew: [f64; N],
    dense: [[f64; N]; 5],
    /// Whether `dense[4]` holds a quartic term (Dormand–Prince) that a cubic must clear.
    dense_quartic: bool,
    g0: [f64; E],
    g1: [f64; E],
    gtmp: [f64; E],
    /// log₂ of the previous accepted step's scaled error (the Lund term of the controller).
    log2_err_old: f64,
    block: Option<Box<StiffBlockState<N, B>>>,
    /// [`Method::ImexArk4`]: the step's linear blocks and their stage values.
    ark_blocks: [LinearBlock; MAX_LINEAR_BLOCKS],
    ark_y: [[[f64; 2]; MAX_LINEAR_BLOCKS]; 6],
    pub stats: Stats,
}

impl<const N: usize, const E: usize, M: Copy + PartialEq + std::fmt::Debug, const B: usize>
    Integrator<N, E, M, B>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    /// Starts at (t0, y0) in `modes`; evaluates the system once there. With
    /// [`Method::RosenbrockW`] the system must declare a stiff block of exactly `B` coordinates;
    /// a system without one (or `B` = 0) is integrated by Dormand–Prince.
    pub fn new<S: HybridSystem<N, E, Modes = M>>(
        sys: &mut S,
        t0: f64,
        y0: [f64; N],
        modes: M,
        tol: Tolerances,
        initial_step_s: f64,
    ) -> Self {
        let mut atol = [0.0; N];
        sys.absolute_tolerance(&tol, &mut atol);
        let h0 = if tol.fixed_step_s > 0.0 { tol.fixed_step_s } else { initial_step_s };
        let mut it = Self {
            t: t0,
            y: y0,
            modes,
            tol,
            atol,
            // A fixed step is taken as given (max_step_s bounds the adaptive steps only).
            h: if tol.fixed_step_s > 0.0 { h0 } else { h0.clamp(tol.min_step_s, tol.max_step_s) },
            k1: [0.0; N],
            k2: [0.0; N],
            k3: [0.0; N],
            k4: [0.0; N],
            k5: [0.0; N],
            k6: [0.0; N],
            k7: [0.0; N],
            rk: [[0.0; N]; 4],
            ark_blocks: [LinearBlock::default(); MAX_LINEAR_BLOCKS],
            ark_y: [[[0.0; 2]; MAX_LINEAR_BLOCKS]; 6],
            ytmp: [0.0; N],
            ynew: [0.0; N],
            dense: [[0.0; N]; 5],
            dense_quartic: false,
            g0: [0.0; E],
            g1: [0.0; E],
            gtmp: [0.0; E],
            log2_err_old: 1e-4f64.log2(),
            block: None,
            stats: Stats::default(),
        };
        if tol.method == Method::RosenbrockW && B > 0 {
            let mut coords = [StiffCoordinate::default(); B];
            let in_range = |c: &StiffCoordinate| c.position < N && c.rate < N && c.position != c.rate;
            if sys.stiff_block(&mut coords) && coords.iter().all(in_range) {
                let mut in_block = [false; N];
                for c in &coords {
                    in_block[c.position] = true;
                    in_block[c.rate] = true;
                }
                it.block = Some(Box::new(StiffBlockState {
                    coords,
                    row_q: [[0.0; B]; N],
                    row_v: [[0.0; B]; N],
                    rows: [0; N],
                    n_rows: 0,
                    in_block,
                    aq: nalgebra::SMatrix::zeros(),
                    av: nalgebra::SMatrix::zeros(),
                    valid: false,
                    age: 0,
                    lu: None,
                    lu_h: f64::NAN,
                }));
            }
        }
        it.restart(sys);
        it
    }

    /// Re-evaluates the derivative and event values at the current point (after a mode change
    /// or an external change of the system's inputs).
    pub fn restart<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S) {
        sys.rhs(self.t, &self.y, &self.modes, &mut self.k1);
        self.stats.rhs_evaluations += 1;
        sys.event_values(&self.modes, &mut self.g0);
    }

    /// Integrates to exactly `t_target`, handling every event on the way. `on_step` is called
    /// after each accepted step and each event with the system's diagnostics of the step's end
    /// point fresh (the last `rhs` call was there), and may evaluate the system elsewhere.
    pub fn advance_to<S, F>(
        &mut self,
        sys: &mut S,
        t_target: f64,
        mut on_step: F,
    ) -> Result<StopReason, IntegrationError>
    where
        S: HybridSystem<N, E, Modes = M>,
        F: FnMut(&StepView<'_, N, M>, &mut S),
    {
        if t_target < self.t {
            return Err(IntegrationError::TargetInPast { time_s: self.t, target_s: t_target });
        }
        let mut events_here = 0u32;
        let mut last_event_t = f64::NEG_INFINITY;
        while self.t < t_target {
            let remaining = t_target - self.t;
            // Land exactly on the target: take the remainder when it is close, so no sliver
            // step is left over.
            let fixed = self.tol.fixed_step_s > 0.0;
            let clipped = self.h >= remaining * (1.0 - 1e-12)
                || remaining <= self.tol.min_step_s
                // A fixed grid that lands on the target up to rounding: no sliver step after it.
                || (fixed && remaining <= self.h * (1.0 + 1e-9));
            let h = if clipped { remaining } else { self.h.min(remaining) };
            let err = self.try_step(sys, h);
            if !self.accepts(err) {
                // Rejected (or NaN in a trial stage): shrink and retry.
                self.stats.rejected_steps += 1;
                if let Some(b) = self.block.as_mut() {
                    // A held Jacobian may be what failed: evaluate a fresh one before shrinking
                    // further.
                    if b.age >= 2 {
                        b.valid = false;
                    }
                }
                let fac = if err.is_finite() {
                    (0.9 * err.powf(-self.error_exponent())).clamp(0.1, 0.9)
                } else {
                    0.1
                };
                self.h = h * fac;
                if self.h < self.tol.min_step_s && remaining > self.tol.min_step_s {
                    return Err(IntegrationError::StepSizeTooSmall {
                        time_s: self.t,
                        step_s: self.h,
                        error_norm: err,
                    });
                }
                continue;
            }
            if let Some(i) = self.ynew.iter().position(|v| !v.is_finite()) {
                return Err(IntegrationError::NonFinite { time_s: self.t + h, component: i });
            }
            self.stats.accepted_steps += 1;
            if err > 1.0 {
                self.stats.over_tolerance_steps += 1;
            }
            // err^(−α) err_old^β as one exp2 of logarithms, the previous one kept: cheaper than
            // two `powf` a step (glibc's pow carries a double-word logarithm).
            let log2_err = err.max(1e-10).log2();
            let fac = match self.block.as_mut() {
                // Step-size proposal with Lund stabilisation (Hairer's DOPRI5 controller:
                // α = 1/q − 0.75 β for an error estimate of order q, β = 0.04 for q = 5; for
                // Merson's q = 4, β = 0.05).
                None if matches!(self.tol.method, Method::KuttaMerson4 | Method::ImexArk4) => {
                    (0.9 * (0.05 * self.log2_err_old - 0.2125 * log2_err).exp2()).clamp(0.2, 5.0)
                }
                None => (0.9 * (0.04 * self.log2_err_old - 0.17 * log2_err).exp2()).clamp(0.2, 5.0),
                // The elementary controller for a local error of order h³ (the embedded
                // solution is of order 2).
                Some(b) => {
                    b.age += 1;
                    if b.age >= self.tol.jacobian_max_age {
                        b.valid = false;
                    }
                    (0.9 * (-log2_err / 3.0).exp2()).clamp(0.2, 5.0)
                }
            };
            self.log2_err_old = log2_err;
            let h_next = if fixed {
                self.tol.fixed_step_s
            } else {
                (h * fac).clamp(self.tol.min_step_s, self.tol.max_step_s)
            };
            // Event values at the step end: the FSAL evaluation k7 was at (t + h, ynew).
            sys.event_values(&self.modes, &mut self.g1);
            let mut first: Option<(usize, f64)> = None;
            for i in 0..E {
                if self.g0[i] >= 0.0 && self.g1[i] < 0.0 {
                    let theta = self.locate(sys, h, i);
                    if first.is_none_or(|(_, th)| theta < th) {
                        first = Some((i, theta));
                    }
                }
            }
            match first {
                None => {
                    let t_start = self.t;
                    self.t = if clipped { t_target } else { self.t + h };
                    self.y = self.ynew;
                    self.k1 = self.k7;
                    self.g0 = self.g1;
                    self.h = if clipped { self.h.max(h_next.min(self.h * 5.0)) } else { h_next };
                    if sys.after_step(self.t, &self.y, &self.modes) {
                        self.restart(sys);
                    }
                    // k7 was the last rhs call unless an event search ran: here none did.
                    let view = StepView {
                        t_start,
                        t_end: self.t,
                        y_end: &self.y,
                        modes_during: self.modes,
                        h,
                        dense: &self.dense,
                    };
                    on_step(&view, sys);
                }
                Some((which, theta)) => {
                    let t_event = self.t + theta * h;
                    let mut y_event = [0.0; N];
                    self.interpolate(theta, &mut y_event);
                    if t_event - last_event_t <= 1e-12 * t_event.abs().max(1.0) {
                        events_here += 1;
                        if events_here > self.tol.max_events_per_instant {
                            return Err(IntegrationError::ZenoEvents { time_s: t_event, count: events_here });
                        }
                    } else {
                        events_here = 1;
                    }
                    last_event_t = t_event;
                    // Events whose crossing coincides with the first are handled together.
                    // One evaluation at the event point serves every value the state cannot give,
                    // and, when it was needed, the diagnostics `handle_event` reads.
                    let mut handled = [false; E];
                    handled[which] = true;
                    let mut evaluated_at_event = false;
                    for i in 0..E {
                        if i != which && self.g0[i] >= 0.0 && self.g1[i] < 0.0 {
                            let g = match sys.state_event_value(t_event, &y_event, &self.modes, i) {
                                Some(g) => g,
                                None => {
                                    if !evaluated_at_event {
                                        sys.rhs(t_event, &y_event, &self.modes, &mut self.ytmp);
                                        self.stats.rhs_evaluations += 1;
                                        sys.event_values(&self.modes, &mut self.gtmp);
                                        evaluated_at_event = true;
                                    }
                                    self.gtmp[i]
                                }
                            };
                            if g < 0.0 {
                                handled[i] = true;
                            }
                        }
                    }
                    let t_start = self.t;
                    let modes_during = self.modes;
                    self.t = t_event.min(t_target);
                    self.y = y_event;
                    if !(evaluated_at_event && self.t == t_event) {
                        sys.rhs(self.t, &self.y, &self.modes, &mut self.ytmp);
                        self.stats.rhs_evaluations += 1;
                    }
                    for (i, &h_i) in handled.iter().enumerate() {
                        if h_i {
                            sys.handle_event(self.t, &self.y, &mut self.modes, i);
                            self.stats.events += 1;
                            self.stats.events_by_index[i.min(15)] += 1;
                        }
                    }
                    if let Some(b) = self.block.as_mut() {
                        // A contact closed or opened: the block's stiffness changed with it.
                        if handled.iter().enumerate().any(|(i, &h_i)| h_i && sys.event_changes_stiffness(i)) {
                            b.valid = false;
                        }
                    }
                    sys.after_step(self.t, &self.y, &self.modes);
                    self.restart(sys);
                    // Restart conservatively: the dynamics just changed character.
                    self.h =
                        if fixed { h_next } else { (theta * h).max(self.tol.min_step_s * 10.0).min(h_next) };
                    let view = StepView {
                        t_start,
                        t_end: self.t,
                        y_end: &self.y,
                        modes_during,
                        h,
                        dense: &self.dense,
                    };
                    on_step(&view, sys);
                }
            }
        }
        Ok(StopReason::TimeReached)
    }

    /// The method in use ([`Method::DormandPrince5`] when the system declared no stiff block).
    pub fn method(&self) -> Method {
        if self.block.is_some() {
            Method::RosenbrockW
        } else if matches!(self.tol.method, Method::KuttaMerson4 | Method::ImexArk4) {
            self.tol.method
        } else {
            Method::DormandPrince5
        }
    }

    /// 1/(order of the error estimate + 1).
    fn error_exponent(&self) -> f64 {
        match self.method() {
            Method::RosenbrockW => 1.0 / 3.0,
            Method::KuttaMerson4 | Method::ImexArk4 => 0.25,
            Method::DormandPrince5 => 0.2,
        }
    }

    /// One trial step of size h from (t, y); fills ynew, k7 = f(t + h, ynew) and the dense
    /// output. Returns the scaled error norm (≤ 1 accepts).
    fn try_step<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        match self.block.take() {
            Some(mut b) => {
                let err = self.try_step_rosenbrock(sys, h, &mut b);
                self.block = Some(b);
                err
            }
            None if self.tol.method == Method::KuttaMerson4 => self.try_step_merson(sys, h),
            None if self.tol.method == Method::ImexArk4 => self.try_step_ark(sys, h),
            None => self.try_step_dopri(sys, h),
        }
    }

    /// Whether a trial step with scaled error `err` is accepted: within the tolerance, or any
    /// finite estimate with fixed steps. The trial steps fill the dense output exactly when
    /// this holds, and [`Integrator::advance_to`] accepts on the same rule.
    #[inline]
    fn accepts(&self, err: f64) -> bool {
        err <= 1.0 || (self.tol.fixed_step_s > 0.0 && err.is_finite())
    }

    /// RMS of the local error estimate `e(i)` scaled by atol + rtol · max(|y|, |y_new|).
    #[inline]
    fn error_norm(&self, e: impl Fn(usize) -> f64) -> f64 {
        // Four partial sums: one running sum is a chain of N dependent additions, which on the
        // drop's 86 states cost more than the rest of the norm.
        // The squares first, in a loop of independent lanes; component i then goes to sum i mod 4.
        let mut sq = [0.0f64; N];
        for (i, q) in sq.iter_mut().enumerate() {
            let sc = self.atol[i] + self.tol.rtol * self.y[i].abs().max(self.ynew[i].abs());
            let r = e(i) / sc;
            *q = r * r;
        }
        let mut sum = [0.0f64; 4];
        let chunks = sq.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for (a, q) in sum.iter_mut().zip(c) {
                *a += q;
            }
        }
        for (a, q) in sum.iter_mut().zip(rest) {
            *a += q;
        }
        (((sum[0] + sum[1]) + (sum[2] + sum[3])) / N as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::test_systems::{oscillator_landing_on_targets, tol, Bouncer, Falling, NoModes};
    use super::*;

    #[test]
    fn oscillator_matches_closed_form_and_lands_on_target() {
        oscillator_landing_on_targets(tol(), 1e-8);
    }

    /// Fixed steps: every step the given size except where an event or the target cuts it, none
    /// rejected even where the estimate exceeds the tolerance, events still located, and the
    /// solution that of the method at that step: over one period of the oscillator at h = 0.1,
    /// Kutta–Merson's local error is ≈ h⁵ (1/120 − 1/144) = 1.4e-8 a step (its z⁵ coefficient
    /// against the exponential's), ≈ 9e-7 after 63 steps.
    #[test]
    fn fixed_steps_are_taken_as_given_and_events_still_cut_them() {
        let fixed = Tolerances { method: Method::KuttaMerson4, rtol: 1e-12, fixed_step_s: 0.1, ..tol() };
        let mut s = Bouncer { bounces: 0 };
        let mut it: Integrator<2, 1, NoModes> =
            Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, fixed, 1e-6);
        let mut sizes = Vec::new();
        let t_end = std::f64::consts::TAU;
        it.advance_to(&mut s, t_end, |v, _| sizes.push(v.t_end - v.t_start)).unwrap();
        assert_eq!(it.t, t_end);
        assert_eq!(it.stats.rejected_steps, 0, "a 1e-12 tolerance would reject every adaptive step");
        // … and every one of them is counted by the accuracy monitor.
        assert_eq!(it.stats.over_tolerance_steps, it.stats.accepted_steps);
        // 62 steps of 0.1 and the remainder 0.0832 to land on 2π.
        assert_eq!(sizes.len(), 63, "{sizes:?}");
        assert!(sizes[..62].iter().all(|&h| (h - 0.1).abs() < 1e-12));
        assert!((sizes[62] - (t_end - 6.2)).abs() < 1e-9);
        let err = (it.y[0] - 1.0).hypot(it.y[1]);
        assert!(err > 5e-7 && err < 1.5e-6, "global error {err:e}");

        // An event inside a fixed step cuts it, and is located on the dense output.
        let fixed = Tolerances { method: Method::KuttaMerson4, fixed_step_s: 0.3, max_step_s: 0.1, ..tol() };
        let mut f = Falling { last: [0.0; 2], state_only: false };
        let mut it: Integrator<2, 1, bool> = Integrator::new(&mut f, 0.0, [2.0, 0.0], false, fixed, 1e-6);
        let mut ends = Vec::new();
        it.advance_to(&mut f, 3.0, |v, _| ends.push(v.t_end)).unwrap();
        assert!(it.modes);
        assert!(ends.iter().any(|&t| (t - 2.0).abs() < 1e-9), "event end among {ends:?}");
        // The grid restarts at the event: 0.3 … 1.8, the event at 2, then 2.3 … 2.9 and 3.
        assert_eq!(ends.len(), 6 + 1 + 3 + 1, "{ends:?}");
    }

    #[test]
    fn collapsing_step_is_an_error_not_a_panic() {
        struct Blowup;
        impl HybridSystem<1, 1> for Blowup {
            type Modes = ();
            fn rhs(&mut self, _t: f64, y: &[f64; 1], _m: &(), dy: &mut [f64; 1]) {
                dy[0] = y[0] * y[0]; // y = 1/(1 − t): blows up at t = 1
            }
            fn event_values(&self, _m: &(), _g: &mut [f64; 1]) {}
            fn handle_event(&mut self, _t: f64, _y: &[f64; 1], _m: &mut (), _w: usize) {}
            fn absolute_tolerance(&self, _tol: &Tolerances, a: &mut [f64; 1]) {
                a[0] = 1e-9;
            }
        }
        let tol = Tolerances {
            rtol: 1e-8,
            min_step_s: 1e-10,
            max_step_s: 0.1,
            max_events_per_instant: 10,
            method: Method::DormandPrince5,
            jacobian_max_age: 1,
            fixed_step_s: 0.0,
            ..tol()
        };
        let mut s = Blowup;
        let mut it: Integrator<1, 1, ()> = Integrator::new(&mut s, 0.0, [1.0], (), tol, 1e-3);
        let r = it.advance_to(&mut s, 2.0, |_, _| {});
        match r {
            Err(IntegrationError::StepSizeTooSmall { time_s, .. })
            | Err(IntegrationError::NonFinite { time_s, .. }) => {
                assert!(time_s < 1.0 && time_s > 0.99)
            }
            other => panic!("expected a step-size error, got {other:?}"),
        }
    }
}
