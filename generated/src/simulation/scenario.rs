//! Scenario files (`robots/scenarios/ROBOT/NAME.toml`): the experiment a
//! closed-loop run performs — trajectory, duration, how the simulated plant
//! differs from the description, measurement noise, integration step. Never
//! the controller: that is what jointgen generated from the robot's
//! description. The schema is documented in docs/scenarios.md; unknown keys
//! are errors, and so is a scenario that does not fit the robot it is run on.

use std::format;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use serde::Deserialize;

use crate::runtime::PlantParams;
use crate::runtime::trajectory::Move;

use super::SimError;

/// RK4 steps per control period when the scenario gives none.
pub const DEFAULT_SUBSTEPS: usize = 10;
/// The |r - q| (rad, or m for prismatic joints) above which a run counts as
/// diverged, when the scenario gives none.
pub const DEFAULT_DIVERGENCE_ERROR: f64 = 10.0;

/// One scenario file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What the experiment shows (free text).
    #[serde(default)]
    pub description: String,
    /// The robot's joints in its joint order: every per-joint array below
    /// follows this order, and it must equal the robot's.
    pub joints: Vec<String>,
    /// Simulated time (s).
    pub duration: f64,
    /// One rest-to-rest move per joint.
    pub trajectory: Trajectory,
    /// How the simulated plant differs from the description.
    #[serde(default)]
    pub plant: Plant,
    /// Measurement noise of the independent-joint controllers.
    #[serde(default)]
    pub noise: Noise,
    /// What the sensors and the loop's timing are.
    #[serde(default)]
    pub sensors: Sensors,
    /// Integration and divergence settings.
    #[serde(default)]
    pub simulation: Integration,
}

/// `[trajectory]`: per joint r(t) = from + (to - from) s((t - start) / move_time)
/// with the runtime's degree-11 smoothstep s (C^5, derivatives 1..5 zero at
/// both ends), held at `from` before and at `to` after the move.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Start positions (rad or m); the run starts at rest here.
    pub from: Vec<f64>,
    /// End positions.
    pub to: Vec<f64>,
    /// Start time of each move (s); default 0.
    #[serde(default)]
    pub start: Option<Vec<f64>>,
    /// Duration of each move (s, > 0).
    pub move_time: Vec<f64>,
}

/// `[plant]`: the real robot. Every field is optional; absent means "as
/// the description says".
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plant {
    /// Per joint: mass and inertia (about the COM) of the body the joint
    /// moves are multiplied by this, COM unchanged (a uniformly denser body;
    /// `1.5` on the last joint is a +50 % payload).
    pub mass_scale: Option<Vec<f64>>,
    /// Per joint: the joint stiffness K is multiplied by this.
    pub stiffness_scale: Option<Vec<f64>>,
    /// Per joint: the motor inertia J is multiplied by this.
    pub motor_inertia_scale: Option<Vec<f64>>,
    /// Per joint: the motor-side damping D is multiplied by this (>= 0).
    pub motor_damping_scale: Option<Vec<f64>>,
    /// Per joint: the drive's time constant T is multiplied by this.
    pub time_constant_scale: Option<Vec<f64>>,
    /// Per joint: the drive's gain G (torque per volt) is multiplied by this.
    pub gain_scale: Option<Vec<f64>>,
    /// Per joint: link-side Coulomb friction level (N m, or N for prismatic
    /// joints), replacing the description's; the torque is
    /// `coulomb * tanh(q' / coulomb_velocity)`.
    pub coulomb: Option<Vec<f64>>,
    /// The tanh velocity scale of the Coulomb friction (rad/s or m/s, > 0);
    /// default: the description's smoothing where it chose one, else 1e-3
    /// (the reference study's `tanh(q' / 1e-3)`).
    pub coulomb_velocity: Option<f64>,
    /// Per joint: link-side viscous friction (N m s/rad or N s/m), replacing
    /// the description's.
    pub viscous: Option<Vec<f64>>,
}

/// One `[plant]` drive-data scale as [`Scenario::fit`] applies it: the key,
/// the scenario's values, whether zero is allowed, the parameters scaled.
type DriveScale<'a, const N: usize> = (&'static str, &'a Option<Vec<f64>>, bool, &'a mut [f64; N]);

/// `[noise]`: Gaussian noise on the measurement y (q, or p on motor-side
/// joints) of the independent-joint controllers.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    /// Standard deviation (rad or m); default 0.
    #[serde(default)]
    pub position: f64,
    /// Seed of the generator; default 1.
    pub seed: Option<u64>,
}

/// `[sensors]`: encoder resolutions, the loop's computation delay and lost
/// periods. Every field is optional; absent means ideal.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Per joint: rad (or m) per count of the link-side encoder; the
    /// measured q is rounded to a multiple of it. Absent: not quantised.
    pub link_resolution: Option<Vec<f64>>,
    /// Per joint: the motor encoder's resolution referred to the link side.
    pub motor_resolution: Option<Vec<f64>>,
    /// Per joint: N m per count of a joint-torque sensor. Validated and
    /// reported; no generated controller reads a torque sensor yet.
    pub torque_resolution: Option<Vec<f64>>,
    /// The plant's true computation delay (s, 0 <= delay <= Ts): u(k) reaches
    /// the drive at t_k + delay, u(k-1) is held until then. Default: the
    /// description's `[design] delay`.
    pub delay: Option<f64>,
    /// Every Nth control period is lost (N >= 2): the controller does not run,
    /// the drive holds the last command. Absent: none.
    pub drop_every: Option<usize>,
}

/// `[simulation]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Integration {
    /// RK4 steps per control period (the step is raised where the stiffness
    /// bound of the plant asks for more, see docs/scenarios.md).
    pub substeps: Option<usize>,
    /// |r - q| above which a run counts as diverged (rad or m).
    pub divergence_error: Option<f64>,
}

/// The robot's loop timing a scenario is fitted to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Ts (s).
    pub sample_time: f64,
    /// The description's `[design] delay` (s).
    pub delay: f64,
}

/// A scenario checked against one robot: fixed-size data, ready to run.
#[derive(Debug, Clone)]
pub struct Fitted<const N: usize> {
    /// Simulated time (s).
    pub duration: f64,
    /// The reference moves.
    pub moves: [Move; N],
    /// The simulated plant's parameters.
    pub params: PlantParams<N>,
    /// Standard deviation of the measurement noise.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Per joint link-encoder resolution (0: not quantised).
    pub link_resolution: [f64; N],
    /// Per joint motor-encoder resolution, link side (0: not quantised).
    pub motor_resolution: [f64; N],
    /// Per joint joint-torque-sensor resolution (0: none declared).
    pub torque_resolution: [f64; N],
    /// The plant's computation delay (s).
    pub delay: f64,
    /// Every Nth period lost, if any.
    pub drop_every: Option<usize>,
    /// Requested RK4 steps per control period.
    pub substeps: usize,
    /// Divergence bound.
    pub divergence_error: f64,
    /// Exact linearization reads the state estimator (fed the quantised,
    /// noisy measurements) instead of the exact state: the scenario
    /// quantises an encoder or adds noise. Kept in the noise-free rerun.
    pub estimate_state: bool,
}

impl Scenario {
    /// Read and parse a scenario file (syntax and unknown keys only; fitting
    /// a robot is [`Scenario::fit`]).
    pub fn load(path: &Path) -> Result<Scenario, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Scenario::parse(&text, &path.display().to_string())
    }

    /// Parse scenario text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, SimError> {
        toml::from_str(text).map_err(|e| SimError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// Check the scenario against a robot (joint names and order, array
    /// lengths, value ranges) and apply the plant perturbations to the
    /// robot's nominal parameters.
    pub fn fit<const N: usize>(
        &self,
        origin: &str,
        robot: &str,
        joints: &[&str; N],
        nominal: &PlantParams<N>,
        timing: Timing,
    ) -> Result<Fitted<N>, SimError> {
        let bad = |message: String| SimError::Invalid {
            path: origin.to_string(),
            message,
        };
        if self.joints.len() != N || self.joints.iter().zip(joints).any(|(a, b)| a != b) {
            let unknown: Vec<&str> = self
                .joints
                .iter()
                .map(String::as_str)
                .filter(|j| !joints.contains(j))
                .collect();
            let detail = if unknown.is_empty() {
                String::new()
            } else {
                format!(" (not joints of `{robot}`: {})", unknown.join(", "))
            };
            return Err(bad(format!(
                "`joints`: the scenario is for [{}]{detail}, but robot `{robot}` has {N} joint(s) [{}] in this order",
                self.joints.join(", "),
                joints.join(", ")
            )));
        }
        let array = |field: &str, v: &[f64]| -> Result<[f64; N], SimError> {
            if v.len() != N {
                return Err(bad(format!(
                    "`{field}`: {} value(s) for {N} joint(s)",
                    v.len()
                )));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(bad(format!("`{field}`: {x} is not a finite number")));
            }
            let mut out = [0.0; N];
            out.copy_from_slice(v);
            Ok(out)
        };
        let positive = |field: &str, v: &[f64; N], allow_zero: bool| -> Result<(), SimError> {
            for (j, x) in joints.iter().zip(v) {
                if *x < 0.0 || (!allow_zero && *x == 0.0) {
                    let want = if allow_zero { ">= 0" } else { "> 0" };
                    return Err(bad(format!(
                        "`{field}`: joint `{j}`: must be {want}, found {x}"
                    )));
                }
            }
            Ok(())
        };
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(bad(format!(
                "`duration`: must be > 0 s, found {}",
                self.duration
            )));
        }
        let tr = &self.trajectory;
        let from = array("trajectory.from", &tr.from)?;
        let to = array("trajectory.to", &tr.to)?;
        let move_time = array("trajectory.move_time", &tr.move_time)?;
        positive("trajectory.move_time", &move_time, false)?;
        let start = match &tr.start {
            Some(s) => array("trajectory.start", s)?,
            None => [0.0; N],
        };
        positive("trajectory.start", &start, true)?;
        let mut moves = [Move {
            start: 0.0,
            duration: 1.0,
            from: 0.0,
            to: 0.0,
        }; N];
        for i in 0..N {
            if start[i] + move_time[i] > self.duration {
                return Err(bad(format!(
                    "`trajectory`: the move of joint `{}` ends at {} s, after `duration` = {} s",
                    joints[i],
                    start[i] + move_time[i],
                    self.duration
                )));
            }
            moves[i] = Move {
                start: start[i],
                duration: move_time[i],
                from: from[i],
                to: to[i],
            };
        }

        let mut params = *nominal;
        let pl = &self.plant;
        if let Some(s) = &pl.mass_scale {
            let s = array("plant.mass_scale", s)?;
            positive("plant.mass_scale", &s, false)?;
            for ((m, inertia), k) in params.mass.iter_mut().zip(&mut params.inertia).zip(s) {
                *m *= k;
                for c in inertia {
                    *c *= k;
                }
            }
        }
        if let Some(s) = &pl.stiffness_scale {
            let s = array("plant.stiffness_scale", s)?;
            positive("plant.stiffness_scale", &s, false)?;
            for (k, f) in params.stiffness.iter_mut().zip(s) {
                *k *= f;
            }
        }
        // the drive data a real arm knows to about +-10 %: each scale
        // multiplies that joint's nominal value (zero allowed for damping
        // alone: an undamped motor is a plant, a zero inertia, time
        // constant or gain is not)
        let drive_scales: [DriveScale<'_, N>; 4] = [
            (
                "plant.motor_inertia_scale",
                &pl.motor_inertia_scale,
                false,
                &mut params.motor_inertia,
            ),
            (
                "plant.motor_damping_scale",
                &pl.motor_damping_scale,
                true,
                &mut params.motor_damping,
            ),
            (
                "plant.time_constant_scale",
                &pl.time_constant_scale,
                false,
                &mut params.time_constant,
            ),
            ("plant.gain_scale", &pl.gain_scale, false, &mut params.gain),
        ];
        for (key, scale, zero_ok, values) in drive_scales {
            if let Some(s) = scale {
                let s = array(key, s)?;
                positive(key, &s, zero_ok)?;
                for (v, f) in values.iter_mut().zip(s) {
                    *v *= f;
                }
            }
        }
        if let Some(c) = &pl.coulomb {
            let c = array("plant.coulomb", c)?;
            positive("plant.coulomb", &c, true)?;
            params.coulomb = c;
        }
        if let Some(v) = &pl.viscous {
            let v = array("plant.viscous", v)?;
            positive("plant.viscous", &v, true)?;
            params.viscous = v;
        }
        params.coulomb_velocity = match pl.coulomb_velocity {
            Some(v) if v.is_finite() && v > 0.0 => v,
            Some(v) => {
                return Err(bad(format!(
                    "`plant.coulomb_velocity`: must be > 0, found {v}"
                )));
            }
            // the description's smoothing where it chose one, else 1e-3
            None => params.coulomb_velocity,
        };

        let noise = self.noise.position;
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(bad(format!(
                "`noise.position`: must be >= 0, found {noise}"
            )));
        }
        let substeps = self.simulation.substeps.unwrap_or(DEFAULT_SUBSTEPS);
        if substeps == 0 {
            return Err(bad("`simulation.substeps`: must be >= 1".to_string()));
        }
        let divergence_error = self
            .simulation
            .divergence_error
            .unwrap_or(DEFAULT_DIVERGENCE_ERROR);
        if !(divergence_error.is_finite() && divergence_error > 0.0) {
            return Err(bad(format!(
                "`simulation.divergence_error`: must be > 0, found {divergence_error}"
            )));
        }
        let s = &self.sensors;
        let resolution = |field: &str, v: &Option<Vec<f64>>| -> Result<[f64; N], SimError> {
            match v {
                None => Ok([0.0; N]),
                Some(v) => {
                    let v = array(field, v)?;
                    positive(field, &v, false)?;
                    Ok(v)
                }
            }
        };
        let link_resolution = resolution("sensors.link_resolution", &s.link_resolution)?;
        let motor_resolution = resolution("sensors.motor_resolution", &s.motor_resolution)?;
        let torque_resolution = resolution("sensors.torque_resolution", &s.torque_resolution)?;
        let delay = s.delay.unwrap_or(timing.delay);
        if !(delay.is_finite() && (0.0..=timing.sample_time).contains(&delay)) {
            return Err(bad(format!(
                "`sensors.delay`: must be between 0 and the robot's sample time {} s, found {delay}",
                timing.sample_time
            )));
        }
        if let Some(d) = s.drop_every
            && d < 2
        {
            return Err(bad(format!(
                "`sensors.drop_every`: must be >= 2 (every Nth period lost), found {d}"
            )));
        }
        Ok(Fitted {
            duration: self.duration,
            moves,
            params,
            noise,
            seed: self.noise.seed.unwrap_or(1),
            link_resolution,
            motor_resolution,
            torque_resolution,
            delay,
            drop_every: s.drop_every,
            substeps,
            divergence_error,
            estimate_state: noise > 0.0
                || link_resolution.iter().any(|&r| r > 0.0)
                || motor_resolution.iter().any(|&r| r > 0.0)
                || torque_resolution.iter().any(|&r| r > 0.0),
        })
    }
}
