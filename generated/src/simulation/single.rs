//! The f32 controllers in the closed loop: the modules of `crate::single`
//! behind the f64 interfaces the simulation drives. Measurements and
//! references are rounded to f32 on the way in and commands widened on the
//! way out, as firmware with a single-precision FPU receives f64-quality
//! sensor values and hands its command to a drive.

use std::any::Any;
use std::boxed::Box;

use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{Error, IndependentController, Reference, State, Variant, single};

/// An f32 controller seen as an f64 one.
struct Widened<C>(C);

fn narrow<const N: usize>(v: &SVector<f64, N>) -> SVector<f32, N> {
    v.map(|x| x as f32)
}

fn widen<const N: usize>(v: &SVector<f32, N>) -> SVector<f64, N> {
    v.map(f64::from)
}

impl<const N: usize, C: IndependentController<N, f32>> IndependentController<N> for Widened<C> {
    fn reset(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<(), Error> {
        self.0.reset(&narrow(y), &narrow(r))
    }
    fn step(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<SVector<f64, N>, Error> {
        self.0.step(&narrow(y), &narrow(r)).map(|u| widen(&u))
    }
    fn set_applied(&mut self, u: &SVector<f64, N>) -> Result<(), Error> {
        self.0.set_applied(&narrow(u))
    }
    fn lost_cycle(&mut self) -> Result<(), Error> {
        self.0.lost_cycle()
    }
    fn reset_reference(
        &mut self,
        y: &SVector<f64, N>,
        reference: &Reference<N>,
    ) -> Result<(), Error> {
        self.0
            .reset_reference(&narrow(y), &narrow_reference(reference))
    }
    fn step_reference(
        &mut self,
        y: &SVector<f64, N>,
        reference: &Reference<N>,
    ) -> Result<SVector<f64, N>, Error> {
        self.0
            .step_reference(&narrow(y), &narrow_reference(reference))
            .map(|u| widen(&u))
    }
}

fn narrow_reference<const N: usize>(reference: &Reference<N>) -> single::Reference<N> {
    single::Reference {
        r: reference.r.map(|v| narrow(&v)),
    }
}

/// A controller behind the f64 interface.
pub type BoxedController<const N: usize> = Box<dyn IndependentController<N>>;

/// A tracking law (6)+(8) behind the f64 interface: state, reference at
/// its instant, reference `LOOKAHEAD` later (unused: the f32 module
/// evaluates control (6) at the instant).
pub type TrackingFn<const N: usize> =
    Box<dyn Fn(&State<N>, &Reference<N>, &Reference<N>) -> Result<SVector<f64, N>, Error>>;

/// A robot's f32 parts for a simulation of N joints.
pub struct SingleParts<const N: usize> {
    /// Its f32 controller of a variant (`None`: not offered).
    pub controller: Box<dyn Fn(Variant) -> Option<BoxedController<N>>>,
    /// Its f32 tracking law, where the f32 module offers it.
    pub tracking: Option<TrackingFn<N>>,
}

struct Parts;

impl single::Visitor for Parts {
    type Output = Box<dyn Any>;

    fn visit<const M: usize, C: IndependentController<M, f32> + 'static>(
        self,
        new: fn(Variant) -> C,
        reverse_offered: bool,
        tracking: Option<single::TrackingControl<M>>,
    ) -> Box<dyn Any> {
        let controller = move |v: Variant| -> Option<BoxedController<M>> {
            if v == Variant::ReverseLinearization && !reverse_offered {
                return None;
            }
            Some(Box::new(Widened(new(v))))
        };
        let tracking = tracking.map(|f| {
            Box::new(
                move |x: &State<M>, r: &Reference<M>, _ahead: &Reference<M>| {
                    let xs = single::State::<M> {
                        q: narrow(&x.q),
                        qd: narrow(&x.qd),
                        p: narrow(&x.p),
                        pd: narrow(&x.pd),
                        m: narrow(&x.m),
                    };
                    let rs = single::Reference::<M> {
                        r: r.r.map(|d| narrow(&d)),
                    };
                    f(&xs, &rs).map(|u| widen(&u))
                },
            ) as TrackingFn<M>
        });
        Box::new(SingleParts::<M> {
            controller: Box::new(controller),
            tracking,
        })
    }
}

/// The f32 parts of the robot called `name` with `N` joints (`None`: no
/// f32 module of that name and size).
pub fn parts<const N: usize>(name: &str) -> Option<SingleParts<N>> {
    crate::single::dispatch(name, Parts)?
        .downcast::<SingleParts<N>>()
        .ok()
        .map(|b| *b)
}
