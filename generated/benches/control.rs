//! divan benches of the generated functions for local work
//! (`cargo bench -p jointgen-generated --bench control`); the numbers for
//! README come from the `bench` binary, which times like the CasADi anchor.

use divan::black_box;
use jointgen_generated::robots;
use jointgen_generated::runtime::nalgebra::SVector;
use jointgen_generated::runtime::{
    IndependentController, RobotModel, RobotVisitor, State, Variant,
};

fn main() {
    divan::main();
}

struct Run<'a, 'b> {
    bencher: divan::Bencher<'a, 'b>,
    what: &'static str,
}

impl RobotVisitor for Run<'_, '_> {
    type Output = ();

    fn visit<const N: usize, R: RobotModel<N>>(self) {
        let mut x = State::<N>::zeros();
        x.q = SVector::from_fn(|i, _| 0.3 * i as f64 - 0.2);
        x.p = x.q.add_scalar(0.005);
        x.qd = SVector::from_element(0.4);
        let v = SVector::<f64, N>::from_element(1.0);
        match self.what {
            "control" => self
                .bencher
                .bench_local(|| R::control(black_box(&x), black_box(&v))),
            "a6_bd" => self.bencher.bench_local(|| R::a6_bd(black_box(&x))),
            "dynamics" => self
                .bencher
                .bench_local(|| R::dynamics(black_box(&x.q), black_box(&x.qd))),
            _ => {
                let mut c = R::controller(Variant::Independent).expect("offered");
                let _ = c.reset(&x.q, &x.q);
                self.bencher
                    .bench_local(|| c.step(black_box(&x.q), black_box(&x.q)));
            }
        }
    }
}

#[divan::bench(args = robots::ROBOTS)]
fn control(bencher: divan::Bencher, name: &str) {
    robots::dispatch(
        name,
        Run {
            bencher,
            what: "control",
        },
    );
}

#[divan::bench(args = robots::ROBOTS)]
fn a6_bd(bencher: divan::Bencher, name: &str) {
    robots::dispatch(
        name,
        Run {
            bencher,
            what: "a6_bd",
        },
    );
}

#[divan::bench(args = robots::ROBOTS)]
fn dynamics(bencher: divan::Bencher, name: &str) {
    robots::dispatch(
        name,
        Run {
            bencher,
            what: "dynamics",
        },
    );
}

#[divan::bench(args = robots::ROBOTS)]
fn independent_step(bencher: divan::Bencher, name: &str) {
    robots::dispatch(
        name,
        Run {
            bencher,
            what: "step",
        },
    );
}
