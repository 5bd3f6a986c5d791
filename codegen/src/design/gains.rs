//! The design as the next stages read it: the per-axis report of `design
//! --json` and the plain-array constants the emitter folds in, both from
//! the numbers of [`AxisOutcome`]; nothing is computed here.

use super::axis::{AxisDelay, AxisOutcome, AxisSpec, KxDesign};
use super::dense::Mat;
use super::report::{
    AxisGains, AxisReport, ControllerDomainReport, ControllerKind, DelayGains, DiscreteReport,
    MeasuredSide, ReverseGains, ReverseReport,
};
use super::spectral::C64;
use crate::robot::{ControllerDomain, Measured};

fn pairs(v: &[C64]) -> Vec<[f64; 2]> {
    v.iter().map(|z| [z.re, z.im]).collect()
}

pub(super) fn axis_report(name: &str, out: &AxisOutcome, spec: &AxisSpec) -> AxisReport {
    let m = &out.model;
    let d = &out.discrete;
    AxisReport {
        joint: name.to_string(),
        M0: m.params.m0,
        measured: match m.measured {
            Measured::Link => MeasuredSide::Link,
            Measured::Motor => MeasuredSide::Motor,
        },
        A: m.a().to_rows(),
        B: m.b().to_rows(),
        N: m.n().to_rows(),
        C: m.c().to_rows(),
        controller: match spec.kx {
            KxDesign::Place(_) => ControllerKind::Place,
            KxDesign::Lqr { .. } => ControllerKind::Lqr,
        },
        controller_domain: match spec.domain {
            ControllerDomain::Continuous => ControllerDomainReport::Continuous,
            ControllerDomain::Discrete => ControllerDomainReport::Discrete,
        },
        Kx: out.kx.as_ref().map(Mat::to_rows),
        Lx: out.l.as_ref().map(|l| l.block(0, 0, 5, 1).to_rows()),
        Lw: out.l.as_ref().map(|l| l.block(5, 0, 1, 1).to_rows()),
        Lw2: out.lw2.to_rows(),
        Kw1: out.kw1().map(|k| vec![vec![k]]),
        Kw2: out.kw2().map(|k| k.to_rows()),
        X: out.regulator.as_ref().map(|r| r.x.to_rows()),
        discrete: DiscreteReport {
            Ts: d.ts,
            Phi: d.phi.to_rows(),
            Gamma: d.gamma.to_rows(),
            Phi_e: d.phi_e.to_rows(),
            Gamma_e: d.gamma_e.to_rows(),
            Le: d.le.as_ref().map(Mat::to_rows),
            Phi_r: d.phi_r.to_rows(),
            Lr: d.lr.to_rows(),
        },
        eig41: out.eig41.as_deref().map(pairs),
        eig41_discrete: out.eig41_discrete.as_deref().map(pairs),
        reverse_linearization: out.reverse.as_ref().map(|r| ReverseReport {
            L: r.l.to_rows(),
            Kx: r.kx.to_rows(),
        }),
    }
}

fn arr<const N: usize>(m: &Mat) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v;
    }
    out
}

fn arr2<const R: usize, const C: usize>(m: &Mat) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for (i, r) in out.iter_mut().enumerate() {
        for (j, v) in r.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    out
}

/// The delay gains of a controller with feedback row `ke` and reference
/// feedforward `kw2`.
fn delay_gains(d: &AxisDelay, ke: &Mat, kw2: &Mat) -> Option<DelayGains> {
    let c = d.controller(ke);
    let kw2p = kw2.mul(&d.phi_r_tau);
    let finite = [&c.gamma_now, &c.gamma_held, &c.kp, &kw2p]
        .iter()
        .all(|m| m.is_finite())
        && c.ku.is_finite();
    finite.then(|| DelayGains {
        gamma_now: arr(&c.gamma_now),
        gamma_held: arr(&c.gamma_held),
        kp: arr(&c.kp),
        ku: c.ku,
        kw2p: arr(&kw2p),
    })
}

pub(super) fn axis_gains(out: &AxisOutcome) -> Option<AxisGains> {
    let kx = out.kx.as_ref()?;
    let reg = out.regulator.as_ref()?;
    let le = out.discrete.le.as_ref()?;
    let kw2 = reg.kw.block(0, 1, 1, 6);
    let all_finite = [kx, &reg.kw, &reg.x, le, &out.discrete.lr]
        .iter()
        .all(|m| m.is_finite());
    if !all_finite {
        return None;
    }
    Some(AxisGains {
        ts: out.discrete.ts,
        c: arr(&out.model.c()),
        kx: arr(kx),
        kw1: reg.kw[(0, 0)],
        kw2: arr(&kw2),
        x: arr2(&reg.x),
        phi_e: arr2(&out.discrete.phi_e),
        gamma_e: arr(&out.discrete.gamma_e),
        le: arr(le),
        phi_r: arr2(&out.discrete.phi_r),
        lr: arr(&out.discrete.lr),
        reverse: match &out.reverse {
            None => None,
            Some(r) => Some(ReverseGains {
                kx: arr(&r.kx),
                kw2: arr(&kw2),
                l: arr(&r.l),
                phi_e: arr2(&r.phi_e),
                gamma_e: arr(&r.gamma_e),
                le: arr(&r.le),
                delay: match &r.delay {
                    None => None,
                    Some(d) => {
                        let ke = Mat::blocks(&[&[Some(&r.kx), Some(&Mat::row(&[1.0]))]]);
                        Some(delay_gains(d, &ke, &kw2)?)
                    }
                },
            }),
        },
        delay: match &out.discrete.delay {
            None => None,
            Some(d) => {
                let ke = Mat::blocks(&[&[Some(kx), Some(&Mat::row(&[reg.kw[(0, 0)]]))]]);
                Some(delay_gains(d, &ke, &kw2)?)
            }
        },
    })
}
