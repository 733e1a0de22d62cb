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

    /// Absolute tolerance of each state component.
    fn absolute_tolerance(&self, atol: &mut [f64; N]);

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

/// The one-step method (a configuration value, so defined with the parameters).
pub use crate::model::params::Method;

/// Settings of the error control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    pub rtol: f64,
    pub min_step_s: f64,
    pub max_step_s: f64,
    pub max_events_per_instant: u32,
    pub method: Method,
    /// Rosenbrock-W only: accepted steps a block Jacobian is reused for before it is
    /// re-evaluated (it is also re-evaluated after every event and after a rejected step).
    pub jacobian_max_age: u32,
    /// > 0: fixed steps of this size [s] (cut at events and at the target; `max_step_s` does
    /// > not apply), every step accepted whatever its error estimate; only a non-finite trial
    /// > step is retried smaller. 0: adaptive.
    /// > The real-time rig's option: a tick then costs the same number of evaluations whatever
    /// > the motion, and the method must be stable at this step for the system's fastest modes.
    pub fixed_step_s: f64,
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

/// out = y + h Σ a_j k_j, one pass over the state.
#[inline(always)]
fn combine<const N: usize, const K: usize>(
    out: &mut [f64; N],
    y: &[f64; N],
    h: f64,
    a: [f64; K],
    k: [&[f64; N]; K],
) {
    let ha = a.map(|v| h * v);
    for n in 0..N {
        let mut s = 0.0;
        for j in 0..K {
            s += ha[j] * k[j][n];
        }
        out[n] = y[n] + s;
    }
}

// ARK4(3)6L[2]SA (Kennedy & Carpenter, "Additive Runge–Kutta schemes for convection–diffusion–
// reaction equations", Appl. Numer. Math. 44, 2003; the values as SUNDIALS ARKODE lists them,
// ARK436L2SA_ERK_6_3_4 and ARK436L2SA_DIRK_6_3_4). Order conditions checked in the tests.
const ARK_GAMMA: f64 = 0.25;
const ARK_C: [f64; 6] = [0.0, 0.5, 83.0 / 250.0, 31.0 / 50.0, 17.0 / 20.0, 1.0];
const ARK_AE: [[f64; 6]; 6] = [
    [0.0; 6],
    [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [13861.0 / 62500.0, 6889.0 / 62500.0, 0.0, 0.0, 0.0, 0.0],
    [
        -116923316275.0 / 2393684061468.0,
        -2731218467317.0 / 15368042101831.0,
        9408046702089.0 / 11113171139209.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        -451086348788.0 / 2902428689909.0,
        -2682348792572.0 / 7519795681897.0,
        12662868775082.0 / 11960479115383.0,
        3355817975965.0 / 11060851509271.0,
        0.0,
        0.0,
    ],
    [
        647845179188.0 / 3216320057751.0,
        73281519250.0 / 8382639484533.0,
        552539513391.0 / 3454668386233.0,
        3354512671639.0 / 8306763924573.0,
        4040.0 / 17871.0,
        0.0,
    ],
];
const ARK_AI: [[f64; 6]; 6] = [
    [0.0; 6],
    [0.25, 0.25, 0.0, 0.0, 0.0, 0.0],
    [8611.0 / 62500.0, -1743.0 / 31250.0, 0.25, 0.0, 0.0, 0.0],
    [5012029.0 / 34652500.0, -654441.0 / 2922500.0, 174375.0 / 388108.0, 0.25, 0.0, 0.0],
    [
        15267082809.0 / 155376265600.0,
        -71443401.0 / 120774400.0,
        730878875.0 / 902184768.0,
        2285395.0 / 8070912.0,
        0.25,
        0.0,
    ],
    [82889.0 / 524892.0, 0.0, 15625.0 / 83664.0, 69875.0 / 102672.0, -2260.0 / 8211.0, 0.25],
];
const ARK_B: [f64; 6] =
    [82889.0 / 524892.0, 0.0, 15625.0 / 83664.0, 69875.0 / 102672.0, -2260.0 / 8211.0, 0.25];
const ARK_BHAT: [f64; 6] = [
    4586570599.0 / 29645900160.0,
    0.0,
    178811875.0 / 945068544.0,
    814220225.0 / 1159782912.0,
    -3700637.0 / 11593932.0,
    61727.0 / 225920.0,
];

// Dormand–Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*,
// Table 5.2) and Hairer's dense-output coefficients (DOPRI5's CONTD5).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// ROS34PW2 (Rang & Angermann 2005), in Hairer–Wanner's form: stage i solves
// (I − γ h A) K_i = h f(t + c_i h, y + Σ_j α_ij K_j) + h A Σ_j γ_ij K_j, and y₁ = y + Σ b_i K_i.
// The coefficients carry the digits as published.
#[allow(clippy::excessive_precision)]
const RW_GAMMA: f64 = 4.3586652150845900e-01;
#[allow(clippy::excessive_precision)]
const RW_ALPHA: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0],
    [0.0, 0.0, 1.0],
];
#[allow(clippy::excessive_precision)]
const RW_GAMMA_OFF: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01],
];
#[allow(clippy::excessive_precision)]
const RW_B: [f64; 4] =
    [2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, 4.3586652150845900e-01];
#[allow(clippy::excessive_precision)]
const RW_BHAT: [f64; 4] =
    [3.7810903145819369e-01, -9.6042292212423178e-02, 5.0000000000000000e-01, 2.1793326075422950e-01];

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

#[inline]
fn dot_b<const B: usize>(a: &[f64; B], b: &[f64; B]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn dense_eval<const N: usize>(d: &[[f64; N]; 5], theta: f64, out: &mut [f64; N]) {
    let t1 = 1.0 - theta;
    for i in 0..N {
        out[i] = d[0][i] + theta * (d[1][i] + t1 * (d[2][i] + theta * (d[3][i] + t1 * d[4][i])));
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

/// The block Jacobian of [`Method::RosenbrockW`] and its factorised iteration matrix.
struct StiffBlockState<const N: usize, const B: usize>
where
    nalgebra::Const<B>: BlockDim<B>,
{
    coords: [StiffCoordinate; B],
    /// ∂fₙ/∂(position_c) and ∂fₙ/∂(rate_c): row n, column c.
    row_q: [[f64; B]; N],
    row_v: [[f64; B]; N],
    /// Rows outside the block with a nonzero entry in some column, and how many.
    rows: [usize; N],
    n_rows: usize,
    in_block: [bool; N],
    /// The block's own rows of the rate equations: ∂(acceleration_r)/∂(position_c), ∂/∂(rate_c).
    aq: nalgebra::SMatrix<f64, B, B>,
    av: nalgebra::SMatrix<f64, B, B>,
    valid: bool,
    /// Accepted steps since the Jacobian was evaluated.
    age: u32,
    /// LU of I − γh·A_v − (γh)²·A_q for the step size `lu_h`.
    lu: Option<nalgebra::LU<f64, nalgebra::Const<B>, nalgebra::Const<B>>>,
    lu_h: f64,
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
        sys.absolute_tolerance(&mut atol);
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
            // err^(−α) err_old^β as one exp2 of logarithms, the old one kept: two `powf` a step
            // were 1.4% of a drop (glibc's pow carries a double-word logarithm).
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

    /// The block's Jacobian columns at (t, y) by forward differences against k1 = f(t, y).
    fn block_jacobian<S: HybridSystem<N, E, Modes = M>>(
        &mut self,
        sys: &mut S,
        b: &mut StiffBlockState<N, B>,
    ) {
        for c in 0..B {
            for rate in [false, true] {
                let i = if rate { b.coords[c].rate } else { b.coords[c].position };
                self.ytmp = self.y;
                self.ytmp[i] = self.y[i] + 1e-7 * self.y[i].abs().max(1e3 * self.atol[i]);
                let delta = self.ytmp[i] - self.y[i];
                sys.rhs(self.t, &self.ytmp, &self.modes, &mut self.k7);
                self.stats.rhs_evaluations += 1;
                let rows = if rate { &mut b.row_v } else { &mut b.row_q };
                for n in 0..N {
                    rows[n][c] = (self.k7[n] - self.k1[n]) / delta;
                }
            }
        }
        for r in 0..B {
            let ri = b.coords[r].rate;
            for c in 0..B {
                b.aq[(r, c)] = b.row_q[ri][c];
                b.av[(r, c)] = b.row_v[ri][c];
            }
        }
        b.n_rows = 0;
        for n in 0..N {
            if !b.in_block[n] && (0..B).any(|c| b.row_q[n][c] != 0.0 || b.row_v[n][c] != 0.0) {
                b.rows[b.n_rows] = n;
                b.n_rows += 1;
            }
        }
        self.stats.jacobians += 1;
        b.valid = true;
        b.age = 0;
        b.lu = None;
    }

    /// Solves W k = r + h A u in place, where `k` holds r and (hu_q, hu_v) is h·u on the block
    /// (W = I − γh·A, A nonzero in the block's columns only): the block by its reduced B × B
    /// system, then the other rows by substitution, both terms of A in one pass over them.
    /// False if W is singular.
    fn solve_w(
        b: &StiffBlockState<N, B>,
        gh: f64,
        k: &mut [f64; N],
        hu_q: &[f64; B],
        hu_v: &[f64; B],
    ) -> bool {
        let mut r_q = nalgebra::SVector::<f64, B>::zeros();
        let mut kv = nalgebra::SVector::<f64, B>::zeros();
        for c in 0..B {
            let ri = b.coords[c].rate;
            r_q[c] = k[b.coords[c].position] + hu_v[c];
            kv[c] = k[ri] + dot_b(&b.row_q[ri], hu_q) + dot_b(&b.row_v[ri], hu_v);
        }
        // Positions' rows are d(q)/dt = v exactly, so k_q = r_q + γh k_v, and
        // (I − γh A_v − (γh)² A_q) k_v = r_v + γh A_q r_q.
        kv += b.aq * r_q * gh;
        if !b.lu.as_ref().is_some_and(|lu| lu.solve_mut(&mut kv)) {
            return false;
        }
        let (mut w_q, mut w_v) = ([0.0; B], [0.0; B]);
        for c in 0..B {
            let kq = r_q[c] + gh * kv[c];
            k[b.coords[c].rate] = kv[c];
            k[b.coords[c].position] = kq;
            w_q[c] = hu_q[c] + gh * kq;
            w_v[c] = hu_v[c] + gh * kv[c];
        }
        for &n in &b.rows[..b.n_rows] {
            k[n] += dot_b(&b.row_q[n], &w_q) + dot_b(&b.row_v[n], &w_v);
        }
        true
    }

    /// One ROS34PW2 step. The stage increments K₁..K₄ live in `rk`, k6 holds each stage's
    /// derivative.
    fn try_step_rosenbrock<S: HybridSystem<N, E, Modes = M>>(
        &mut self,
        sys: &mut S,
        h: f64,
        b: &mut StiffBlockState<N, B>,
    ) -> f64 {
        if !b.valid {
            self.block_jacobian(sys, b);
        }
        let gh = RW_GAMMA * h;
        if b.lu.is_none() || b.lu_h != h {
            let w = nalgebra::SMatrix::<f64, B, B>::identity() - b.av * gh - b.aq * (gh * gh);
            b.lu = Some(w.lu());
            b.lu_h = h;
        }
        let t = self.t;
        let mut u_q = [0.0; B];
        let mut u_v = [0.0; B];
        for i in 0..4 {
            // The stage's argument and derivative.
            if i == 0 {
                self.k6 = self.k1;
            } else {
                self.ytmp = self.y;
                for (j, &a) in RW_ALPHA[i].iter().enumerate().take(i) {
                    if a != 0.0 {
                        for (yt, kj) in self.ytmp.iter_mut().zip(&self.rk[j]) {
                            *yt += a * kj;
                        }
                    }
                }
                let c: f64 = RW_ALPHA[i].iter().sum();
                sys.rhs(t + c * h, &self.ytmp, &self.modes, &mut self.k6);
                self.stats.rhs_evaluations += 1;
            }
            // K_i = W⁻¹ (h f + h A u) with u = Σ_j γ_ij K_j (A has the block's columns only).
            let (rk, k6) = (&mut self.rk, &self.k6);
            for c in 0..B {
                let (pq, pv) = (b.coords[c].position, b.coords[c].rate);
                let (mut q, mut v) = (0.0, 0.0);
                for (j, &g) in RW_GAMMA_OFF[i].iter().enumerate().take(i) {
                    q += g * rk[j][pq];
                    v += g * rk[j][pv];
                }
                u_q[c] = h * q;
                u_v[c] = h * v;
            }
            let k = &mut rk[i];
            for (kn, fn_) in k.iter_mut().zip(k6) {
                *kn = h * fn_;
            }
            if !Self::solve_w(b, gh, k, &u_q, &u_v) {
                return f64::INFINITY;
            }
        }
        // The error estimate, filtered through W⁻¹ on the block (as RADAU5 does, Hairer &
        // Wanner IV.8): the embedded solution is not L-stable (|R̂(∞)| ≈ 0.48), so unfiltered it
        // would count a race mode the main solution has already damped as error.
        let mut err_v = [0.0; N];
        for n in 0..N {
            let (mut y1, mut e) = (self.y[n], 0.0);
            for i in 0..4 {
                let k = self.rk[i][n];
                y1 += RW_B[i] * k;
                e += (RW_B[i] - RW_BHAT[i]) * k;
            }
            self.ynew[n] = y1;
            err_v[n] = e;
        }
        if !Self::solve_w(b, gh, &mut err_v, &[0.0; B], &[0.0; B]) {
            return f64::INFINITY;
        }
        let err = self.error_norm(|n| err_v[n]);
        if !self.accepts(err) {
            return err;
        }
        sys.rhs(t + h, &self.ynew, &self.modes, &mut self.k7);
        self.stats.rhs_evaluations += 1;
        self.hermite_dense_output(h);
        err
    }

    /// One Dormand–Prince trial step; fills ynew, k2..k7 and the dense output.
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

    /// Cubic Hermite dense output on (y, k₁) and (y_new, k₇), in the nested layout of
    /// `dense_eval` (its last coefficient zero).
    fn hermite_dense_output(&mut self, h: f64) {
        for i in 0..N {
            let dy = self.ynew[i] - self.y[i];
            let d2 = h * self.k1[i] - dy;
            self.dense[0][i] = self.y[i];
            self.dense[1][i] = dy;
            self.dense[2][i] = d2;
            self.dense[3][i] = dy - h * self.k7[i] - d2;
        }
        if self.dense_quartic {
            self.dense[4] = [0.0; N];
            self.dense_quartic = false;
        }
    }

    /// Kutta–Merson 4(3) (Merson 1957; Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4):
    /// c = (0, 1/3, 1/3, 1/2, 1); y₁ = y + h (k₁ + 4k₄ + k₅)/6; the error estimate is
    /// h (2k₁ − 9k₃ + 8k₄ − k₅)/30, one fifth of the difference to the order-3 solution
    /// y + h (k₁ − 3k₃ + 4k₄)/2 (the argument of k₅). Stability function
    /// 1 + z + z²/2 + z³/6 + z⁴/24 + z⁵/144. Stages k₂…k₅ here, plus k₇ = f(t + h, y₁) for the
    /// events and the dense output, which an accepted step hands on as the next k₁: five
    /// evaluations per accepted step, four per rejected one (k₇ only once the step is accepted).
    fn try_step_merson<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        let t = self.t;
        let y = &self.y;
        let m = self.modes;
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (1.0 / 3.0) * self.k1[i];
        }
        sys.rhs(t + h / 3.0, &self.ytmp, &m, &mut self.k2);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (1.0 / 6.0) * (self.k1[i] + self.k2[i]);
        }
        sys.rhs(t + h / 3.0, &self.ytmp, &m, &mut self.k3);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (0.125 * self.k1[i] + 0.375 * self.k3[i]);
        }
        sys.rhs(t + 0.5 * h, &self.ytmp, &m, &mut self.k4);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (0.5 * self.k1[i] - 1.5 * self.k3[i] + 2.0 * self.k4[i]);
        }
        sys.rhs(t + h, &self.ytmp, &m, &mut self.k5);
        for i in 0..N {
            self.ynew[i] = y[i] + h * (1.0 / 6.0) * (self.k1[i] + 4.0 * self.k4[i] + self.k5[i]);
        }
        self.stats.rhs_evaluations += 4;
        let err = self.error_norm(|i| {
            h * (1.0 / 30.0) * (2.0 * self.k1[i] - 9.0 * self.k3[i] + 8.0 * self.k4[i] - self.k5[i])
        });
        // The estimate needs no k₇: a rejected step is left after four evaluations.
        if self.accepts(err) {
            sys.rhs(t + h, &self.ynew, &m, &mut self.k7);
            self.stats.rhs_evaluations += 1;
            self.hermite_dense_output(h);
        }
        err
    }

    /// One ARK4(3)6L[2]SA step. Stage derivatives f₁..f₆ in k1..k6 (f₁ = f(t, y) from the
    /// last step); the implicit part of stage j is m·Y_j on each linear block, from the blocks'
    /// stage values kept in `ark_y`. With fE = f − fI, a stage is
    /// z = y + h Σ_{j<i} (aE_ij f_j + (aI_ij − aE_ij) fI_j), then (I − hγ m) Y_i = z on each block
    /// (Y_i = z elsewhere). Both tables share b and the embedded b̂.
    fn try_step_ark<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        let t = self.t;
        let m = self.modes;
        let nb = sys.linear_blocks(&m, &mut self.ark_blocks).min(MAX_LINEAR_BLOCKS);
        let blocks = self.ark_blocks;
        // Stage 1: Y₁ = y.
        for (k, bl) in blocks[..nb].iter().enumerate() {
            self.ark_y[0][k] = [self.y[bl.idx[0]], self.y[bl.idx[1]]];
        }
        let gh = h * ARK_GAMMA;
        // I − hγ m of each block and its determinant: the same for every stage and the filter.
        let mut w = [([[0.0; 2]; 2], 0.0); MAX_LINEAR_BLOCKS];
        for (wk, bl) in w.iter_mut().zip(&blocks[..nb]) {
            let a = [[1.0 - gh * bl.m[0][0], -gh * bl.m[0][1]], [-gh * bl.m[1][0], 1.0 - gh * bl.m[1][1]]];
            *wk = (a, a[0][0] * a[1][1] - a[0][1] * a[1][0]);
        }
        for i in 1..6 {
            // Explicit sums over the stages so far (fixed-length combinations, so that each is
            // one vectorised pass over the state).
            let ae = &ARK_AE[i];
            match i {
                1 => combine(&mut self.ytmp, &self.y, h, [ae[0]], [&self.k1]),
                2 => combine(&mut self.ytmp, &self.y, h, [ae[0], ae[1]], [&self.k1, &self.k2]),
                3 => {
                    combine(&mut self.ytmp, &self.y, h, [ae[0], ae[1], ae[2]], [&self.k1, &self.k2, &self.k3])
                }
                4 => combine(
                    &mut self.ytmp,
                    &self.y,
                    h,
                    [ae[0], ae[1], ae[2], ae[3]],
                    [&self.k1, &self.k2, &self.k3, &self.k4],
                ),
                _ => combine(
                    &mut self.ytmp,
                    &self.y,
                    h,
                    [ae[0], ae[1], ae[2], ae[3], ae[4]],
                    [&self.k1, &self.k2, &self.k3, &self.k4, &self.k5],
                ),
            }
            for (k, bl) in blocks[..nb].iter().enumerate() {
                // The implicit part's correction over the earlier stages, then the solve.
                let mut z = [self.ytmp[bl.idx[0]], self.ytmp[bl.idx[1]]];
                for j in 0..i {
                    let w = h * (ARK_AI[i][j] - ARK_AE[i][j]);
                    if w != 0.0 {
                        let yj = self.ark_y[j][k];
                        for r in 0..2 {
                            z[r] += w * (bl.m[r][0] * yj[0] + bl.m[r][1] * yj[1]);
                        }
                    }
                }
                let (a, det) = w[k];
                let yi = [(a[1][1] * z[0] - a[0][1] * z[1]) / det, (a[0][0] * z[1] - a[1][0] * z[0]) / det];
                self.ark_y[i][k] = yi;
                self.ytmp[bl.idx[0]] = yi[0];
                self.ytmp[bl.idx[1]] = yi[1];
            }
            let out = match i {
                1 => &mut self.k2,
                2 => &mut self.k3,
                3 => &mut self.k4,
                4 => &mut self.k5,
                _ => &mut self.k6,
            };
            sys.rhs(t + ARK_C[i] * h, &self.ytmp, &m, out);
        }
        self.stats.rhs_evaluations += 5;
        // b₂ = b̂₂ = 0: stage 2 enters neither.
        let (b, d) = (ARK_B, ARK_BHAT);
        let ks = [&self.k1, &self.k3, &self.k4, &self.k5, &self.k6];
        let hb = [b[0], b[2], b[3], b[4], b[5]].map(|v| h * v);
        let e = [b[0] - d[0], b[2] - d[2], b[3] - d[3], b[4] - d[4], b[5] - d[5]].map(|v| h * v);
        // The solution and the estimate in one pass over the stages.
        let mut est = [0.0; N];
        for n in 0..N {
            let (mut s, mut r) = (0.0, 0.0);
            for j in 0..5 {
                s += hb[j] * ks[j][n];
                r += e[j] * ks[j][n];
            }
            self.ynew[n] = self.y[n] + s;
            est[n] = r;
        }
        // The estimate filtered through (I − hγ m)⁻¹ on the blocks (Hairer & Wanner, *Solving
        // ODEs II*, IV.8): the embedding is not L-stable, so raw, its stiff components stay
        // O(1) however well the step resolves them, and the step would shrink for nothing.
        for (bl, &(a, det)) in blocks[..nb].iter().zip(&w) {
            let z = [est[bl.idx[0]], est[bl.idx[1]]];
            est[bl.idx[0]] = (a[1][1] * z[0] - a[0][1] * z[1]) / det;
            est[bl.idx[1]] = (a[0][0] * z[1] - a[1][0] * z[0]) / det;
        }
        let err = self.error_norm(|n| est[n]);
        if self.accepts(err) {
            sys.rhs(t + h, &self.ynew, &m, &mut self.k7);
            self.stats.rhs_evaluations += 1;
            self.hermite_dense_output(h);
        }
        err
    }

    fn try_step_dopri<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64) -> f64 {
        let t = self.t;
        let y = &self.y;
        let m = self.modes;
        for i in 0..N {
            self.ytmp[i] = y[i] + h * A21 * self.k1[i];
        }
        sys.rhs(t + C2 * h, &self.ytmp, &m, &mut self.k2);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (A31 * self.k1[i] + A32 * self.k2[i]);
        }
        sys.rhs(t + C3 * h, &self.ytmp, &m, &mut self.k3);
        for i in 0..N {
            self.ytmp[i] = y[i] + h * (A41 * self.k1[i] + A42 * self.k2[i] + A43 * self.k3[i]);
        }
        sys.rhs(t + C4 * h, &self.ytmp, &m, &mut self.k4);
        for i in 0..N {
            self.ytmp[i] =
                y[i] + h * (A51 * self.k1[i] + A52 * self.k2[i] + A53 * self.k3[i] + A54 * self.k4[i]);
        }
        sys.rhs(t + C5 * h, &self.ytmp, &m, &mut self.k5);
        for i in 0..N {
            self.ytmp[i] = y[i]
                + h * (A61 * self.k1[i]
                    + A62 * self.k2[i]
                    + A63 * self.k3[i]
                    + A64 * self.k4[i]
                    + A65 * self.k5[i]);
        }
        sys.rhs(t + h, &self.ytmp, &m, &mut self.k6);
        for i in 0..N {
            self.ynew[i] = y[i]
                + h * (A71 * self.k1[i]
                    + A73 * self.k3[i]
                    + A74 * self.k4[i]
                    + A75 * self.k5[i]
                    + A76 * self.k6[i]);
        }
        sys.rhs(t + h, &self.ynew, &m, &mut self.k7);
        self.stats.rhs_evaluations += 6;
        let err = self.error_norm(|i| {
            h * (E1 * self.k1[i]
                + E3 * self.k3[i]
                + E4 * self.k4[i]
                + E5 * self.k5[i]
                + E6 * self.k6[i]
                + E7 * self.k7[i])
        });
        if self.accepts(err) {
            self.dense_quartic = true;
            for i in 0..N {
                let dy = self.ynew[i] - y[i];
                let bspl = h * self.k1[i] - dy;
                self.dense[0][i] = y[i];
                self.dense[1][i] = dy;
                self.dense[2][i] = bspl;
                self.dense[3][i] = dy - h * self.k7[i] - bspl;
                self.dense[4][i] = h
                    * (D1 * self.k1[i]
                        + D3 * self.k3[i]
                        + D4 * self.k4[i]
                        + D5 * self.k5[i]
                        + D6 * self.k6[i]
                        + D7 * self.k7[i]);
            }
        }
        err
    }

    /// The dense-output solution at fraction θ ∈ [0, 1] of the last accepted step.
    pub fn interpolate(&self, theta: f64, out: &mut [f64; N]) {
        dense_eval(&self.dense, theta, out);
    }

    /// θ just past the crossing of event `i` within the last step (Illinois regula falsi on the
    /// dense output; returns the bracket end where the value is already negative).
    fn locate<S: HybridSystem<N, E, Modes = M>>(&mut self, sys: &mut S, h: f64, i: usize) -> f64 {
        let (mut a, mut b) = (0.0_f64, 1.0_f64);
        let (mut ga, mut gb) = (self.g0[i], self.g1[i]);
        let mut side = 0i32;
        let mut yq = [0.0; N];
        let mut dq = [0.0; N];
        let tol = (1e-13 / h.max(1e-300)).max(1e-12);
        for _ in 0..80 {
            if b - a <= tol {
                break;
            }
            let mut c = (a * gb - b * ga) / (gb - ga);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
            }
            self.interpolate(c, &mut yq);
            let tc = self.t + c * h;
            let gc = match sys.state_event_value(tc, &yq, &self.modes, i) {
                Some(g) => g,
                None => {
                    sys.rhs(tc, &yq, &self.modes, &mut dq);
                    self.stats.rhs_evaluations += 1;
                    self.stats.location_evaluations += 1;
                    sys.event_values(&self.modes, &mut self.gtmp);
                    self.gtmp[i]
                }
            };
            if gc < 0.0 {
                b = c;
                gb = gc;
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                ga = gc;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator with a wall at x = −0.5 (perfectly elastic bounce as an event).
    struct Bouncer {
        bounces: u32,
    }
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct NoModes;

    impl HybridSystem<2, 1> for Bouncer {
        type Modes = NoModes;
        fn rhs(&mut self, _t: f64, y: &[f64; 2], _m: &NoModes, dy: &mut [f64; 2]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
        fn event_values(&self, _m: &NoModes, _g: &mut [f64; 1]) {}
        fn handle_event(&mut self, _t: f64, _y: &[f64; 2], _m: &mut NoModes, _w: usize) {
            self.bounces += 1;
        }
        fn absolute_tolerance(&self, a: &mut [f64; 2]) {
            *a = [1e-12; 2];
        }
    }

    /// Two heavily damped coupled rates, the shape of the held film on an outer race:
    /// q′ = v, v′ = M v − K q + (cos 1000 t, 0), with M declared as a linear block. λ(M) ≈
    /// −9.0e5 and −3.0e5 1/s (complex pair off the axis for the cross terms).
    struct Damped;

    const DAMPED_M: [[f64; 2]; 2] = [[-1.0e6, 3.0e5], [-3.0e5, -2.0e5]];

    impl HybridSystem<4, 1> for Damped {
        type Modes = NoModes;
        fn rhs(&mut self, t: f64, y: &[f64; 4], _m: &NoModes, dy: &mut [f64; 4]) {
            let m = DAMPED_M;
            dy[0] = y[2];
            dy[1] = y[3];
            dy[2] = m[0][0] * y[2] + m[0][1] * y[3] - 1.0e4 * y[0] + (1000.0 * t).cos();
            dy[3] = m[1][0] * y[2] + m[1][1] * y[3] - 2.0e4 * y[1];
        }
        fn event_values(&self, _m: &NoModes, _g: &mut [f64; 1]) {}
        fn handle_event(&mut self, _t: f64, _y: &[f64; 4], _m: &mut NoModes, _w: usize) {}
        fn absolute_tolerance(&self, a: &mut [f64; 4]) {
            // Positions ≈ 1e-3, the rates on their slow manifold ≈ 1e-6: 1e-3 of each, as the
            // drop's tolerances are of its velocities.
            *a = [1e-9, 1e-9, 1e-9, 1e-9];
        }
        fn linear_blocks(&self, _m: &NoModes, b: &mut [LinearBlock; MAX_LINEAR_BLOCKS]) -> usize {
            b[0] = LinearBlock { idx: [2, 3], m: DAMPED_M };
            1
        }
    }

    fn damped_run(method: Method, fixed_step_s: f64, rtol: f64) -> Result<([f64; 4], u64), IntegrationError> {
        let tol = Tolerances { method, fixed_step_s, rtol, max_step_s: 1e-3, ..tol() };
        let mut s = Damped;
        let mut it: Integrator<4, 1, NoModes> =
            Integrator::new(&mut s, 0.0, [1e-3, -2e-3, 0.5, 0.1], NoModes, tol, 1e-7);
        it.advance_to(&mut s, 0.01, |_, _| {})?;
        Ok((it.y, it.stats.accepted_steps))
    }

    /// The IMEX pair on a stiff linear block: adaptive, it follows a fine explicit reference with
    /// under a quarter of the explicit method's steps (407 against 2,490); with fixed steps ten times beyond the
    /// explicit stability bound it stays stable and close, where Kutta–Merson diverges.
    #[test]
    fn imex_ark_solves_the_stiff_block_implicitly() {
        let (reference, _) = damped_run(Method::KuttaMerson4, 1e-8, 1e-10).unwrap();
        let scale = reference.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let close =
            |y: &[f64; 4], tol: f64| y.iter().zip(&reference).all(|(a, b)| (a - b).abs() <= tol * scale);
        let (ark, ark_steps) = damped_run(Method::ImexArk4, 0.0, 1e-6).unwrap();
        let (km, km_steps) = damped_run(Method::KuttaMerson4, 0.0, 1e-6).unwrap();
        eprintln!("ARK {ark_steps} steps {ark:?}, KM {km_steps} {km:?}, ref {reference:?}");
        assert!(close(&ark, 1e-6), "ARK {ark:?} vs {reference:?}");
        assert!(close(&km, 1e-6), "KM {km:?} vs {reference:?}");
        assert!(ark_steps * 4 < km_steps, "ARK {ark_steps} steps, Kutta–Merson {km_steps}");
        // hλ ≈ −10 on the stiffest mode.
        let (ark_fixed, _) = damped_run(Method::ImexArk4, 1e-5, 1e-6).unwrap();
        eprintln!("fixed ARK {ark_fixed:?}");
        assert!(close(&ark_fixed, 1e-3), "fixed ARK {ark_fixed:?} vs {reference:?}");
        let km_fixed = damped_run(Method::KuttaMerson4, 1e-5, 1e-6);
        assert!(km_fixed.map_or(true, |(y, _)| !close(&y, 1e-3)), "explicit fixed steps should not hold");
    }

    /// ARK4(3)6L[2]SA as tabulated: each table's rows sum to c, the pair (and each table, with
    /// the couplings) meets the order conditions to 4, the embedding to 3.
    #[test]
    fn ark_tables_satisfy_the_order_conditions() {
        let (ae, ai, b, d, c) = (ARK_AE, ARK_AI, ARK_B, ARK_BHAT, ARK_C);
        let eps = 1e-10;
        for i in 0..6 {
            assert!((ae[i].iter().sum::<f64>() - c[i]).abs() < eps, "explicit row {i}");
            assert!((ai[i].iter().sum::<f64>() - c[i]).abs() < eps, "implicit row {i}");
        }
        let dot = |w: &[f64; 6], v: &[f64; 6]| (0..6).map(|i| w[i] * v[i]).sum::<f64>();
        let mul = |a: &[[f64; 6]; 6], v: &[f64; 6]| -> [f64; 6] { std::array::from_fn(|i| dot(&a[i], v)) };
        let c2: [f64; 6] = std::array::from_fn(|i| c[i] * c[i]);
        let c3: [f64; 6] = std::array::from_fn(|i| c2[i] * c[i]);
        for (w, order) in [(&b, 4), (&d, 3)] {
            assert!((w.iter().sum::<f64>() - 1.0).abs() < eps);
            assert!((dot(w, &c) - 0.5).abs() < eps);
            if order < 3 {
                continue;
            }
            assert!((dot(w, &c2) - 1.0 / 3.0).abs() < eps);
            for x in [&ae, &ai] {
                assert!((dot(w, &mul(x, &c)) - 1.0 / 6.0).abs() < eps);
            }
            if order < 4 {
                continue;
            }
            assert!((dot(w, &c3) - 0.25).abs() < eps);
            for x in [&ae, &ai] {
                let xc = mul(x, &c);
                let cxc: [f64; 6] = std::array::from_fn(|i| c[i] * xc[i]);
                assert!((dot(w, &cxc) - 0.125).abs() < eps);
                assert!((dot(w, &mul(x, &c2)) - 1.0 / 12.0).abs() < eps);
                for y in [&ae, &ai] {
                    assert!((dot(w, &mul(x, &mul(y, &c))) - 1.0 / 24.0).abs() < eps);
                }
            }
        }
        // The embedding is a different (order-3) method, not the main one again.
        assert!((dot(&d, &c3) - 0.25).abs() > 1e-6);
    }

    fn tol() -> Tolerances {
        Tolerances {
            rtol: 1e-10,
            min_step_s: 1e-12,
            max_step_s: 0.1,
            max_events_per_instant: 10,
            method: Method::DormandPrince5,
            jacobian_max_age: 1,
            fixed_step_s: 0.0,
        }
    }

    /// Integrates the unit oscillator to 100 targets 0.137 s apart, asserting that each is landed
    /// on exactly and that x and v stay within `bound` of cos t and −sin t; returns the integrator.
    fn oscillator_landing_on_targets(tol: Tolerances, bound: f64) -> Integrator<2, 1, NoModes> {
        let mut s = Bouncer { bounces: 0 };
        let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 1e-3);
        for k in 1..=100 {
            let t = k as f64 * 0.137;
            it.advance_to(&mut s, t, |_, _| {}).unwrap();
            assert_eq!(it.t, t);
            assert!((it.y[0] - t.cos()).abs() < bound, "x at {t}");
            assert!((it.y[1] + t.sin()).abs() < bound, "v at {t}");
        }
        it
    }

    #[test]
    fn oscillator_matches_closed_form_and_lands_on_target() {
        oscillator_landing_on_targets(tol(), 1e-8);
    }

    #[test]
    fn dense_output_is_fourth_order_accurate() {
        let mut s = Bouncer { bounces: 0 };
        let tol = Tolerances {
            rtol: 1e-6,
            min_step_s: 1e-12,
            max_step_s: 0.2,
            max_events_per_instant: 10,
            method: Method::DormandPrince5,
            jacobian_max_age: 1,
            fixed_step_s: 0.0,
        };
        let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 0.2);
        // One step of 0.2 (error well inside tolerance); check the interpolant mid-step.
        let e = it.try_step(&mut s, 0.2);
        assert!(e <= 1.0);
        let mut y = [0.0; 2];
        for &th in &[0.25, 0.5, 0.75] {
            it.interpolate(th, &mut y);
            let t: f64 = th * 0.2;
            assert!((y[0] - t.cos()).abs() < 2e-7, "θ={th}: {} vs {}", y[0], t.cos());
            assert!((y[1] + t.sin()).abs() < 2e-7);
        }
    }

    /// A ball falling under unit gravity, with the event "height crosses zero" located.
    struct Falling {
        last: [f64; 2],
        /// Whether the event's value is offered from the state (`state_event_value`).
        state_only: bool,
    }
    impl HybridSystem<2, 1> for Falling {
        type Modes = bool;
        fn rhs(&mut self, _t: f64, y: &[f64; 2], _m: &bool, dy: &mut [f64; 2]) {
            self.last = *y;
            dy[0] = y[1];
            dy[1] = -1.0;
        }
        fn event_values(&self, m: &bool, g: &mut [f64; 1]) {
            g[0] = if *m { 1.0 } else { self.last[0] };
        }
        fn state_event_value(&self, _t: f64, y: &[f64; 2], m: &bool, _w: usize) -> Option<f64> {
            self.state_only.then_some(if *m { 1.0 } else { y[0] })
        }
        fn handle_event(&mut self, _t: f64, _y: &[f64; 2], m: &mut bool, _w: usize) {
            *m = true;
        }
        fn absolute_tolerance(&self, a: &mut [f64; 2]) {
            *a = [1e-12; 2];
        }
    }

    /// Both explicit methods: Dormand–Prince on its 4th-order dense output, Kutta–Merson on its
    /// cubic Hermite one.
    #[test]
    fn event_is_located_at_the_analytic_crossing() {
        for method in [Method::DormandPrince5, Method::KuttaMerson4] {
            let mut s = Falling { last: [0.0; 2], state_only: false };
            let tol = Tolerances { rtol: 1e-8, max_step_s: 0.5, method, ..tol() };
            let mut it: Integrator<2, 1, bool> = Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
            let mut event_t = None;
            it.advance_to(&mut s, 5.0, |v, sys: &mut Falling| {
                if event_t.is_none() && sys.last[0] <= 0.0 {
                    event_t = Some(v.t_end);
                }
            })
            .unwrap();
            assert!(it.modes);
            assert_eq!(it.stats.events, 1);
            // y = 2 − t²/2 = 0 at t = 2.
            let te = event_t.unwrap();
            assert!((te - 2.0).abs() < 1e-9, "{method:?}: event at {te}");
        }
    }

    /// An event value offered from the state is located at the same instant, bit for bit, as the
    /// one read after a right-hand-side evaluation, and its location evaluates nothing.
    #[test]
    fn state_event_values_locate_without_evaluations() {
        for method in [Method::DormandPrince5, Method::KuttaMerson4] {
            let run = |state_only: bool| {
                let mut s = Falling { last: [0.0; 2], state_only };
                let tol = Tolerances { rtol: 1e-8, max_step_s: 0.5, method, ..tol() };
                let mut it: Integrator<2, 1, bool> =
                    Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
                let mut ends = Vec::new();
                it.advance_to(&mut s, 5.0, |v, _: &mut Falling| ends.push(v.t_end)).unwrap();
                assert_eq!(it.stats.events, 1);
                (ends, it.y, it.stats)
            };
            let (t_rhs, y_rhs, st_rhs) = run(false);
            let (t_state, y_state, st_state) = run(true);
            // Every step end, the event's among them, and the final state.
            assert_eq!(t_rhs, t_state, "{method:?}");
            assert_eq!(y_rhs, y_state, "{method:?}");
            assert!(st_rhs.location_evaluations > 3, "{method:?}: {st_rhs:?}");
            assert_eq!(st_state.location_evaluations, 0, "{method:?}");
            assert_eq!(st_rhs.rhs_evaluations - st_state.rhs_evaluations, st_rhs.location_evaluations);
        }
    }

    /// A light, stiffly sprung and damped mass (x₂) on a heavy, softly sprung one (x₁), which a
    /// third mass (x₀) pulls through a soft spring: modes at ≈ 0.6 and 1.6 rad/s and ≈ −1e4
    /// rad/s. State [x₀, x₁, x₂, v₀, v₁, v₂]; the stiff block is x₁ and x₂ (every coordinate the
    /// stiff spring acts on), x₀ stays explicit.
    struct StiffChain;
    const M2: f64 = 1e-4;
    const K2: f64 = 1e4;
    const C2_DAMP: f64 = 2.0;
    impl HybridSystem<6, 1> for StiffChain {
        type Modes = NoModes;
        fn rhs(&mut self, _t: f64, y: &[f64; 6], _m: &NoModes, dy: &mut [f64; 6]) {
            let f2 = -K2 * (y[2] - y[1]) - C2_DAMP * (y[5] - y[4]);
            let f0 = -(y[0] - y[1]);
            dy[0] = y[3];
            dy[1] = y[4];
            dy[2] = y[5];
            dy[3] = f0;
            dy[4] = -y[1] - f0 - f2;
            dy[5] = f2 / M2;
        }
        fn event_values(&self, _m: &NoModes, _g: &mut [f64; 1]) {}
        fn handle_event(&mut self, _t: f64, _y: &[f64; 6], _m: &mut NoModes, _w: usize) {}
        fn absolute_tolerance(&self, a: &mut [f64; 6]) {
            *a = [1e-9; 6];
        }
        fn stiff_block(&self, block: &mut [StiffCoordinate]) -> bool {
            block[0] = StiffCoordinate { position: 1, rate: 4 };
            block[1] = StiffCoordinate { position: 2, rate: 5 };
            true
        }
    }

    fn stiff_chain_exact(t: f64, y0: [f64; 6]) -> nalgebra::Vector6<f64> {
        let mut a = nalgebra::Matrix6::<f64>::zeros();
        for i in 0..3 {
            a[(i, i + 3)] = 1.0;
        }
        // Rows of the accelerations, from the forces of `StiffChain::rhs`.
        a[(3, 0)] = -1.0;
        a[(3, 1)] = 1.0;
        a[(4, 0)] = 1.0;
        a[(4, 1)] = -2.0 - K2;
        a[(4, 2)] = K2;
        a[(4, 4)] = -C2_DAMP;
        a[(4, 5)] = C2_DAMP;
        a[(5, 1)] = K2 / M2;
        a[(5, 2)] = -K2 / M2;
        a[(5, 4)] = C2_DAMP / M2;
        a[(5, 5)] = -C2_DAMP / M2;
        (a * t).exp() * nalgebra::Vector6::from(y0)
    }

    #[test]
    fn rosenbrock_matches_the_exact_stiff_solution_in_far_fewer_steps_than_dopri() {
        let y0 = [0.0, 1.0, 0.5, 0.0, 0.0, 0.0];
        let run = |method| {
            let tol = Tolerances {
                rtol: 1e-6,
                min_step_s: 1e-12,
                max_step_s: 1.0,
                max_events_per_instant: 10,
                method,
                jacobian_max_age: 1000,
                fixed_step_s: 0.0,
            };
            let mut s = StiffChain;
            let mut it: Integrator<6, 1, NoModes, 2> = Integrator::new(&mut s, 0.0, y0, NoModes, tol, 1e-6);
            assert_eq!(it.method(), method);
            let mut worst = 0.0_f64;
            for k in 1..=10 {
                let t = k as f64;
                it.advance_to(&mut s, t, |_, _| {}).unwrap();
                let exact = stiff_chain_exact(t, y0);
                for i in 0..3 {
                    worst = worst.max((it.y[i] - exact[i]).abs());
                }
            }
            (worst, it.stats)
        };
        let (err_rw, st_rw) = run(Method::RosenbrockW);
        let (err_dp, st_dp) = run(Method::DormandPrince5);
        // Both converge to the matrix-exponential solution at the tolerance's level.
        assert!(err_rw < 2e-5, "Rosenbrock-W position error {err_rw:e}");
        assert!(err_dp < 2e-5, "Dormand–Prince position error {err_dp:e}");
        // The explicit method is held at |hλ| ≲ 3.3 by the 1e4 rad/s mode (≥ 3,000 steps for
        // 10 s); the linearly implicit one follows the slow mode only.
        assert!(st_dp.accepted_steps > 3000, "{st_dp:?}");
        assert!(st_rw.accepted_steps * 10 < st_dp.accepted_steps, "RW {st_rw:?} vs DP {st_dp:?}");
        // The Jacobian was held: far fewer evaluations than steps.
        assert!(st_rw.jacobians * 5 < st_rw.accepted_steps, "{st_rw:?}");
    }

    #[test]
    fn rosenbrock_locates_events_on_its_dense_output_and_a_blockless_system_falls_back() {
        struct FallingBlock(Falling);
        impl HybridSystem<2, 1> for FallingBlock {
            type Modes = bool;
            fn rhs(&mut self, t: f64, y: &[f64; 2], m: &bool, dy: &mut [f64; 2]) {
                self.0.rhs(t, y, m, dy)
            }
            fn event_values(&self, m: &bool, g: &mut [f64; 1]) {
                self.0.event_values(m, g)
            }
            fn handle_event(&mut self, t: f64, y: &[f64; 2], m: &mut bool, w: usize) {
                self.0.handle_event(t, y, m, w)
            }
            fn absolute_tolerance(&self, a: &mut [f64; 2]) {
                self.0.absolute_tolerance(a)
            }
            fn stiff_block(&self, block: &mut [StiffCoordinate]) -> bool {
                block[0] = StiffCoordinate { position: 0, rate: 1 };
                true
            }
        }
        let tol = Tolerances {
            rtol: 1e-8,
            min_step_s: 1e-12,
            max_step_s: 0.5,
            max_events_per_instant: 10,
            method: Method::RosenbrockW,
            jacobian_max_age: 8,
            fixed_step_s: 0.0,
        };
        let mut s = FallingBlock(Falling { last: [0.0; 2], state_only: false });
        let mut it: Integrator<2, 1, bool, 1> = Integrator::new(&mut s, 0.0, [2.0, 0.0], false, tol, 0.1);
        assert_eq!(it.method(), Method::RosenbrockW);
        let mut event_t = None;
        it.advance_to(&mut s, 5.0, |v, sys: &mut FallingBlock| {
            if event_t.is_none() && sys.0.last[0] <= 0.0 {
                event_t = Some(v.t_end);
            }
        })
        .unwrap();
        assert!(it.modes);
        // y = 2 − t²/2: the cubic Hermite interpolant is exact for it.
        let te = event_t.unwrap();
        assert!((te - 2.0).abs() < 1e-9, "event at {te}");
        assert!((it.y[0] - (2.0 - 12.5)).abs() < 1e-9);
        // Asking for Rosenbrock-W without a declared block integrates explicitly.
        let mut f = Falling { last: [0.0; 2], state_only: false };
        let it: Integrator<2, 1, bool, 1> = Integrator::new(&mut f, 0.0, [2.0, 0.0], false, tol, 0.1);
        assert_eq!(it.method(), Method::DormandPrince5);
    }

    #[test]
    fn kutta_merson_converges_at_fourth_order_and_lands_on_target() {
        let tol = Tolerances { method: Method::KuttaMerson4, ..tol() };
        // Merson's estimate tracks the propagated solution's own local error (≤ rtol per step)
        // and its global error grows with the number of steps: 1.04e-8 after 2.2 periods, where
        // Dormand–Prince's more conservative estimate keeps below 1e-8.
        let it = oscillator_landing_on_targets(tol, 3e-8);
        assert_eq!(it.method(), Method::KuttaMerson4);
        // Five evaluations per accepted step (k₁ is handed on from the previous step's end), four
        // per rejected one (no k₇), one to start.
        let st = it.stats;
        assert_eq!(st.rhs_evaluations, 5 * st.accepted_steps + 4 * st.rejected_steps + 1, "{st:?}");
        // Local error O(h⁵): halving the step divides one step's error by ≈ 32.
        let local = |h: f64| {
            let mut s = Bouncer { bounces: 0 };
            let mut it: Integrator<2, 1, NoModes> = Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, h);
            it.try_step(&mut s, h);
            (it.ynew[0] - h.cos()).hypot(it.ynew[1] + h.sin())
        };
        let ratio = local(0.2) / local(0.1);
        assert!((28.0..36.0).contains(&ratio), "error ratio {ratio}");
    }

    /// The reason for the method: on an undamped oscillator at h ω = 3, one Dormand–Prince step
    /// amplifies by |R(3i)| = 1.439 while Kutta–Merson's damps (|R(3i)| = 0.225), as their
    /// stability polynomials give.
    #[test]
    fn kutta_merson_is_stable_on_the_imaginary_axis_where_dormand_prince_is_not() {
        let amplification = |method| {
            let tol = Tolerances { method, max_step_s: 10.0, ..tol() };
            let mut s = Bouncer { bounces: 0 };
            let mut it: Integrator<2, 1, NoModes> =
                Integrator::new(&mut s, 0.0, [1.0, 0.0], NoModes, tol, 3.0);
            it.try_step(&mut s, 3.0);
            it.ynew[0].hypot(it.ynew[1])
        };
        let poly = |c: &[f64]| {
            // |Σ cₖ (3i)ᵏ|
            let (mut re, mut im, mut pr, mut pi) = (0.0, 0.0, 1.0, 0.0);
            for &ck in c {
                re += ck * pr;
                im += ck * pi;
                (pr, pi) = (-3.0 * pi, 3.0 * pr);
            }
            f64::hypot(re, im)
        };
        let km = amplification(Method::KuttaMerson4);
        let dp = amplification(Method::DormandPrince5);
        let r_km = poly(&[1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 144.0]);
        let r_dp = poly(&[1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 600.0]);
        assert!((km - r_km).abs() < 1e-12 && km < 1.0, "Kutta–Merson {km} vs {r_km}");
        assert!((dp - r_dp).abs() < 1e-12 && dp > 1.4, "Dormand–Prince {dp} vs {r_dp}");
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
            fn absolute_tolerance(&self, a: &mut [f64; 1]) {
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
