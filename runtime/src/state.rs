//! The elastic-joint state, the physical parameters of the simulation plant,
//! and reference jets.

use nalgebra::SVector;

use crate::Real;

/// State of the full model (1)-(3): x = (q, q', p, p', m), joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize, T = f64> {
    /// Link positions q.
    pub q: SVector<T, N>,
    /// Link velocities q'.
    pub qd: SVector<T, N>,
    /// Motor positions p (through the gear).
    pub p: SVector<T, N>,
    /// Motor velocities p'.
    pub pd: SVector<T, N>,
    /// Motor torques m.
    pub m: SVector<T, N>,
}

impl<const N: usize, T: Real> State<N, T> {
    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        [&self.q, &self.qd, &self.p, &self.pd, &self.m]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    }
}

impl<const N: usize> State<N> {
    /// All zeros.
    pub fn zeros() -> Self {
        let z = SVector::zeros();
        State {
            q: z,
            qd: z,
            p: z,
            pd: z,
            m: z,
        }
    }

    /// self + h * d, entry by entry (for integrators).
    pub fn add_scaled(&self, h: f64, d: &Self) -> Self {
        State {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            p: self.p + d.p * h,
            pd: self.pd + d.pd * h,
            m: self.m + d.m * h,
        }
    }
}

/// The desired trajectory r(t) and its derivatives r' .. r^(5) at one
/// instant, joint order: `r[d]` is the d-th derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<const N: usize, T = f64> {
    /// r, r', r'', r''', r'''', r^(5).
    pub r: [SVector<T, N>; 6],
}

impl<const N: usize> Reference<N> {
    /// Hold still at `position`.
    pub fn hold(position: SVector<f64, N>) -> Self {
        let z = SVector::zeros();
        Reference {
            r: [position, z, z, z, z, z],
        }
    }
}

macro_rules! advanced {
    ($t:ty) => {
        impl<const N: usize> Reference<N, $t> {
            /// The reference `dt` later by its Taylor polynomial of degree 5:
            /// `r^(d)(t + dt) = sum_(j >= d) r^(j)(t) dt^(j-d) / (j-d)!`
            /// (exact for a quintic r; for a smooth one the error is of
            /// order r^(6) dt^(6-d)). [`Controller::step_reference`]s of
            /// modules with a computation delay feed forward the command
            /// for the instant it acts, `advanced(DELAY)`.
            ///
            /// [`Controller::step_reference`]: crate::IndependentController::step_reference
            #[must_use]
            pub fn advanced(&self, dt: $t) -> Self {
                let mut r = self.r;
                for (d, out) in r.iter_mut().enumerate() {
                    let mut acc = self.r[5];
                    for (j, rj) in self.r.iter().enumerate().take(5).skip(d).rev() {
                        acc = *rj + acc * (dt / (j - d + 1) as $t);
                    }
                    *out = acc;
                }
                Reference { r }
            }
        }
    };
}

advanced!(f64);
advanced!(f32);

/// The physical parameters of the simulation plant, perturbable at run time
/// without regenerating: per joint the mass properties of the body it moves
/// (after fixed-joint merging), its drive, and its link-side friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams<const N: usize, T = f64> {
    /// Body mass (kg).
    pub mass: [T; N],
    /// Body centre of mass in the joint frame (m).
    pub com: [[T; 3]; N],
    /// Inertia about the COM in the joint frame: [ixx, iyy, izz, ixy, ixz, iyz].
    pub inertia: [[T; 6]; N],
    /// K.
    pub stiffness: [T; N],
    /// J.
    pub motor_inertia: [T; N],
    /// D.
    pub motor_damping: [T; N],
    /// T.
    pub time_constant: [T; N],
    /// G.
    pub gain: [T; N],
    /// Viscous link friction.
    pub viscous: [T; N],
    /// Coulomb link friction level: torque `coulomb * tanh(q' / coulomb_velocity)`.
    pub coulomb: [T; N],
    /// Velocity scale of the Coulomb smoothing (m/s or rad/s, > 0).
    pub coulomb_velocity: T,
    /// Gravity in base coordinates.
    pub gravity: [T; 3],
}

/// The exact-linearization terms of Section 3 at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms<const N: usize, T = f64> {
    /// z3 = q''.
    pub qdd: SVector<T, N>,
    /// z4 = q'''.
    pub q3: SVector<T, N>,
    /// z5 = q''''.
    pub q4: SVector<T, N>,
    /// a4 = q''' - M^-1 K p'.
    pub a4: SVector<T, N>,
    /// a5 = q'''' - M^-1 K J^-1 m.
    pub a5: SVector<T, N>,
    /// a6 = q^(5) at u = 0.
    pub a6: SVector<T, N>,
    /// Bd = M^-1 K J^-1 T^-1 G (`bd[(i, j)]`).
    pub bd: nalgebra::SMatrix<T, N, N>,
}
