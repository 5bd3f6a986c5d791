//! Voltage limits: the sampled controllers saturate u at `voltage_limit`
//! and feed the observers the applied (saturated) u, so the disturbance
//! estimate does not wind up.
//!
//! The evidence comes in four parts. The first three use `duo`, the
//! two-link arm of tests/fixtures/buildrs (robots/planar2.toml as it was
//! before the shipped robots declared sensors, a delay and voltage limits:
//! link side, undelayed, both variants, no limits), compiled by that
//! crate's build.rs:
//! 1. the module of tests/data/unusual/voltage_limits.toml (that arm with
//!    limits 12 V and 6 V), generated in memory, saturates every axis of
//!    both variants with its limit and stores the saturated u; apart from
//!    that (and the names) it is token for token the `duo` module;
//! 2. an emulator of the emitted step, built from the compiled `duo`
//!    constants (`KX_SHOULDER`, `PHI_E_SHOULDER`, ...), agrees with the
//!    compiled `duo` controller to rounding, so it runs what the module
//!    runs;
//! 3. with the limits of part 1, the emulated loop on the arm's plant
//!    (RK4) keeps |u| within the limits, keeps the estimates bounded and
//!    recovers the reference; an observer fed the unsaturated u instead
//!    (windup) misestimates by orders of magnitude more.
//!
//! Every robot in `robots::ROBOTS` with a finite `VOLTAGE_LIMIT` (all
//! shipped ones) is also run in closed loop through its compiled
//! controller (part 4).

use std::path::Path;

use jointgen::pipeline::{GenerateOptions, generate};
use jointgen::robot::{self, FsFiles};
use jointgen_buildrs_example::duo;
use jointgen_generated::robots;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{
    IndependentController, RobotModel, RobotVisitor, State, Variant, saturate, sim, vector,
};
use jointgen_tests::tests_dir;

const LIMITS: [f64; 2] = [12.0, 6.0];

fn module(path: &Path) -> String {
    let robot = robot::load(path, &FsFiles).unwrap_or_else(|e| panic!("{e}"));
    let options = GenerateOptions::new().header_path("robots/x.toml");
    generate(&robot, &options)
        .unwrap_or_else(|e| panic!("{}", jointgen::frontend::render_error(&e)))
        .module
        .source
}

/// `jointgen_runtime::saturate(tN, LIMIT)` -> `tN`, and the limits it used.
fn strip_saturation(source: &str) -> (String, Vec<String>) {
    const CALL: &str = "jointgen_runtime::saturate(";
    let mut out = String::new();
    let mut limits = Vec::new();
    let mut rest = source;
    while let Some(at) = rest.find(CALL) {
        out.push_str(&rest[..at]);
        let args = &rest[at + CALL.len()..];
        let close = args.find(')').unwrap_or(args.len());
        let (value, limit) = args[..close].split_once(',').unwrap_or(("", ""));
        out.push_str(value.trim());
        limits.push(limit.trim().to_owned());
        rest = &args[(close + 1).min(args.len())..];
    }
    out.push_str(rest);
    (out, limits)
}

/// The code of a module without its strings and doc comments.
fn skeleton(source: &str) -> Vec<String> {
    let file = syn::parse_file(source).unwrap_or_else(|e| panic!("does not parse: {e}"));
    jointgen_tests::token_skeleton(quote::quote!(#file))
}

#[test]
fn the_generated_step_saturates_every_axis_and_stores_the_applied_u() {
    let limited = module(&tests_dir().join("data/unusual/voltage_limits.toml"));
    let plain = module(&tests_dir().join("fixtures/buildrs/robots/duo.toml"));
    assert!(
        limited.contains("pub const VOLTAGE_LIMIT: [f64; N] = [12.0, 6.0];"),
        "VOLTAGE_LIMIT"
    );
    // both variants: u = [saturate(.., 12.0), saturate(.., 6.0)], then self.u = u
    for f in ["fn step_independent(", "fn step_reverse_linearization("] {
        let body = &limited[limited.find(f).unwrap_or_else(|| panic!("{f} missing"))..];
        let end = body.find("\n    }\n").unwrap_or(body.len());
        let body = &body[..end];
        let (_, limits) = strip_saturation(body);
        assert_eq!(limits, ["12.0", "6.0"], "{f}");
        let u_at = body
            .find("let u = [")
            .unwrap_or_else(|| panic!("{f}: no `let u`"));
        let store = body
            .find("self.u = u;")
            .unwrap_or_else(|| panic!("{f}: u not stored"));
        assert!(u_at < store, "{f}: the stored u is not the saturated one");
        // the prediction reads the stored (applied) command of the last step
        assert!(
            body.contains("let [u0, u1] = self.u;"),
            "{f}: prediction input"
        );
    }
    // everything else is the `duo` module (whose reference-mode step
    // saturates at its VOLTAGE_LIMIT, infinite there, as every module's does)
    let (plain, _) = strip_saturation(&plain);
    let (stripped, _) = strip_saturation(&limited);
    let stripped = stripped
        .replace("[12.0, 6.0]", "[f64::INFINITY, f64::INFINITY]")
        .replace("VoltageLimits", "Duo")
        .replace("voltage_limits", "duo");
    let (a, b) = (skeleton(&plain), skeleton(&stripped));
    if let Some(k) = (0..a.len().min(b.len())).find(|&k| a[k] != b[k]) {
        let lo = k.saturating_sub(10);
        panic!(
            "the limits changed more than the saturation at token {k}:\n duo {:?}\n limited {:?}",
            &a[lo..(k + 10).min(a.len())],
            &b[lo..(k + 10).min(b.len())]
        );
    }
    assert_eq!(a.len(), b.len());
}

/// One axis of the emitted step (docs/design.md "For the emitter").
#[derive(Clone, Copy)]
struct Law {
    kx: [f64; 5],
    kw1: f64,
    kw2: [f64; 6],
    phi_e: [[f64; 6]; 6],
    gamma_e: [f64; 6],
    le: [f64; 6],
    phi_r: [[f64; 6]; 6],
    lr: [f64; 6],
}

fn laws(variant: Variant) -> [Law; 2] {
    use duo::*;
    match variant {
        Variant::Independent => [
            Law {
                kx: KX_SHOULDER,
                kw1: KW1_SHOULDER,
                kw2: KW2_SHOULDER,
                phi_e: PHI_E_SHOULDER,
                gamma_e: GAMMA_E_SHOULDER,
                le: LE_SHOULDER,
                phi_r: PHI_R_SHOULDER,
                lr: LR_SHOULDER,
            },
            Law {
                kx: KX_ELBOW,
                kw1: KW1_ELBOW,
                kw2: KW2_ELBOW,
                phi_e: PHI_E_ELBOW,
                gamma_e: GAMMA_E_ELBOW,
                le: LE_ELBOW,
                phi_r: PHI_R_ELBOW,
                lr: LR_ELBOW,
            },
        ],
        Variant::ReverseLinearization => [
            Law {
                kx: REVERSE_KX_SHOULDER,
                kw1: REVERSE_KW1_SHOULDER,
                kw2: REVERSE_KW2_SHOULDER,
                phi_e: REVERSE_PHI_E_SHOULDER,
                gamma_e: REVERSE_GAMMA_E_SHOULDER,
                le: REVERSE_LE_SHOULDER,
                phi_r: REVERSE_PHI_R_SHOULDER,
                lr: REVERSE_LR_SHOULDER,
            },
            Law {
                kx: REVERSE_KX_ELBOW,
                kw1: REVERSE_KW1_ELBOW,
                kw2: REVERSE_KW2_ELBOW,
                phi_e: REVERSE_PHI_E_ELBOW,
                gamma_e: REVERSE_GAMMA_E_ELBOW,
                le: REVERSE_LE_ELBOW,
                phi_r: REVERSE_PHI_R_ELBOW,
                lr: REVERSE_LR_ELBOW,
            },
        ],
    }
}

/// The emitted step, written out; `limits` saturate, `windup` feeds the
/// observer the unsaturated command instead of the applied one.
struct Emulator {
    laws: [Law; 2],
    xi: [[f64; 6]; 2],
    rho: [[f64; 6]; 2],
    /// What the observer believes was applied last.
    u_model: [f64; 2],
    limits: [f64; 2],
    windup: bool,
    /// Largest |innovation| of the PI observer in the last step.
    innovation: f64,
}

impl Emulator {
    fn new(
        variant: Variant,
        c: &duo::Controller,
        r: [f64; 2],
        limits: [f64; 2],
        windup: bool,
    ) -> Self {
        let u = c.last_command();
        Emulator {
            laws: laws(variant),
            xi: c.estimates(),
            rho: [
                [r[0], 0.0, 0.0, 0.0, 0.0, 0.0],
                [r[1], 0.0, 0.0, 0.0, 0.0, 0.0],
            ],
            u_model: [u[0], u[1]],
            limits,
            windup,
            innovation: 0.0,
        }
    }

    /// Returns the applied command.
    fn step(&mut self, y: [f64; 2], r: [f64; 2]) -> [f64; 2] {
        let mut applied = [0.0; 2];
        self.innovation = 0.0;
        for i in 0..2 {
            let l = self.laws[i];
            let mut pred = [0.0; 6];
            for (row, p) in pred.iter_mut().enumerate() {
                *p = (0..6).map(|c| l.phi_e[row][c] * self.xi[i][c]).sum::<f64>()
                    + l.gamma_e[row] * self.u_model[i];
            }
            // duo measures both joints on the link side: C = e1
            let innov = y[i] - pred[0];
            self.innovation = self.innovation.max(innov.abs());
            let corr: [f64; 6] = std::array::from_fn(|row| pred[row] + l.le[row] * innov);
            let rpred: [f64; 6] =
                std::array::from_fn(|row| (0..6).map(|c| l.phi_r[row][c] * self.rho[i][c]).sum());
            let rinnov = r[i] - rpred[0];
            let rcorr: [f64; 6] = std::array::from_fn(|row| rpred[row] + l.lr[row] * rinnov);
            let u = -(0..5).map(|k| l.kx[k] * corr[k]).sum::<f64>()
                - l.kw1 * corr[5]
                - (0..6).map(|k| l.kw2[k] * rcorr[k]).sum::<f64>();
            applied[i] = saturate(u, self.limits[i]);
            self.u_model[i] = if self.windup { u } else { applied[i] };
            self.xi[i] = corr;
            self.rho[i] = rcorr;
        }
        applied
    }
}

const SUBSTEPS: usize = 10;

/// What a closed-loop run saw.
struct Outcome {
    /// max |u_i| per axis.
    u_peak: [f64; 2],
    /// max |w1^| over both axes.
    w_peak: f64,
    /// |q - r| at the end.
    final_error: f64,
    /// max |y - C x^-| of the PI observer after the first step.
    innovation: f64,
}

/// Simulates `seconds` of `duo` on its RK4 plant (10 substeps per
/// sample) from the static equilibrium at r(0) with the emulated step.
fn closed_loop(
    variant: Variant,
    limits: [f64; 2],
    windup: bool,
    seconds: f64,
    reference: impl Fn(f64) -> [f64; 2],
) -> Outcome {
    type P = duo::Duo;
    let params = P::nominal_params();
    let q0 = reference(0.0);
    let mut c = duo::Controller::new(variant);
    c.reset(&vector(q0), &vector(q0))
        .unwrap_or_else(|e| panic!("{e}"));
    // start at the static equilibrium the reset assumes
    let g = P::gravity(&vector(q0)).unwrap_or_else(|e| panic!("{e}"));
    let mut x = State::<2>::zeros();
    x.q = vector(q0);
    x.p = x.q + vector([g[0] / params.stiffness[0], g[1] / params.stiffness[1]]);
    x.m = g;
    let mut emu = Emulator::new(variant, &c, q0, limits, windup);
    let ts = P::SAMPLE_TIME;
    let mut out = Outcome {
        u_peak: [0.0; 2],
        w_peak: 0.0,
        final_error: 0.0,
        innovation: 0.0,
    };
    for k in 0..(seconds / ts) as usize {
        let r = reference(k as f64 * ts);
        let u = emu.step([x.q[0], x.q[1]], r);
        if k > 0 {
            out.innovation = out.innovation.max(emu.innovation);
        }
        for ((peak, ui), xi) in out.u_peak.iter_mut().zip(u).zip(emu.xi) {
            *peak = peak.max(ui.abs());
            out.w_peak = out.w_peak.max(xi[5].abs());
        }
        for _ in 0..SUBSTEPS {
            x = sim::rk4_step::<2, P>(&params, &x, &vector(u), ts / SUBSTEPS as f64)
                .unwrap_or_else(|e| panic!("plant: {e}"));
        }
        out.final_error = (x.q[0] - r[0]).abs().max((x.q[1] - r[1]).abs());
    }
    out
}

#[test]
fn the_emulator_is_the_compiled_duo_step() {
    for variant in [Variant::Independent, Variant::ReverseLinearization] {
        let q0 = [-1.2, 0.3];
        let mut c = duo::Controller::new(variant);
        c.reset(&vector(q0), &vector(q0))
            .unwrap_or_else(|e| panic!("{e}"));
        let mut emu = Emulator::new(variant, &c, q0, [f64::INFINITY; 2], false);
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let y = [
                q0[0] + 0.05 * (5.0 * t).sin(),
                q0[1] - 0.03 * (9.0 * t).sin(),
            ];
            let r = [
                q0[0] + 0.1 * (2.0 * t).sin(),
                q0[1] + 0.1 * (3.0 * t).cos() - 0.1,
            ];
            let a = c
                .step(&vector(y), &vector(r))
                .unwrap_or_else(|e| panic!("{e}"));
            let b = emu.step(y, r);
            for i in 0..2 {
                worst = worst.max((a[i] - b[i]).abs());
                scale = scale.max(a[i].abs());
            }
        }
        assert!(
            worst <= 1e-9 * scale.max(1.0),
            "{variant:?}: emulator differs by {worst:e} (|u| up to {scale:e})"
        );
    }
}

fn step_reference(t: f64) -> [f64; 2] {
    // a 0.5 rad step on both joints at t = 0.2 s, and back at t = 2.2 s
    let on = (0.2..2.2).contains(&t);
    [
        -1.2 + if on { 0.5 } else { 0.0 },
        0.3 + if on { 0.5 } else { 0.0 },
    ]
}

#[test]
fn saturated_commands_stay_in_the_limits_and_the_estimates_recover() {
    for variant in [Variant::Independent, Variant::ReverseLinearization] {
        // without limits the step needs several times the limits...
        let free = closed_loop(variant, [f64::INFINITY; 2], false, 4.0, step_reference);
        assert!(
            free.final_error < 1e-4,
            "{variant:?}: {:e}",
            free.final_error
        );
        for (i, (peak, limit)) in free.u_peak.iter().zip(LIMITS).enumerate() {
            assert!(
                *peak > 2.0 * limit,
                "{variant:?}: axis {i} peaks at {peak} V, it would not saturate"
            );
        }
        // ...with them: |u| <= limit, bounded estimates, recovered tracking
        let held = closed_loop(variant, LIMITS, false, 4.0, step_reference);
        for (i, (peak, limit)) in held.u_peak.iter().zip(LIMITS).enumerate() {
            assert!(*peak <= limit, "{variant:?}: |u_{i}| = {peak}");
        }
        // the drives can deliver at most G_i * limit_i (24 and 9 N m): the
        // coupling estimate stays within a small multiple of that
        let torque = (2.0 * LIMITS[0]).max(1.5 * LIMITS[1]);
        assert!(
            held.w_peak < 10.0 * torque,
            "{variant:?}: w1^ up to {} (unlimited: {})",
            held.w_peak,
            free.w_peak
        );
        assert!(
            held.final_error < 1e-4,
            "{variant:?}: |q - r| = {:e}",
            held.final_error
        );
        // the same limits with an observer fed the unsaturated u: windup
        let windup = closed_loop(variant, LIMITS, true, 4.0, step_reference);
        eprintln!(
            "{variant:?}: unlimited |u| peaks {:.1?} V, w1^ <= {:.3}; limited {:?} V: w1^ <= {:.3}, \
             final |q - r| {:.1e}, innovation {:.1e}; windup innovation {:.1e}, final |q - r| {:.1e}",
            free.u_peak,
            free.w_peak,
            LIMITS,
            held.w_peak,
            held.final_error,
            held.innovation,
            windup.innovation,
            windup.final_error
        );
        assert!(windup.final_error > 1.0, "{variant:?}: windup recovered?");
        assert!(
            windup.innovation > 100.0 * held.innovation,
            "{variant:?}: windup innovation {:e} vs {:e}",
            windup.innovation,
            held.innovation
        );
    }
}

/// Part 4: compiled robots that carry voltage limits.
struct LimitedLoop;

impl RobotVisitor for LimitedLoop {
    type Output = Option<String>;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Option<String> {
        if R::VOLTAGE_LIMIT.iter().all(|l| l.is_infinite()) {
            return None;
        }
        let params = R::nominal_params();
        let mut c = R::controller(Variant::Independent)?;
        let q0 = SVector::<f64, N>::zeros();
        let g = R::gravity(&q0).ok()?;
        let mut x = State::<N>::zeros();
        x.p = SVector::from_fn(|i, _| g[i] / params.stiffness[i]);
        x.m = g;
        let measure = |x: &State<N>| {
            SVector::from_fn(|i, _| if R::MEASURED_MOTOR[i] { x.p[i] } else { x.q[i] })
        };
        c.reset(&measure(&x), &q0).ok()?;
        let ts = R::SAMPLE_TIME;
        // at rest the drive holds the gravity torque: m = G u
        let mut u_prev = SVector::<f64, N>::from_fn(|i, _| g[i] / params.gain[i]);
        for k in 0..(2.0 / ts) as usize {
            let r = if k as f64 * ts > 0.1 {
                q0.add_scalar(0.3)
            } else {
                q0
            };
            let u = match c.step(&measure(&x), &r) {
                Ok(u) => u,
                Err(e) => return Some(format!("{}: step {k}: {e}", R::NAME)),
            };
            for i in 0..N {
                if u[i].abs() > R::VOLTAGE_LIMIT[i] {
                    return Some(format!(
                        "{}: |u_{i}| = {} > {}",
                        R::NAME,
                        u[i],
                        R::VOLTAGE_LIMIT[i]
                    ));
                }
            }
            // the robot's computation delay: u(k-1) acts until t_k + DELAY
            // (DELAY is 0 or Ts on the shipped robots, whole sub-steps)
            let h = ts / SUBSTEPS as f64;
            for j in 0..SUBSTEPS {
                let acting = if (j as f64 + 0.5) * h < R::DELAY {
                    &u_prev
                } else {
                    &u
                };
                x = match sim::rk4_step::<N, R>(&params, &x, acting, h) {
                    Ok(x) => x,
                    Err(e) => return Some(format!("{}: plant: {e}", R::NAME)),
                };
            }
            u_prev = u;
        }
        None
    }
}

#[test]
fn compiled_robots_with_voltage_limits_respect_them() {
    for name in robots::ROBOTS {
        if let Some(problem) = robots::dispatch(name, LimitedLoop).flatten() {
            panic!("{problem}");
        }
    }
}
