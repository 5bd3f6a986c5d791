//! The controller's reference mode (feedforward along the reference):
//! `reset_reference` and `step_reference` run the per-axis controller on
//! the deviation from the model's nominal inverse dynamics, u(k) = u_ff +
//! the step's command for y - y_ref with the reference at rest, so the PI
//! observer estimates only what the model does not know. `step(y, r)` is
//! unchanged; a controller is in one mode from its reset on.

use proc_macro2::TokenStream;
use quote::quote;

/// The pieces of the reference mode in the controller struct (all empty
/// where the module has no `feedforward`).
pub(super) struct ReferenceMode {
    /// The struct's fields.
    pub field: TokenStream,
    /// Their `new` values.
    pub init: TokenStream,
    /// What `reset` does: back to the absolute mode.
    pub reset: TokenStream,
    /// The first statement of `step`: refused in reference mode.
    pub step_guard: TokenStream,
    /// `set_applied`.
    pub set_applied: TokenStream,
    /// `last_command`.
    pub last_command: TokenStream,
    /// `reset_reference`, `step_reference` and their helper.
    pub methods: TokenStream,
}

/// The reference mode; `offered`: the module has `feedforward`, `delayed`:
/// it compensates a computation delay (u_ff is then the command for
/// t_k + DELAY), `stiffness`: the joints' K as an array literal.
pub(super) fn reference_mode(
    offered: bool,
    delayed: bool,
    stiffness: &TokenStream,
) -> ReferenceMode {
    if !offered {
        return ReferenceMode {
            field: TokenStream::new(),
            init: TokenStream::new(),
            reset: TokenStream::new(),
            step_guard: TokenStream::new(),
            set_applied: set_applied(&quote!(self.u = array(u);)),
            last_command: last_command(&quote!(vector(self.u))),
            methods: TokenStream::new(),
        };
    }
    // y_ref at t_k and u_ff for the instant the command acts: with a delay
    // two instants, so y_ref from M(r) r'' + h(r, r') alone (`dynamics`,
    // a fraction of `feedforward`'s cost) and u_ff from the advanced jet
    let point = if delayed {
        quote! {
            let (_, u_ff) = feedforward(&reference.advanced(DELAY))?;
            let (mass, bias) = dynamics(&reference.r[0], &reference.r[1])?;
            let y_ref = Self::measured(&reference.r[0], &(mass * reference.r[2] + bias));
        }
    } else {
        quote! {
            let (x_ref, u_ff) = feedforward(reference)?;
            let mut y_ref = x_ref.q;
            for ((yi, &p), &motor) in y_ref.iter_mut().zip(x_ref.p.iter()).zip(MEASURED_MOTOR.iter()) {
                if motor {
                    *yi = p;
                }
            }
        }
    };
    let held_reset = if delayed {
        quote!(self.u_held = [0.0; N];)
    } else {
        TokenStream::new()
    };
    let measured = if delayed {
        quote! {
            /// The measured signal of the nominal state with link positions `q`
            /// and elastic torques `tau`: q, or p = q + K^-1 tau on motor-side
            /// joints.
            fn measured(q: &SVector<f64, N>, tau: &SVector<f64, N>) -> SVector<f64, N> {
                const STIFFNESS: [f64; N] = #stiffness;
                let mut y = array(q);
                for ((yi, (&t, &k)), &motor) in y
                    .iter_mut()
                    .zip(tau.iter().zip(STIFFNESS.iter()))
                    .zip(MEASURED_MOTOR.iter())
                {
                    if motor {
                        *yi += t / k;
                    }
                }
                vector(y)
            }
        }
    } else {
        TokenStream::new()
    };
    let methods = methods(&point, &held_reset, &measured);
    ReferenceMode {
        field: quote!(reference_mode: bool, u_ff: [f64; N],),
        init: quote!(reference_mode: false, u_ff: [0.0; N],),
        reset: quote!(self.reference_mode = false; self.u_ff = [0.0; N];),
        step_guard: quote! {
            if self.reference_mode {
                return Err(Error::NotOffered);
            }
        },
        set_applied: set_applied(&quote! {
            let mut applied = array(u);
            if self.reference_mode {
                for (a, &f) in applied.iter_mut().zip(self.u_ff.iter()) {
                    *a -= f;
                }
            }
            self.u = applied;
        }),
        last_command: last_command(&quote! {
            let mut u = self.u;
            if self.reference_mode {
                for (a, &f) in u.iter_mut().zip(self.u_ff.iter()) {
                    *a += f;
                }
            }
            vector(u)
        }),
        methods,
    }
}

/// `reset_reference` and `step_reference` (and `measured`, with a delay)
/// around `point`, the statements that give y_ref and u_ff.
fn methods(point: &TokenStream, held_reset: &TokenStream, measured: &TokenStream) -> TokenStream {
    quote! {
            #measured

            /// Start in reference mode on the reference's nominal state: the
            /// estimates of the deviation at rest (the measured deviation
            /// y - y_ref on q^ and p^ alike, everything else 0), the last
            /// command u_ff.
            ///
            /// # Errors
            /// [`Error::NonFiniteInput`] and the errors of [`feedforward`]; the
            /// state is left unchanged then.
            pub fn reset_reference(&mut self, y: &SVector<f64, N>, reference: &Reference<N>) -> Result<(), Error> {
                if !y.iter().all(|a| a.is_finite()) {
                    return Err(Error::NonFiniteInput);
                }
                #point
                let dy = y - y_ref;
                for (xi, &d) in self.xi.iter_mut().zip(dy.iter()) {
                    *xi = [d, 0.0, d, 0.0, 0.0, 0.0];
                }
                self.rho = [[0.0; 6]; N];
                self.u = [0.0; N];
                #held_reset
                self.u_ff = array(&u_ff);
                self.reference_mode = true;
                Ok(())
            }

            /// One control period in reference mode: the measurement y(k) and
            /// the reference's derivatives r .. r^(5) at t_k in, u(k) out. The
            /// per-axis controller's step runs on the deviation y - y_ref from
            /// the nominal state [`feedforward`] gives (the reference's own part
            /// at rest: r = 0), and its command adds to u_ff (with a delay, the
            /// command for t_k + DELAY, from the reference advanced by its Taylor
            /// polynomial); the sum is saturated and the observers see the
            /// applied deviation. A lost period ([`lost_cycle`](Self::lost_cycle))
            /// predicts with the held deviation.
            ///
            /// # Errors
            /// [`Error::NotOffered`] after [`reset`](Self::reset) (absolute mode),
            /// [`Error::NonFiniteInput`], [`Error::NonFiniteResult`] and the errors
            /// of [`feedforward`]; the state is left unchanged then.
            pub fn step_reference(&mut self, y: &SVector<f64, N>, reference: &Reference<N>) -> Result<SVector<f64, N>, Error> {
                if !self.reference_mode {
                    return Err(Error::NotOffered);
                }
                #point
                let before = self.clone();
                let du = self.step_variant(&(y - y_ref), &SVector::zeros())?;
                let mut u = [0.0; N];
                let mut applied = [0.0; N];
                for (((ui, ai), (&d, &f)), &limit) in u
                    .iter_mut()
                    .zip(applied.iter_mut())
                    .zip(du.iter().zip(u_ff.iter()))
                    .zip(VOLTAGE_LIMIT.iter())
                {
                    *ui = jointgen_runtime::saturate(f + d, limit);
                    *ai = *ui - f;
                }
                if !all_finite(&u) {
                    *self = before;
                    return Err(Error::NonFiniteResult);
                }
                self.u = applied;
                self.u_ff = array(&u_ff);
                Ok(vector(u))
            }
    }
}

/// `last_command` with `body`.
fn last_command(body: &TokenStream) -> TokenStream {
    quote! {
        /// The last applied command.
        pub fn last_command(&self) -> SVector<f64, N> {
            #body
        }
    }
}

/// `set_applied` storing the applied command with `store`.
fn set_applied(store: &TokenStream) -> TokenStream {
    quote! {
        /// The command the drive actually applied in the last period,
        /// where it differs from what [`step`](Self::step) returned (a
        /// limiter outside the module, a current limit, a command
        /// filtered by the drive): the next step predicts with it, so the
        /// observers stay consistent with the plant. Call it between two
        /// steps; the module's own saturation stays in the step.
        ///
        /// # Errors
        /// [`Error::NonFiniteInput`] for a NaN or infinite entry (the
        /// state is left unchanged then).
        pub fn set_applied(&mut self, u: &SVector<f64, N>) -> Result<(), Error> {
            if !u.iter().all(|a| a.is_finite()) {
                return Err(Error::NonFiniteInput);
            }
            #store
            Ok(())
        }
    }
}
