//! The two scalar types of generated modules, f64 (the default) and f32
//! (`[emit] float = "f32"`): what the emitted code asks of them, in one
//! sealed trait, so the helpers of the crate root serve both.

use core::ops::{Add, Mul, Neg, Sub};

mod sealed {
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for f32 {}
}

/// `f64` or `f32`: the scalar of a generated module.
pub trait Real:
    sealed::Sealed
    + nalgebra::Scalar
    + Copy
    + PartialOrd
    + Neg<Output = Self>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
{
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// `self * b + c`, one fused multiply-add where that is a single
    /// instruction (see [`mul_add`](crate::mul_add)).
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// `self * b + c` rounded once, on every target: std's `mul_add` (one
    /// instruction where the code is compiled with FMA, as in
    /// [`isa::dispatch`](crate::isa::dispatch)'s fast copy), `libm::fma`
    /// without std.
    fn fused_mul_add(self, b: Self, c: Self) -> Self;
}

macro_rules! real {
    ($t:ty, $fma:path) => {
        impl Real for $t {
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }

            #[inline(always)]
            fn mul_add(self, b: Self, c: Self) -> Self {
                #[cfg(all(feature = "std", target_feature = "fma"))]
                {
                    <$t>::mul_add(self, b, c)
                }
                #[cfg(not(all(feature = "std", target_feature = "fma")))]
                {
                    self * b + c
                }
            }

            #[inline(always)]
            fn fused_mul_add(self, b: Self, c: Self) -> Self {
                #[cfg(feature = "std")]
                {
                    <$t>::mul_add(self, b, c)
                }
                #[cfg(not(feature = "std"))]
                {
                    $fma(self, b, c)
                }
            }
        }
    };
}

real!(f64, libm::fma);
real!(f32, libm::fmaf);
