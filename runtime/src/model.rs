//! The traits each generated module implements, so binaries and tests can
//! run any robot generically.

use nalgebra::{SMatrix, SVector};

use crate::{Error, PlantParams, Reference, State, Terms};

/// Which per-axis controller of Sections 4 and 5 of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// Estimation and compensation of the nonlinearity: control (56) with the
    /// PI observer (25) and the reference observer (55).
    Independent,
    /// Reverse linearization (Section 4.1): the nonlinearity estimated in the
    /// matched channel and counteracted directly, u = -w^ + v.
    ReverseLinearization,
}

/// A sampled controller that sees only the measurement, in scalar `T`
/// (f64; f32 for the modules generated with `[emit] float = "f32"`).
pub trait IndependentController<const N: usize, T = f64> {
    /// Start from a measurement `y` with the reference at `r`, at the
    /// nominal static equilibrium the module documents.
    fn reset(&mut self, y: &SVector<T, N>, r: &SVector<T, N>) -> Result<(), Error>;
    /// One control period: the measurement at step k and the reference
    /// position r(k) in, the (saturated) command u(k) out. The observers are
    /// fed the applied u.
    fn step(&mut self, y: &SVector<T, N>, r: &SVector<T, N>) -> Result<SVector<T, N>, Error>;
    /// The command the drive actually applied in the last period (after a
    /// limiter outside the controller); the next step predicts with it.
    fn set_applied(&mut self, u: &SVector<T, N>) -> Result<(), Error>;
    /// A lost period: the drive held the last command and `step` did not
    /// run; the estimators predict one period ahead with the held command.
    fn lost_cycle(&mut self) -> Result<(), Error>;
    /// Start in reference mode (feedforward): the controller runs on the
    /// deviation from the nominal inverse dynamics along `reference`
    /// (r .. r^(5) at the first sample), from rest on it. Modules without
    /// the `feedforward` function (an f32 module that leaves it out) keep
    /// this default: [`Error::NotOffered`].
    fn reset_reference(
        &mut self,
        y: &SVector<T, N>,
        reference: &Reference<N, T>,
    ) -> Result<(), Error> {
        let _ = (y, reference);
        Err(Error::NotOffered)
    }
    /// One control period in reference mode: the measurement y(k) and the
    /// reference's derivatives r .. r^(5) at t_k in, u(k) = u_ff + the per-axis
    /// controller's command on the deviation out. Default:
    /// [`Error::NotOffered`] (see [`reset_reference`](Self::reset_reference)).
    fn step_reference(
        &mut self,
        y: &SVector<T, N>,
        reference: &Reference<N, T>,
    ) -> Result<SVector<T, N>, Error> {
        let _ = (y, reference);
        Err(Error::NotOffered)
    }
}

/// Everything a generated robot module offers, for generic code.
pub trait RobotModel<const N: usize> {
    /// The robot's name (the description's `name`).
    const NAME: &'static str;
    /// Joint names, joint order.
    const JOINTS: [&'static str; N];
    /// Whether a joint is prismatic (positions in m) rather than revolute (rad).
    const PRISMATIC: [bool; N];
    /// Controller sample time Ts (s).
    const SAMPLE_TIME: f64;
    /// The computation delay (s) the design was checked for: u(k) reaches
    /// the drive this long after y(k) was sampled.
    const DELAY: f64;
    /// |u| bounds of the drives (`f64::INFINITY` where none is given).
    const VOLTAGE_LIMIT: [f64; N];
    /// Whether each joint is measured on the motor side (y = p) instead of
    /// the link side (y = q).
    const MEASURED_MOTOR: [bool; N];
    /// The state estimator's gain per joint, `[state][signal]` (states q,
    /// q', p, p', m; signals as [`crate::Measurements`]; zero columns where
    /// a signal is not measured): see [`crate::StateEstimator`].
    const ESTIMATOR_GAIN: [[[f64; 4]; 5]; N];
    /// Gains k0..k4 of the tracking law (8) per joint.
    const TRACKING_GAINS: [[f64; 5]; N];
    /// How far past the instant u acts control (6) is evaluated (s): see
    /// [`crate::sim::lookahead_control`].
    const LOOKAHEAD: f64;
    /// Per joint, the flow of (8)'s error dynamics `e^(5) = -k e` over
    /// `LOOKAHEAD`, on (e, e', .., e^(4)).
    const LOOKAHEAD_FLOW: [[[f64; 5]; 5]; N];
    /// Operation counts (CasADi's way) of control (6), of (6)+(8), and of a6 alone.
    const OPS: Ops;
    /// The generated per-axis controller.
    type Controller: IndependentController<N>;

    /// The description's physical parameters.
    fn nominal_params() -> PlantParams<N>;
    /// The plant vector field x' = f(x, u) with runtime parameters (Coulomb
    /// friction smoothed by tanh, see [`PlantParams::coulomb_velocity`]).
    fn plant(params: &PlantParams<N>, x: &State<N>, u: &SVector<f64, N>)
    -> Result<State<N>, Error>;
    /// M(q) and h(q, q') of the controllers' model.
    fn dynamics(
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), Error>;
    /// Control (6): u = G^-1 T J K^-1 M(q) (v - a6).
    fn control(x: &State<N>, v: &SVector<f64, N>) -> Result<SVector<f64, N>, Error>;
    /// Control (6) with the tracking law (8).
    fn tracking_control(x: &State<N>, reference: &Reference<N>) -> Result<SVector<f64, N>, Error>;
    /// The nominal state x_ref and command u_ff along a reference r .. r^(5).
    fn feedforward(reference: &Reference<N>) -> Result<(State<N>, SVector<f64, N>), Error>;
    /// a6 and Bd of (5).
    fn a6_bd(x: &State<N>) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), Error>;
    /// All exact-linearization terms: q'', q''', q'''' (4c)-(4e), a4, a5, a6, Bd.
    fn terms(x: &State<N>) -> Result<Terms<N>, Error>;
    /// h(q, 0), the static torques of the controllers' model.
    fn gravity(q: &SVector<f64, N>) -> Result<SVector<f64, N>, Error>;
    /// A fresh per-axis controller of the given variant, or `None` where the
    /// variant is not offered for every axis.
    fn controller(variant: Variant) -> Option<Self::Controller>;
}

/// Operation counts of the generated control laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ops {
    /// Control (6) alone.
    pub control: usize,
    /// Control (6) with (8).
    pub control_full: usize,
    /// a6 alone.
    pub a6: usize,
    /// M(q) and h(q, q').
    pub dynamics: usize,
}

/// Generic code over every generated robot: the index module's `dispatch`
/// calls `visit` with the robot's model type.
pub trait RobotVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the robot's dimension and model type.
    fn visit<const N: usize, R: RobotModel<N>>(self) -> Self::Output;
}
