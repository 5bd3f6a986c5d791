//! What a controller does about commands it did not compute in the usual
//! way: the command of the period before still held during a computation
//! delay (`u_held`), and a lost period (`lost_cycle`, every estimator
//! predicting one period with the held commands).

use proc_macro2::TokenStream;
use quote::quote;

use super::controller::{ConstNames, Which};
use crate::emit::names::ident;

/// With a delay the controller keeps u(k-2), the command still applied
/// during the delay of the next period: (its field, its `new`, its reset).
pub(super) fn held_command(delayed: bool) -> (TokenStream, TokenStream, TokenStream) {
    if delayed {
        (
            quote!(u_held: [f64; N],),
            quote!(u_held: [0.0; N],),
            quote!(self.u_held = self.u;),
        )
    } else {
        (TokenStream::new(), TokenStream::new(), TokenStream::new())
    }
}

/// `lost_cycle`: one period of open-loop prediction of every estimator
/// with the held command (no measurement, no reference sample), reading the
/// variant's Phi_e, Gamma_e and Phi_r consts.
pub(super) fn lost_cycle_fn(ids: &[String], has_reverse: bool, delayed: bool) -> TokenStream {
    // with a delay the held command u(k-1) acts for Ts - DELAY and u(k-2)
    // for DELAY; without one, u(k-1) for the whole period
    let tables = |which: Which| {
        let names: Vec<ConstNames> = ids.iter().map(|id| ConstNames::new(which, id)).collect();
        let phi_e = names.iter().map(|c| ident(&c.phi_e));
        let gamma_e = names
            .iter()
            .map(|c| ident(if delayed { &c.gamma_now } else { &c.gamma_e }));
        let phi_r = names.iter().map(|c| ident(&c.phi_r));
        let held = names.iter().map(|c| ident(&c.gamma_held));
        if delayed {
            quote!(([#(#phi_e),*], [#(#gamma_e),*], [#(#phi_r),*], [#(#held),*]))
        } else {
            quote!(([#(#phi_e),*], [#(#gamma_e),*], [#(#phi_r),*]))
        }
    };
    let (pattern, held_terms, shift) = if delayed {
        (
            quote!((phi_e, gamma_e, phi_r, gamma_held)),
            quote!(for ((x, held), (&uh, _)) in xi
                .iter_mut()
                .zip(gamma_held.iter())
                .zip(self.u_held.iter().zip(self.u.iter()))
            {
                for (xe, &h) in x.iter_mut().zip(held.iter()) {
                    *xe += h * uh;
                }
            }),
            quote!(self.u_held = self.u;),
        )
    } else {
        (
            quote!((phi_e, gamma_e, phi_r)),
            TokenStream::new(),
            TokenStream::new(),
        )
    };
    // the tables are bound before the `match` so that no arm's layout (and
    // prettyplease's choice of braces) depends on the length of the names
    let independent = tables(Which::Independent);
    let (reverse_table, reverse) = if has_reverse {
        let t = tables(Which::Reverse);
        (
            quote!(let reverse = #t;),
            quote!(Variant::ReverseLinearization => reverse,),
        )
    } else {
        (
            TokenStream::new(),
            quote!(Variant::ReverseLinearization => return Err(Error::NotOffered),),
        )
    };
    quote! {
        /// A lost control period: the drive held the last command for one
        /// more period and [`step`](Self::step) did not run. Every estimator
        /// predicts one period ahead with the held command (x^ <- Phi_e x^ +
        /// Gamma_e u, the reference observer rho <- Phi_r rho), so the next
        /// step corrects against a measurement two periods after the last
        /// one without mistaking the gap for a disturbance.
        ///
        /// # Errors
        /// [`Error::NonFiniteResult`] when the prediction overflows (the
        /// state is left unchanged then), [`Error::NotOffered`] for a variant
        /// the module does not offer.
        pub fn lost_cycle(&mut self) -> Result<(), Error> {
            let independent = #independent;
            #reverse_table
            let #pattern = match self.variant {
                Variant::Independent => independent,
                #reverse
            };
            let mut xi = self.xi;
            let mut rho = self.rho;
            for ((((x, r), phi), (gamma, &u)), phi_ref) in xi
                .iter_mut()
                .zip(rho.iter_mut())
                .zip(phi_e.iter())
                .zip(gamma_e.iter().zip(self.u.iter()))
                .zip(phi_r.iter())
            {
                let (x0, r0) = (*x, *r);
                for ((xe, (row, &g)), (re, row_ref)) in x
                    .iter_mut()
                    .zip(phi.iter().zip(gamma.iter()))
                    .zip(r.iter_mut().zip(phi_ref.iter()))
                {
                    *xe = row.iter().zip(x0.iter()).map(|(a, b)| a * b).sum::<f64>() + g * u;
                    *re = row_ref.iter().zip(r0.iter()).map(|(a, b)| a * b).sum::<f64>();
                }
            }
            #held_terms
            if !(xi.iter().flatten().all(|v| v.is_finite())
                && rho.iter().flatten().all(|v| v.is_finite()))
            {
                return Err(Error::NonFiniteResult);
            }
            self.xi = xi;
            self.rho = rho;
            #shift
            Ok(())
        }
    }
}
