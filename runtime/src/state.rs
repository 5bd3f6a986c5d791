//! The elastic-joint state, the physical parameters of the simulation plant,
//! and reference jets.

use nalgebra::SVector;

/// State of the full model (1)-(3): x = (q, q', p, p', m), joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize> {
    /// Link positions q.
    pub q: SVector<f64, N>,
    /// Link velocities q'.
    pub qd: SVector<f64, N>,
    /// Motor positions p (through the gear).
    pub p: SVector<f64, N>,
    /// Motor velocities p'.
    pub pd: SVector<f64, N>,
    /// Motor torques m.
    pub m: SVector<f64, N>,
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

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        [&self.q, &self.qd, &self.p, &self.pd, &self.m]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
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
pub struct Reference<const N: usize> {
    /// r, r', r'', r''', r'''', r^(5).
    pub r: [SVector<f64, N>; 6],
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

/// The physical parameters of the simulation plant, perturbable at run time
/// without regenerating: per joint the mass properties of the body it moves
/// (after fixed-joint merging), its drive, and its link-side friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams<const N: usize> {
    /// Body mass (kg).
    pub mass: [f64; N],
    /// Body centre of mass in the joint frame (m).
    pub com: [[f64; 3]; N],
    /// Inertia about the COM in the joint frame: [ixx, iyy, izz, ixy, ixz, iyz].
    pub inertia: [[f64; 6]; N],
    /// K.
    pub stiffness: [f64; N],
    /// J.
    pub motor_inertia: [f64; N],
    /// D.
    pub motor_damping: [f64; N],
    /// T.
    pub time_constant: [f64; N],
    /// G.
    pub gain: [f64; N],
    /// Viscous link friction.
    pub viscous: [f64; N],
    /// Coulomb link friction level: torque `coulomb * tanh(q' / coulomb_velocity)`.
    pub coulomb: [f64; N],
    /// Velocity scale of the Coulomb smoothing (m/s or rad/s, > 0).
    pub coulomb_velocity: f64,
    /// Gravity in base coordinates.
    pub gravity: [f64; 3],
}

/// The exact-linearization terms of Section 3 at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms<const N: usize> {
    /// z3 = q''.
    pub qdd: SVector<f64, N>,
    /// z4 = q'''.
    pub q3: SVector<f64, N>,
    /// z5 = q''''.
    pub q4: SVector<f64, N>,
    /// a4 = q''' - M^-1 K p'.
    pub a4: SVector<f64, N>,
    /// a5 = q'''' - M^-1 K J^-1 m.
    pub a5: SVector<f64, N>,
    /// a6 = q^(5) at u = 0.
    pub a6: SVector<f64, N>,
    /// Bd = M^-1 K J^-1 T^-1 G (`bd[(i, j)]`).
    pub bd: nalgebra::SMatrix<f64, N, N>,
}
