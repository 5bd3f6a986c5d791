//! One generated function, two instruction sets: what makes the portable
//! build (`cargo build --release`, no `target-cpu`) run the graph functions
//! as fast as a `-C target-cpu=native` build on the CPUs that have AVX2 and
//! FMA.
//!
//! The x86-64 baseline has neither: every fused product of the emitted code
//! is then a multiply and an add, and every two-operand SSE2 instruction
//! that must keep an operand needs a register copy (panda's control (6):
//! 2.62x the native build, docs/firmware.md). Each graph function of a
//! generated module is therefore written once, generic over an [`Arith`]
//! (how `mul_add` and its two relatives are computed), and its public entry
//! calls [`dispatch`] with the two instantiations: [`Fused`] compiled for
//! AVX2 + FMA where the running CPU has them, [`Split`] otherwise. The
//! generated code holds no `unsafe`; the one call that needs it, into the
//! AVX2 + FMA copy after the CPU was asked, is in this module.
//!
//! Where the choice is already made at compile time there is no runtime
//! test and no second copy: with the features enabled for the whole build
//! (`-C target-cpu=native` or `x86-64-v3`), on other architectures, and
//! without the `std` feature (no CPU detection in `core`), [`dispatch`] is
//! a direct call of [`Split`]'s copy, whose [`mul_add`](crate::mul_add)
//! fuses when the build has FMA.
//!
//! Results: the [`Fused`] copy rounds each fused product once, as the
//! native build does, so a portable binary gives the native build's
//! results on an AVX2 + FMA CPU and the unfused ones elsewhere; the two
//! differ in the last bits only. [`force_baseline`] makes a process run the
//! baseline copy everywhere (results that do not depend on the CPU, and
//! the tests of that copy on a machine that has FMA).

use crate::Real;

/// How the fused operations of one copy of a generated function are
/// computed. Sealed: [`Fused`] and [`Split`] are the two there are.
pub trait Arith: sealed::Sealed {
    /// `a * b + c`.
    fn mul_add<T: Real>(a: T, b: T, c: T) -> T;
    /// `c - a * b`.
    fn neg_mul_add<T: Real>(a: T, b: T, c: T) -> T;
    /// `a * b - c`.
    fn mul_sub<T: Real>(a: T, b: T, c: T) -> T;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Fused {}
    impl Sealed for super::Split {}
}

/// Rounded once ([`Real::fused_mul_add`]): the copy [`dispatch`] runs
/// compiled for AVX2 + FMA, where each is one `vfmadd` instruction.
#[derive(Debug, Clone, Copy)]
pub enum Fused {}

/// [`crate::mul_add`] and its relatives: fused where the build has FMA
/// enabled, a multiply and an add otherwise (the baseline copy).
#[derive(Debug, Clone, Copy)]
pub enum Split {}

impl Arith for Fused {
    #[inline(always)]
    fn mul_add<T: Real>(a: T, b: T, c: T) -> T {
        a.fused_mul_add(b, c)
    }
    #[inline(always)]
    fn neg_mul_add<T: Real>(a: T, b: T, c: T) -> T {
        (-a).fused_mul_add(b, c)
    }
    #[inline(always)]
    fn mul_sub<T: Real>(a: T, b: T, c: T) -> T {
        a.fused_mul_add(b, -c)
    }
}

impl Arith for Split {
    #[inline(always)]
    fn mul_add<T: Real>(a: T, b: T, c: T) -> T {
        crate::mul_add(a, b, c)
    }
    #[inline(always)]
    fn neg_mul_add<T: Real>(a: T, b: T, c: T) -> T {
        crate::neg_mul_add(a, b, c)
    }
    #[inline(always)]
    fn mul_sub<T: Real>(a: T, b: T, c: T) -> T {
        crate::mul_sub(a, b, c)
    }
}

/// Runs `fused` compiled for AVX2 + FMA when the build leaves that choice to
/// run time (std, x86-64, FMA not enabled at compile time) and the CPU has
/// both; `split` otherwise. Both must compute the same function: the
/// generated modules pass one body instantiated with [`Fused`] and with
/// [`Split`]. The test reads a flag std caches after the first call (a load
/// and a bit test).
#[inline(always)]
pub fn dispatch<R>(fused: impl FnOnce() -> R, split: impl FnOnce() -> R) -> R {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
    {
        if fused_copy_runs() {
            #[allow(unsafe_code)]
            // SAFETY: `avx2_fma` only requires that the CPU has AVX2 and FMA;
            // `fused_copy_runs` is true only where std detected both.
            return unsafe { avx2_fma(fused) };
        }
        split()
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma"))))]
    {
        let _ = fused;
        split()
    }
}

#[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
static BASELINE_ONLY: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);

/// From now on, in this process, [`dispatch`] runs the baseline copy even on
/// a CPU with AVX2 and FMA (`true`), or chooses by the CPU again
/// (`false`, the default). A no-op where the choice is made at compile time.
pub fn force_baseline(on: bool) {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
    BASELINE_ONLY.store(on, core::sync::atomic::Ordering::Relaxed);
    #[cfg(not(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma"))))]
    let _ = on;
}

/// Whether [`dispatch`] runs the copy compiled for AVX2 + FMA, i.e. it
/// decides at run time, the CPU has both and [`force_baseline`] is off.
#[must_use]
pub fn fused_copy_runs() -> bool {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
    {
        !BASELINE_ONLY.load(core::sync::atomic::Ordering::Relaxed)
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma"))))]
    {
        false
    }
}

/// `f()` compiled with AVX2 and FMA enabled: the generated body is inlined
/// here (it is `#[inline(always)]`), so all of it uses the VEX encoding and
/// its [`Fused`] products become `vfmadd` instructions.
#[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
#[target_feature(enable = "avx2,fma")]
fn avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (1 + e)(1 - e) - 1 = -e^2 exactly: one rounding keeps it, two lose
    /// it (1 - e^2 rounds to 1 for e = 2^-30).
    const E: f64 = 1.0 / 1_073_741_824.0;

    #[test]
    fn fused_rounds_once_and_split_follows_the_build() {
        let fused = Fused::mul_add(1.0 + E, 1.0 - E, -1.0);
        assert!((fused + E * E).abs() <= 1e-3 * E * E, "{fused}");
        assert!((Fused::neg_mul_add(1.0 + E, 1.0 - E, 1.0) - E * E).abs() <= 1e-3 * E * E);
        assert!((Fused::mul_sub(1.0 + E, 1.0 - E, 1.0) + E * E).abs() <= 1e-3 * E * E);
        let split = Split::mul_add(1.0 + E, 1.0 - E, -1.0);
        if cfg!(all(feature = "std", target_feature = "fma")) {
            assert!((split + E * E).abs() <= 1e-3 * E * E, "{split}");
        } else {
            assert!(split.abs() <= 1e-3 * E * E, "{split}");
        }
    }

    /// One test, so that no other test of this binary sees the switch.
    #[test]
    fn dispatch_runs_the_copy_the_cpu_and_the_switch_allow() {
        let which = || dispatch(|| "fused", || "split");
        let runtime_choice = cfg!(all(
            feature = "std",
            target_arch = "x86_64",
            not(target_feature = "fma")
        ));
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        let cpu = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        let cpu = false;
        let expected = if runtime_choice && cpu {
            "fused"
        } else {
            "split"
        };
        assert_eq!(which(), expected);
        assert_eq!(fused_copy_runs(), expected == "fused");
        force_baseline(true);
        assert_eq!(which(), "split");
        assert!(!fused_copy_runs());
        force_baseline(false);
        assert_eq!(which(), expected);
    }
}
