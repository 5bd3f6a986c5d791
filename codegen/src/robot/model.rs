//! The validated robot model: what the `robot` stage hands to `dynamics`.
//!
//! Everything here is plain data in SI units, already checked (finite numbers,
//! physical inertias, a tree rooted at the base, one drive per actuated joint)
//! and reduced: fixed and locked joints are merged into the body of their
//! nearest actuated ancestor, exactly (mass, COM, inertia), as Pinocchio's
//! reduced model does. Nothing here knows about symbols or code.

use std::path::PathBuf;

use crate::diagnostic::Diagnostic;

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3x3 matrix, row-major: `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];

/// A rigid transform of a child frame in its parent frame:
/// `p_parent = rotation * p_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation of the child frame in the parent frame (proper, orthonormal).
    pub rotation: Mat3,
    /// Origin of the child frame in parent coordinates.
    pub translation: Vec3,
}

impl Placement {
    /// The identity transform.
    pub const IDENTITY: Placement = Placement {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };
}

/// What a joint does to its child.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` by q (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along `axis` by q.
    Prismatic,
}

/// Mass properties of a rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass in kg (may be zero for a massless frame link).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vec3,
    /// Rotational inertia about the centre of mass, body axes (kg m^2),
    /// symmetric positive semi-definite.
    pub inertia: Mat3,
}

impl Inertia {
    /// A massless body.
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        com: [0.0; 3],
        inertia: [[0.0; 3]; 3],
    };
}

/// Which side of the elastic joint the position sensor is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Measured {
    /// y = q (link side; the default).
    #[default]
    Link,
    /// y = p (motor side, through the gear).
    Motor,
}

/// One sensor of a joint: a quantiser of `resolution` per count followed by
/// white noise of standard deviation `noise` (both in the signal's unit:
/// rad or m for positions, N m or N for torques; 0: ideal).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensor {
    /// Size of one count (>= 0; 0: not quantised).
    pub resolution: f64,
    /// Standard deviation of the additive noise (>= 0).
    pub noise: f64,
}

impl Sensor {
    /// The variance of the sensor's error as white noise: a uniform
    /// quantisation error, `resolution^2 / 12`, plus `noise^2` (the standard
    /// model of a quantiser whose input moves over many counts per period).
    pub fn variance(&self) -> f64 {
        self.resolution * self.resolution / 12.0 + self.noise * self.noise
    }
}

/// The signals of one joint that are measured (`None`: not measured).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensors {
    /// Link position q (a link-side encoder).
    pub link: Option<Sensor>,
    /// Motor position p referred to the link side (the motor encoder
    /// divided by the gear ratio).
    pub motor: Option<Sensor>,
    /// Joint torque K (p - q) (a torque sensor in the elastic element).
    pub torque: Option<Sensor>,
    /// Motor torque m (from the motor current).
    pub motor_torque: Option<Sensor>,
}

impl Sensors {
    /// True when no sensor is declared (the description has no
    /// `sensors` table for the joint).
    pub fn is_empty(&self) -> bool {
        self.link.is_none()
            && self.motor.is_none()
            && self.torque.is_none()
            && self.motor_torque.is_none()
    }

    /// The position sensor on `side`, if declared.
    pub fn position(&self, side: Measured) -> Option<Sensor> {
        match side {
            Measured::Link => self.link,
            Measured::Motor => self.motor,
        }
    }
}

/// Drive data of one joint: eqs (2), (3) of the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// K: joint stiffness (> 0).
    pub stiffness: f64,
    /// J: motor inertia reflected through the gear (> 0).
    pub motor_inertia: f64,
    /// D: motor damping (>= 0).
    pub motor_damping: f64,
    /// T: motor electrical time constant (> 0).
    pub time_constant: f64,
    /// G: motor gain (> 0).
    pub gain: f64,
    /// Optional bound on |u| used by the controllers.
    pub voltage_limit: Option<f64>,
    /// The position the per-axis observers use.
    pub measured: Measured,
    /// The joint's declared sensors (`[drive.NAME.sensors]`).
    pub sensors: Sensors,
}

/// Link-side friction of one joint, part of h(q, q').
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Friction {
    /// Viscous coefficient: torque `viscous * q'`.
    pub viscous: f64,
    /// Coulomb level: torque `coulomb * sign(q')` (not differentiable).
    pub coulomb: f64,
}

/// Joint range used for the workspace samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lower bound (rad or m).
    pub lower: f64,
    /// Upper bound (rad or m), `upper >= lower`.
    pub upper: f64,
}

/// One actuated joint of the reduced model and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name in the description.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Index (into [`Robot::joints`]) of the actuated joint whose body carries
    /// this joint; `None` when it hangs from the fixed base.
    pub parent: Option<usize>,
    /// The joint frame at q = 0 in the frame of the parent body (the parent's
    /// joint frame, or the base frame), fixed and locked joints in between
    /// already composed in.
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: Vec3,
    /// Range for the workspace samples (URDF `<limit>`, TOML `limits`, or the
    /// defaults +-pi rad / +-0.5 m).
    pub limits: Limits,
    /// Mass properties of everything the joint moves rigidly (its child link
    /// and all links merged into it), in the joint frame.
    pub body: Inertia,
    /// Name of the child link.
    pub link: String,
    /// Names of further links merged into this body (fixed or locked joints).
    pub merged_links: Vec<String>,
    /// Motor and gear.
    pub drive: Drive,
    /// Link-side friction.
    pub friction: Friction,
}

/// How the exact-linearization controller treats declared Coulomb friction
/// (DESIGN.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum CoulombMode {
    /// Generation stops with an error naming the joint (the default).
    #[default]
    Refuse,
    /// The controller's model leaves Coulomb friction out.
    Omit,
    /// The controller's model uses `coulomb * tanh(q' / epsilon)`.
    Tanh {
        /// Velocity scale of the smoothing (> 0).
        epsilon: f64,
    },
}

/// Where a setting came from, for messages of later stages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    /// The description file.
    pub file: PathBuf,
    /// Dotted TOML path of the field, e.g. `design.independent.joint.elbow.observer_poles`.
    pub field: String,
    /// 1-based line and column of the value, when known.
    pub position: Option<(u32, u32)>,
}

/// A setting with the place it was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting<T> {
    /// The value.
    pub value: T,
    /// Where it was written.
    pub at: Origin,
}

/// A pole set (DESIGN.md §4). The order comes from the key it is written under.
#[derive(Debug, Clone, PartialEq)]
pub enum PoleSpec {
    /// Butterworth pattern of the key's order and this radius (rad/s, > 0):
    /// `p_k = w exp(j(pi/2 + (2k-1) pi/(2N)))`, k = 1..N.
    Butterworth {
        /// Radius w.
        radius: f64,
    },
    /// Explicit poles `[re, im]`, conjugates paired, all in the open left half plane.
    List(Vec<[f64; 2]>),
}

/// How K_x of one axis is designed.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerSpec {
    /// Pole placement with these 5 poles.
    Place(PoleSpec),
    /// LQR with state weights `q` (diagonal, for [q q' p p' m]) and input weight `r`.
    Lqr {
        /// Diagonal of Q (>= 0).
        q: [f64; 5],
        /// R (> 0).
        r: f64,
    },
}

/// What the description says about one axis of the independent-joint design;
/// `None` means "use the documented default".
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AxisSettings {
    /// M0 of this axis; `None`: the mean of M_ii over the workspace samples.
    pub m0: Option<Setting<f64>>,
    /// K_x design.
    pub controller: Option<Setting<ControllerSpec>>,
    /// 6 poles of the PI observer.
    pub observer_poles: Option<Setting<PoleSpec>>,
    /// Instead of `observer_poles`: the PI observer as the steady-state
    /// Kalman filter of the joint's measured sensor, with this intensity of
    /// the coupling torque's random walk (`observer_kalman = {
    /// disturbance_noise = X }`, N m / sqrt(s), > 0).
    pub observer_kalman: Option<Setting<f64>>,
    /// 6 poles of the reference observer (55).
    pub reference_poles: Option<Setting<PoleSpec>>,
}

/// What to do when the coupled check finds an unstable design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CoupledCheckMode {
    /// An unstable coupled loop is an error (the default).
    #[default]
    Error,
    /// A loud warning instead.
    Warn,
}

/// `[design.exact_linearization]`, resolved per joint.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExactLinearizationSettings {
    /// Per joint (joint order): the 5 poles, joint override or global; `None`: default.
    pub poles: Vec<Option<Setting<PoleSpec>>>,
    /// Treatment of Coulomb friction.
    pub coulomb: CoulombMode,
    /// Where `coulomb` was written (None: default).
    pub coulomb_at: Option<Origin>,
    /// `estimator`: the process noise of the state estimator.
    pub estimator: EstimatorSettings,
    /// `lookahead`: how far past the instant the command acts control (6)
    /// is evaluated, as a fraction of the sample time (0 ..= 1; default
    /// 0): the flat state carried along the designed error dynamics
    /// (docs/design.md, "Lookahead").
    pub lookahead: f64,
    /// `robust = { J = [0.9, 1.1], .. }`: the box of changed plants the
    /// coupled check of exact linearization on the state estimator is
    /// repeated on (every corner, informational rows as the nominal one;
    /// the same factors as `[design.independent] robust`).
    pub robust: Option<Setting<Vec<(VaryFactor, f64, f64)>>>,
}

/// `[design.exact_linearization] estimator = { .. }`: the intensities of
/// the white disturbance torques the state estimator assumes (N m sqrt(s),
/// or N sqrt(s) on prismatic joints), every joint alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings {
    /// On the link (`link_torque_noise`, > 0; default
    /// [`DEFAULT_LINK_TORQUE_NOISE`]).
    pub link_torque_noise: f64,
    /// On the motor (`motor_torque_noise`, > 0; default
    /// [`DEFAULT_MOTOR_TORQUE_NOISE`]).
    pub motor_torque_noise: f64,
}

/// Default of `estimator.link_torque_noise` (N m sqrt(s)).
pub const DEFAULT_LINK_TORQUE_NOISE: f64 = 1.0;
/// Default of `estimator.motor_torque_noise` (N m sqrt(s)).
pub const DEFAULT_MOTOR_TORQUE_NOISE: f64 = 1.0;

impl Default for EstimatorSettings {
    fn default() -> Self {
        EstimatorSettings {
            link_torque_noise: DEFAULT_LINK_TORQUE_NOISE,
            motor_torque_noise: DEFAULT_MOTOR_TORQUE_NOISE,
        }
    }
}

/// Where K_x and the regulator equations (36)-(40) are solved
/// (`[design.independent] controller_domain`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ControllerDomain {
    /// On the continuous model (49), as in the paper; the sampled
    /// controller then runs the continuous gains at Ts (the default).
    #[default]
    Continuous,
    /// On the zero-order-hold model of (49) at the sample time: the
    /// sampled loop has exactly the requested poles `exp(s Ts)` and the
    /// regulator equations hold at the sampling instants.
    Discrete,
}

/// `[design.independent]`, resolved per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct IndependentSettings {
    /// Per joint (joint order): global settings with the joint's overrides applied.
    pub axes: Vec<AxisSettings>,
    /// Where every axis's K_x and regulator equations are solved.
    pub controller_domain: ControllerDomain,
    /// `robust = { J = [0.9, 1.1], payload = [1.0, 1.5], .. }`: the box of
    /// changed plants (factor, lo, hi) on whose every corner the coupled
    /// check also closes the nominal controllers; `None`: nominal only.
    pub robust: Option<Setting<Vec<(VaryFactor, f64, f64)>>>,
    /// Error or warning on an unstable coupled loop.
    pub coupled_check: CoupledCheckMode,
    /// The largest RMS of u_i caused by the declared sensor noise, as a
    /// fraction of the joint's `voltage_limit` (> 0; default
    /// [`DEFAULT_MAX_U_NOISE`]). `tune` keeps every axis within it and
    /// `check` reports it, on joints that declare both.
    pub max_u_noise: f64,
}

/// The default of `[design.independent] max_u_noise`: 2 % of the voltage
/// limit.
pub const DEFAULT_MAX_U_NOISE: f64 = 0.02;

impl Default for IndependentSettings {
    /// No axes, the defaults of every key.
    fn default() -> Self {
        IndependentSettings {
            axes: Vec::new(),
            controller_domain: ControllerDomain::Continuous,
            robust: None,
            coupled_check: CoupledCheckMode::Error,
            max_u_noise: DEFAULT_MAX_U_NOISE,
        }
    }
}

/// `[design]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSettings {
    /// Controller sample time Ts in s (> 0; default 0.001).
    pub sample_time: f64,
    /// Where `sample_time` was written (None: default).
    pub sample_time_at: Option<Origin>,
    /// Computation delay in s between sampling y(k) and applying u(k)
    /// (0 <= delay <= sample_time; default 0: u(k) applied at the sampling
    /// instant, the paper's and the reference data's assumption).
    pub delay: f64,
    /// Where `delay` was written (None: default).
    pub delay_at: Option<Origin>,
    /// `[design.exact_linearization]`.
    pub exact_linearization: ExactLinearizationSettings,
    /// `[design.independent]`.
    pub independent: IndependentSettings,
}

/// `[emit] float`: the floating-point type of the emitted code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Float {
    /// Double precision (the default).
    #[default]
    F64,
    /// Single precision (microcontrollers with a single-precision FPU).
    F32,
}

impl Float {
    /// The description's spelling (`"f64"`, `"f32"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Float::F64 => "f64",
            Float::F32 => "f32",
        }
    }
}

/// `[emit]`: how the module is written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmitSettings {
    /// The floating-point type (`float = "f64" | "f32"`, default f64).
    pub float: Float,
}

/// A validated, reduced robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// `name`: a lowercase identifier equal to the file stem.
    pub name: String,
    /// The description file as given (used in messages and the generated header).
    pub description: PathBuf,
    /// Every file read to build the model (the TOML, the URDF it imports).
    pub inputs: Vec<PathBuf>,
    /// Gravity vector in base coordinates (m/s^2).
    pub gravity: Vec3,
    /// The actuated joints in DESIGN.md §2 order (the `actuated` list, else
    /// file order). A joint's parent may come later in this order.
    pub joints: Vec<Joint>,
    /// `[design]` settings.
    pub design: DesignSettings,
    /// `[emit]` settings.
    pub emit: EmitSettings,
    /// Things the importer did not use (never silently dropped).
    pub warnings: Vec<Diagnostic>,
}

/// Factors a changed plant multiplies the nominal one by (1 = unchanged):
/// the last joint's body (mass and inertia about the COM), and on every
/// joint the drive stiffness K, motor inertia J, gain G and time constant
/// T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantChange {
    /// The last body's mass and inertia.
    pub payload: f64,
    /// K.
    pub stiffness: f64,
    /// J.
    pub motor_inertia: f64,
    /// G.
    pub gain: f64,
    /// T.
    pub time_constant: f64,
}

impl PlantChange {
    /// No change.
    pub const NONE: PlantChange = PlantChange {
        payload: 1.0,
        stiffness: 1.0,
        motor_inertia: 1.0,
        gain: 1.0,
        time_constant: 1.0,
    };
}

/// The range a factor of a changed plant may take (`robust`, `tune
/// --payload`, `--stiffness`, `--vary`): a plant a thousand times lighter
/// or heavier is not a tolerance.
pub const PLANT_FACTOR_RANGE: (f64, f64) = (1e-3, 1e3);

/// A factor of a box of changed plants (`tune --vary`, `[design.independent]
/// robust`): what it scales, by its name there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VaryFactor {
    /// `J`: every motor inertia.
    MotorInertia,
    /// `G`: every drive gain.
    Gain,
    /// `T`: every drive time constant.
    TimeConstant,
    /// `K`: every joint stiffness.
    Stiffness,
    /// `payload`: the last body's mass and inertia.
    Payload,
}

impl VaryFactor {
    /// Every factor, in the order their names are listed.
    pub const ALL: [VaryFactor; 5] = [
        VaryFactor::MotorInertia,
        VaryFactor::Gain,
        VaryFactor::TimeConstant,
        VaryFactor::Stiffness,
        VaryFactor::Payload,
    ];

    /// The name `--vary` and `robust` take.
    pub fn name(self) -> &'static str {
        match self {
            VaryFactor::MotorInertia => "J",
            VaryFactor::Gain => "G",
            VaryFactor::TimeConstant => "T",
            VaryFactor::Stiffness => "K",
            VaryFactor::Payload => "payload",
        }
    }

    /// Sets this factor of `change` to `value`.
    pub fn apply(self, change: &mut PlantChange, value: f64) {
        match self {
            VaryFactor::MotorInertia => change.motor_inertia = value,
            VaryFactor::Gain => change.gain = value,
            VaryFactor::TimeConstant => change.time_constant = value,
            VaryFactor::Stiffness => change.stiffness = value,
            VaryFactor::Payload => change.payload = value,
        }
    }
}

impl Robot {
    /// Number of actuated joints n.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The same robot with a changed plant, as the closed-loop scenarios
    /// change it (docs/scenarios.md): the last joint's body (in joint
    /// order) a uniformly denser body, mass and inertia about the COM
    /// times `payload_scale`, the COM kept; every drive stiffness K times
    /// `stiffness_scale`. Used by `jointgen tune --payload/--stiffness` to
    /// tune for plants other than the nominal one; the design settings are
    /// kept.
    pub fn with_changed_plant(&self, payload_scale: f64, stiffness_scale: f64) -> Robot {
        self.with_plant_change(&PlantChange {
            payload: payload_scale,
            stiffness: stiffness_scale,
            ..PlantChange::NONE
        })
    }

    /// The same robot with every factor of `change` applied: the payload
    /// as [`Robot::with_changed_plant`] applies it, each drive factor to
    /// that quantity of every joint at once (`jointgen tune --vary`).
    pub fn with_plant_change(&self, change: &PlantChange) -> Robot {
        let mut r = self.clone();
        if let Some(last) = r.joints.last_mut() {
            last.body.mass *= change.payload;
            for row in &mut last.body.inertia {
                for x in row {
                    *x *= change.payload;
                }
            }
        }
        for j in &mut r.joints {
            j.drive.stiffness *= change.stiffness;
            j.drive.motor_inertia *= change.motor_inertia;
            j.drive.gain *= change.gain;
            j.drive.time_constant *= change.time_constant;
        }
        r
    }

    /// Joint indices ordered so that every parent precedes its children
    /// (stable: keeps joint order where the tree allows).
    pub fn topological_order(&self) -> Vec<usize> {
        let n = self.joints.len();
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let before = order.len();
            for (i, joint) in self.joints.iter().enumerate() {
                if !done[i] && joint.parent.is_none_or(|p| done[p]) {
                    done[i] = true;
                    order.push(i);
                }
            }
            // Validation guarantees a tree; never loop forever on a bad model.
            if order.len() == before {
                break;
            }
        }
        order
    }
}
