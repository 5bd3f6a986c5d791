//! Deterministic measurement noise: SplitMix64 (Steele, Lea, Flood 2014)
//! seeded with the scenario's `seed`, uniforms from its top 53 bits, and
//! standard normals by the Box-Muller transform (both values of each pair
//! used, in order). Same seed, same sequence, on every machine: only IEEE
//! arithmetic and libm's `log`, `sqrt`, `sincos`.

use crate::runtime::libm;

/// A stream of standard normal samples.
#[derive(Debug, Clone)]
pub struct Gaussian {
    state: u64,
    spare: Option<f64>,
}

impl Gaussian {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Gaussian {
            state: seed,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: never 0, so the logarithm below is finite.
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// The next standard normal sample.
    pub fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let a = self.uniform();
        let b = self.uniform();
        let radius = libm::sqrt(-2.0 * libm::log(a));
        let (s, c) = libm::sincos(core::f64::consts::TAU * b);
        self.spare = Some(radius * s);
        radius * c
    }
}

#[cfg(test)]
mod tests {
    use super::Gaussian;

    #[test]
    fn moments_of_a_long_stream() {
        let mut g = Gaussian::new(7);
        let n = 200_000;
        let (mut m1, mut m2) = (0.0, 0.0);
        for _ in 0..n {
            let z = g.sample();
            m1 += z;
            m2 += z * z;
        }
        let mean = m1 / n as f64;
        let var = m2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }

    #[test]
    fn same_seed_same_stream() {
        let mut a = Gaussian::new(3);
        let mut b = Gaussian::new(3);
        let mut c = Gaussian::new(4);
        let (x, y, z) = (a.sample(), b.sample(), c.sample());
        assert_eq!(x.to_bits(), y.to_bits());
        assert_ne!(x.to_bits(), z.to_bits());
    }
}
