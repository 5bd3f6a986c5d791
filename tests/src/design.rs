//! Fixtures of the design tests: the reference data of
//! `data/reference/design/ref_axis.json` and its axes, entry-wise
//! comparison with the README's tolerances, and the planar two-link test
//! arms (closed-form M(q) and gravity, independent of the dynamics stage).

use std::path::PathBuf;

use jointgen::design::{
    AxisModel, AxisParams, AxisSpec, KxDesign, Mat, PoleSet, SampledController, design_axis,
    extended_plant, place_poles,
};
use jointgen::dynamics::WorkspaceFacts;
use jointgen::robot::{
    AxisSettings, ControllerSpec, CoupledCheckMode, DesignSettings, Drive,
    ExactLinearizationSettings, Friction, IndependentSettings, Inertia, Joint, JointKind, Limits,
    Measured, Origin, Placement, PoleSpec, Robot, Setting,
};
use serde_json::Value;

/// The reference file, relative to the `tests/` package.
pub fn reference() -> Value {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/reference/design/ref_axis.json");
    serde_json::from_str(&std::fs::read_to_string(&path).expect("reference data"))
        .expect("valid json")
}

/// The parameters of axis A of the reference data.
pub const AXIS_A: AxisParams = AxisParams {
    m0: 0.35,
    k: 100.0,
    j: 0.05,
    d: 0.1,
    t: 0.01,
    g: 1.0,
};

/// A heavier, stiffer axis with a gear (G 2), not in the reference data.
pub const AXIS_GEARED: AxisParams = AxisParams {
    m0: 1.2,
    k: 200.0,
    j: 0.08,
    d: 0.2,
    t: 0.005,
    g: 2.0,
};

/// Axis A of the reference data (M0 0.35, K 100, J 0.05, D 0.1, T 0.01,
/// G 1), measured on `measured`'s side.
pub fn axis_a(measured: Measured) -> AxisModel {
    AxisModel {
        params: AXIS_A,
        measured,
    }
}

/// K_x placing the five closed-loop poles on a Butterworth circle of
/// `radius` rad/s (the reference data's `place` controller at 20 rad/s).
pub fn butterworth_kx(model: &AxisModel, radius: f64) -> Mat {
    place_poles(
        &model.a(),
        &model.b(),
        &PoleSet::butterworth(5, radius).expect("poles"),
    )
    .expect("place")
}

/// A reference axis (`axes.A` or `axes.B` of the file), measured on the link.
pub fn reference_axis(axis: &Value) -> AxisModel {
    AxisModel {
        params: reference_params(axis),
        measured: Measured::Link,
    }
}

/// The parameters of a reference axis (`axes.A` or `axes.B` of the file).
pub fn reference_params(axis: &Value) -> AxisParams {
    let p = &axis["params"];
    let g = |k: &str| p[k].as_f64().expect("param");
    AxisParams {
        m0: g("M0"),
        k: g("K"),
        j: g("J"),
        d: g("D"),
        t: g("T"),
        g: g("G"),
    }
}

/// A matrix (list of rows) from the reference.
pub fn mat(v: &Value) -> Mat {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect();
    Mat::from_rows(&rows)
}

/// Complex list `[[re, im], ...]` from the reference.
pub fn complex_list(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .expect("list")
        .iter()
        .map(|p| [p[0].as_f64().expect("re"), p[1].as_f64().expect("im")])
        .collect()
}

/// Compares entry by entry: `|x - ref| <= rel |ref| + abs_factor max|ref|`
/// (the README's form). Returns the worst relative error
/// `|x - ref| / max(|ref|, abs_factor/rel * max|ref|)` for the report, and
/// panics with the entry on failure.
pub fn assert_entrywise(name: &str, got: &Mat, want: &Mat, rel: f64, abs_factor: f64) -> f64 {
    assert_eq!(
        (got.rows(), got.cols()),
        (want.rows(), want.cols()),
        "{name}: shape"
    );
    let scale = want.max_abs();
    let mut worst: f64 = 0.0;
    for i in 0..want.rows() {
        for j in 0..want.cols() {
            let (x, r) = (got[(i, j)], want[(i, j)]);
            let err = (x - r).abs();
            let allowed = rel * r.abs() + abs_factor * scale;
            assert!(
                err <= allowed,
                "{name}[{i}][{j}]: got {x:e}, reference {r:e}, error {err:e} > {allowed:e}"
            );
            let denom = r.abs().max(abs_factor / rel * scale);
            if denom > 0.0 {
                worst = worst.max(err / denom);
            }
        }
    }
    eprintln!("{name}: worst relative error {worst:.2e}");
    worst
}

/// README tolerance for gains and X.
pub const GAIN_REL: f64 = 1e-6;
/// README absolute part for gains and X (times max|ref|).
pub const GAIN_ABS: f64 = 1e-12;
/// README tolerance for ZOH matrices.
pub const ZOH_REL: f64 = 1e-8;
/// README absolute part for ZOH matrices (times max|ref|).
pub const ZOH_ABS: f64 = 1e-14;

/// Sorts `[re, im]` pairs the way the reference does (re rounded to 1e-9, then im).
pub fn sort_pairs(v: &mut [[f64; 2]]) {
    v.sort_by(|a, b| {
        let ka = (a[0] * 1e9).round();
        let kb = (b[0] * 1e9).round();
        ka.total_cmp(&kb).then(a[1].total_cmp(&b[1]))
    });
}

/// Largest relative distance between two eigenvalue lists matched greedily.
pub fn eig_distance(got: &[[f64; 2]], want: &[[f64; 2]]) -> f64 {
    assert_eq!(got.len(), want.len(), "eigenvalue count");
    let mut used = vec![false; got.len()];
    let mut worst: f64 = 0.0;
    for w in want {
        let (k, d) = got
            .iter()
            .enumerate()
            .filter(|(k, _)| !used[*k])
            .map(|(k, g)| (k, ((g[0] - w[0]).powi(2) + (g[1] - w[1]).powi(2)).sqrt()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("candidate");
        used[k] = true;
        worst = worst.max(d / (w[0].hypot(w[1])).max(1e-300));
    }
    worst
}

/// Parameters of a planar two-link arm (angles from the parent's x axis,
/// gravity (0, -9.81, 0) in the arm plane).
#[derive(Clone, Copy, Debug)]
pub struct Planar2 {
    /// Link 1 mass, COM distance, inertia about the COM (z), length.
    pub m1: f64,
    pub c1: f64,
    pub i1: f64,
    pub l1: f64,
    /// Link 2 mass, COM distance, inertia about the COM (z).
    pub m2: f64,
    pub c2: f64,
    pub i2: f64,
}

/// The README's planar2 links.
pub const PLANAR2: Planar2 = Planar2 {
    m1: 2.0,
    c1: 0.25,
    i1: 0.05,
    l1: 0.5,
    m2: 1.0,
    c2: 0.2,
    i2: 0.02,
};

impl Planar2 {
    /// Closed-form M(q).
    pub fn mass(&self, q: [f64; 2]) -> [[f64; 2]; 2] {
        let a = self.i1
            + self.m1 * self.c1 * self.c1
            + self.i2
            + self.m2 * (self.l1 * self.l1 + self.c2 * self.c2);
        let b = self.m2 * self.l1 * self.c2;
        let c = self.i2 + self.m2 * self.c2 * self.c2;
        let c2 = q[1].cos();
        [[a + 2.0 * b * c2, c + b * c2], [c + b * c2, c]]
    }

    /// d(gravity torque)/dq, g = 9.81 along -y.
    pub fn gravity_stiffness(&self, q: [f64; 2]) -> [[f64; 2]; 2] {
        let g = 9.81;
        let s1 = q[0].sin();
        let s12 = (q[0] + q[1]).sin();
        let k11 = -(self.m1 * self.c1 + self.m2 * self.l1) * g * s1 - self.m2 * self.c2 * g * s12;
        let k12 = -self.m2 * self.c2 * g * s12;
        [[k11, k12], [k12, k12]]
    }

    /// Workspace facts on an `k x k` grid of the +-pi box (cell centres).
    pub fn facts(&self, k: usize) -> WorkspaceFacts {
        let mut samples = Vec::new();
        for a in 0..k {
            for b in 0..k {
                let q1 = -std::f64::consts::PI
                    + (a as f64 + 0.5) * 2.0 * std::f64::consts::PI / k as f64;
                let q2 = -std::f64::consts::PI
                    + (b as f64 + 0.5) * 2.0 * std::f64::consts::PI / k as f64;
                samples.push([q1, q2]);
            }
        }
        let mass_matrices: Vec<Vec<Vec<f64>>> = samples
            .iter()
            .map(|q| self.mass(*q).iter().map(|r| r.to_vec()).collect())
            .collect();
        let gravity_stiffness = samples
            .iter()
            .map(|q| {
                self.gravity_stiffness(*q)
                    .iter()
                    .map(|r| r.to_vec())
                    .collect()
            })
            .collect();
        let velocity_damping = samples.iter().map(|_| vec![vec![0.0; 2]; 2]).collect();
        let m0_workspace = (0..2)
            .map(|i| mass_matrices.iter().map(|m| m[i][i]).sum::<f64>() / samples.len() as f64)
            .collect();
        WorkspaceFacts {
            samples: samples.iter().map(|q| q.to_vec()).collect(),
            mass_matrices,
            gravity_stiffness,
            velocity_damping,
            m0_workspace,
        }
    }
}

/// A drive.
pub fn drive(k: f64, j: f64, d: f64, t: f64, g: f64) -> Drive {
    Drive {
        stiffness: k,
        motor_inertia: j,
        motor_damping: d,
        time_constant: t,
        gain: g,
        voltage_limit: None,
        measured: Measured::Link,
        sensors: Default::default(),
    }
}

/// A setting written at a made-up place of `test.toml`.
pub fn setting<T>(value: T, field: &str) -> Setting<T> {
    Setting {
        value,
        at: Origin {
            file: PathBuf::from("robots/test.toml"),
            field: field.to_string(),
            position: Some((7, 3)),
        },
    }
}

/// A list of `count` equal real poles.
pub fn repeated(pole: f64, count: usize) -> PoleSpec {
    PoleSpec::List(vec![[pole, 0.0]; count])
}

/// Per-axis settings from explicit pole specs.
pub fn axis_settings(
    m0: Option<f64>,
    kx: PoleSpec,
    observer: PoleSpec,
    reference: PoleSpec,
) -> AxisSettings {
    AxisSettings {
        m0: m0.map(|v| setting(v, "design.independent.m0")),
        controller: Some(setting(
            ControllerSpec::Place(kx),
            "design.independent.controller_poles",
        )),
        observer_poles: Some(setting(observer, "design.independent.observer_poles")),
        observer_kalman: None,
        reference_poles: Some(setting(reference, "design.independent.reference_poles")),
    }
}

/// A two-joint robot with the given drives and per-axis settings (the
/// kinematics are only used through the facts the tests build).
pub fn two_joint_robot(
    drives: [Drive; 2],
    axes: Vec<AxisSettings>,
    ts: f64,
    mode: CoupledCheckMode,
) -> Robot {
    let joint = |name: &str, parent: Option<usize>, drive: Drive| Joint {
        name: name.to_string(),
        kind: JointKind::Revolute,
        parent,
        placement: Placement::IDENTITY,
        axis: [0.0, 0.0, 1.0],
        limits: Limits {
            lower: -std::f64::consts::PI,
            upper: std::f64::consts::PI,
        },
        body: Inertia::ZERO,
        link: format!("{name}_link"),
        merged_links: Vec::new(),
        drive,
        friction: Friction::default(),
    };
    Robot {
        name: "test".to_string(),
        description: PathBuf::from("robots/test.toml"),
        inputs: vec![PathBuf::from("robots/test.toml")],
        gravity: [0.0, -9.81, 0.0],
        joints: vec![
            joint("shoulder", None, drives[0]),
            joint("elbow", Some(0), drives[1]),
        ],
        emit: Default::default(),
        design: DesignSettings {
            sample_time: ts,
            sample_time_at: None,
            delay: 0.0,
            delay_at: None,
            exact_linearization: ExactLinearizationSettings::default(),
            independent: IndependentSettings {
                axes,
                coupled_check: mode,
                ..Default::default()
            },
        },
        warnings: Vec::new(),
    }
}

/// The sampled independent controller of one axis, as the design stage
/// builds it: K_x with all 5 poles at `-rc`, the PI observer with all 6 at
/// `-ro`, the reference observer at `-2.5 rc`, designed for `delay`.
pub fn sampled_controller(
    model: &AxisModel,
    rc: f64,
    ro: f64,
    ts: f64,
    delay: f64,
) -> SampledController {
    let spec = AxisSpec {
        kx: KxDesign::Place(PoleSet::from_list(&[[-rc, 0.0]; 5], 5).expect("poles")),
        observer: PoleSet::from_list(&[[-ro, 0.0]; 6], 6).expect("poles"),
        reference: PoleSet::from_list(&[[-2.5 * rc, 0.0]; 6], 6).expect("poles"),
        ts,
        delay,
        kalman: None,
        domain: jointgen::robot::ControllerDomain::Continuous,
    };
    let out = design_axis(model, &spec).expect("design");
    let ke = Mat::blocks(&[&[out.kx.as_ref(), Some(&Mat::row(&[out.kw1().expect("kw1")]))]]);
    SampledController {
        phi_e: out.discrete.phi_e.clone(),
        gamma_e: out.discrete.gamma_e.clone(),
        le: out.discrete.le.clone().expect("Le"),
        ce: extended_plant(model).2,
        delay: out.discrete.delay.as_ref().map(|d| d.controller(&ke)),
        ke,
    }
}

/// planar2's shoulder axis (the reference study's M0 = 0.6448 and the
/// shoulder drive), measured on `measured`.
pub fn planar2_shoulder(measured: Measured) -> AxisModel {
    AxisModel {
        params: AxisParams {
            m0: 0.6448,
            k: 200.0,
            j: 0.08,
            d: 0.2,
            t: 0.005,
            g: 2.0,
        },
        measured,
    }
}
