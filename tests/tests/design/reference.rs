//! The per-axis design against the 50-digit reference data of
//! `data/reference/design/ref_axis.json` (axes A and B), entry by entry with
//! the README's tolerances: gains and X `1e-6 |ref| + 1e-12 max|ref|`, ZOH
//! matrices `1e-8 |ref| + 1e-14 max|ref|`. Each comparison prints its worst
//! relative error (run with `--nocapture` to see them).

use jointgen::design as spectral;
use jointgen::design::Mat;
use jointgen::design::PoleSet;
use jointgen::design::{AxisOutcome, AxisSpec, KxDesign, design_axis, extended_plant};
use jointgen_tests::design::*;
use serde_json::Value;

fn spec(kx: KxDesign) -> AxisSpec {
    AxisSpec {
        kx,
        observer: PoleSet::butterworth(6, 60.0).expect("poles"),
        reference: PoleSet::butterworth(6, 50.0).expect("poles"),
        ts: 1e-3,
        delay: 0.0,
        kalman: None,
        domain: jointgen::robot::ControllerDomain::Continuous,
    }
}

fn place() -> KxDesign {
    KxDesign::Place(PoleSet::butterworth(5, 20.0).expect("poles"))
}

fn lqr() -> KxDesign {
    KxDesign::Lqr {
        q: [1e4, 1.0, 1.0, 1.0, 1.0],
        r: 1.0,
    }
}

fn run(axis: &Value, kx: KxDesign) -> AxisOutcome {
    let model = reference_axis(axis);
    design_axis(&model, &spec(kx)).expect("design")
}

fn to_pairs(ev: &[spectral::C64]) -> Vec<[f64; 2]> {
    ev.iter().map(|z| [z.re, z.im]).collect()
}

fn axes() -> Vec<(&'static str, Value)> {
    let r = reference();
    vec![("A", r["axes"]["A"].clone()), ("B", r["axes"]["B"].clone())]
}

#[test]
fn model_matrices_and_poles() {
    for (name, axis) in axes() {
        let model = reference_axis(&axis);
        let m = &axis["matrices"];
        // The model is assembled from the same doubles: agreement to rounding.
        assert_entrywise(&format!("{name}.A"), &model.a(), &mat(&m["A"]), 1e-15, 0.0);
        assert_entrywise(&format!("{name}.N"), &model.n(), &mat(&m["N"]), 1e-15, 0.0);
        assert_entrywise(&format!("{name}.B"), &model.b(), &mat(&m["B"]), 1e-15, 0.0);
        assert_entrywise(&format!("{name}.C"), &model.c(), &mat(&m["C"]), 0.0, 0.0);
        for (key, order, radius) in [
            ("controller", 5, 20.0),
            ("observer", 6, 60.0),
            ("reference_observer", 6, 50.0),
        ] {
            let mut got = PoleSet::butterworth(order, radius)
                .expect("poles")
                .to_list();
            let mut want = complex_list(&axis["poles"][key]);
            sort_pairs(&mut got);
            sort_pairs(&mut want);
            // Poles from cos/sin of the same angles: a few ulps.
            let d = eig_distance(&got, &want);
            assert!(d < 1e-15, "{name} {key} poles differ by {d:e}");
        }
    }
}

#[test]
fn state_feedback_place_and_lqr() {
    for (name, axis) in axes() {
        let c = &axis["controllers"];
        let out = run(&axis, place());
        let kx = out.kx.clone().expect("Kx");
        assert_entrywise(
            &format!("{name}.place.Kx"),
            &kx,
            &mat(&c["place"]["Kx"]),
            GAIN_REL,
            GAIN_ABS,
        );
        let model = out.model;
        let mut ev =
            to_pairs(&spectral::eigenvalues(&model.a().sub(&model.b().mul(&kx))).expect("eig"));
        let want = complex_list(&axis["poles"]["controller"]);
        let d = eig_distance(&ev, &want);
        eprintln!("{name}.place eig(A - B Kx) relative error {d:.2e}");
        // The eigenvalues of a 5x5 nonnormal matrix are computed to ~1e-13.
        assert!(d < 1e-10);
        let out = run(&axis, lqr());
        let kx = out.kx.clone().expect("Kx");
        assert_entrywise(
            &format!("{name}.lqr.Kx"),
            &kx,
            &mat(&c["lqr"]["Kx"]),
            GAIN_REL,
            GAIN_ABS,
        );
        let care = out.care.clone().expect("care");
        assert_entrywise(
            &format!("{name}.lqr.S"),
            &care.s,
            &mat(&axis["lqr"]["S"]),
            GAIN_REL,
            GAIN_ABS,
        );
        eprintln!("{name}.lqr CARE relative residual {:.2e}", care.residual);
        // A backward-stable solve of a well-posed CARE leaves ~1e-15.
        assert!(care.residual < 1e-12);
        ev = to_pairs(&spectral::eigenvalues(&model.a().sub(&model.b().mul(&kx))).expect("eig"));
        let d = eig_distance(&ev, &complex_list(&c["lqr"]["eig_A_minus_BKx"]));
        eprintln!("{name}.lqr eig(A - B Kx) relative error {d:.2e}");
        assert!(d < 1e-10);
    }
}

#[test]
fn regulator_gains_and_x() {
    for (name, axis) in axes() {
        for (which, kx) in [("place", place()), ("lqr", lqr())] {
            let c = &axis["controllers"][which];
            let out = run(&axis, kx);
            let reg = out.regulator.clone().expect("regulator");
            let tag = format!("{name}.{which}");
            assert_entrywise(
                &format!("{tag}.Kw"),
                &reg.kw,
                &mat(&c["Kw"]),
                GAIN_REL,
                GAIN_ABS,
            );
            assert_entrywise(
                &format!("{tag}.Kw1"),
                &Mat::row(&[out.kw1().expect("kw1")]),
                &mat(&c["Kw1"]),
                GAIN_REL,
                GAIN_ABS,
            );
            assert_entrywise(
                &format!("{tag}.Kw2"),
                &out.kw2().expect("kw2"),
                &mat(&c["Kw2"]),
                GAIN_REL,
                GAIN_ABS,
            );
            assert_entrywise(
                &format!("{tag}.X"),
                &reg.x,
                &mat(&c["X"]),
                GAIN_REL,
                GAIN_ABS,
            );
            eprintln!("{tag} regulator residual {:.2e}", reg.residual);
        }
    }
}

#[test]
fn observers_continuous() {
    for (name, axis) in axes() {
        let out = run(&axis, place());
        let l = out.l.clone().expect("L");
        let o = &axis["observer"];
        assert_entrywise(&format!("{name}.L"), &l, &mat(&o["L"]), GAIN_REL, GAIN_ABS);
        assert_entrywise(
            &format!("{name}.Lx"),
            &l.block(0, 0, 5, 1),
            &mat(&o["Lx"]),
            GAIN_REL,
            GAIN_ABS,
        );
        assert_entrywise(
            &format!("{name}.Lw"),
            &l.block(5, 0, 1, 1),
            &mat(&o["Lw"]),
            GAIN_REL,
            GAIN_ABS,
        );
        assert_entrywise(
            &format!("{name}.L_w2"),
            &out.lw2,
            &mat(&axis["reference_observer"]["L_w2"]),
            GAIN_REL,
            GAIN_ABS,
        );
        let (ae, _, ce) = extended_plant(&out.model);
        let ev = to_pairs(&spectral::eigenvalues(&ae.sub(&l.mul(&ce))).expect("eig"));
        let d = eig_distance(&ev, &complex_list(&o["eig_Aobs"]));
        eprintln!("{name} eig(A_e - L C_e) relative error {d:.2e}");
        // Observer matrices are strongly nonnormal (gains up to 5e7); after
        // balancing their eigenvalues come out to ~2e-13 (measured).
        assert!(d < 1e-10);
        let eig41 = to_pairs(out.eig41.as_ref().expect("eig41"));
        let d = eig_distance(
            &eig41,
            &complex_list(&axis["controllers"]["place"]["eig_41"]),
        );
        eprintln!("{name} eig41 relative error {d:.2e}");
        assert!(d < 1e-10);
    }
}

#[test]
fn zoh_and_discrete_observer() {
    for (name, axis) in axes() {
        let out = run(&axis, place());
        let d = &axis["discrete"];
        let dd = &out.discrete;
        assert_entrywise(
            &format!("{name}.Ad"),
            &dd.phi,
            &mat(&d["plant"]["Ad"]),
            ZOH_REL,
            ZOH_ABS,
        );
        assert_entrywise(
            &format!("{name}.Bd"),
            &dd.gamma,
            &mat(&d["plant"]["Bd"]),
            ZOH_REL,
            ZOH_ABS,
        );
        assert_entrywise(
            &format!("{name}.Aed"),
            &dd.phi_e,
            &mat(&d["ext_plant"]["Aed"]),
            ZOH_REL,
            ZOH_ABS,
        );
        assert_entrywise(
            &format!("{name}.Bed"),
            &dd.gamma_e,
            &mat(&d["ext_plant"]["Bed"]),
            ZOH_REL,
            ZOH_ABS,
        );
        let ld = dd.ld.clone().expect("Ld");
        assert_entrywise(
            &format!("{name}.Ld"),
            &ld,
            &mat(&d["observer_discrete_design"]["Ld"]),
            GAIN_REL,
            GAIN_ABS,
        );
        let (_, _, ce) = extended_plant(&out.model);
        let ev = to_pairs(&spectral::eigenvalues(&dd.phi_e.sub(&ld.mul(&ce))).expect("eig"));
        let dist = eig_distance(&ev, &complex_list(&d["observer_discrete_design"]["eig"]));
        eprintln!("{name} eig(Phi_e - Ld C_e) relative error {dist:.2e}");
        // Eigenvalues clustered near z = 1 of a nonnormal matrix: measured
        // ~1e-12 (balanced); 1e-10 leaves a margin.
        assert!(dist < 1e-10);
        // Le = Phi_e^-1 Ld has the same closed-loop eigenvalues, (I - Le Ce) Phi_e.
        let le = dd.le.clone().expect("Le");
        let cur = Mat::identity(6).sub(&le.mul(&ce)).mul(&dd.phi_e);
        let ev = to_pairs(&spectral::eigenvalues(&cur).expect("eig"));
        let dist = eig_distance(&ev, &complex_list(&d["observer_discrete_design"]["eig"]));
        assert!(dist < 1e-10, "current estimator eigenvalues {dist:e}");
    }
}
