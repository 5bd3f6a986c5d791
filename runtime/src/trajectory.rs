//! C^5 rest-to-rest trajectories with derivatives up to the fifth, for the
//! tracking laws (8) and (55).
//!
//! A move from `a` to `b` over `duration` follows
//! `r(t) = a + (b - a) s(t / duration)` with the degree-11 polynomial
//! `s(x) = 462x^6 - 1980x^7 + 3465x^8 - 3080x^9 + 1386x^10 - 252x^11`
//! (the order-5 smoothstep): s(0) = 0, s(1) = 1 and s^(k) = 0 at both ends
//! for k = 1..5, so r is C^5 everywhere when moves are joined at rest.

use nalgebra::SVector;

use crate::Reference;

/// Coefficients of s(x) from x^6 to x^11.
const S: [f64; 6] = [462.0, -1980.0, 3465.0, -3080.0, 1386.0, -252.0];

/// s(x) and its first five derivatives for x in [0, 1] (clamped outside).
pub fn smoothstep5(x: f64) -> [f64; 6] {
    if x <= 0.0 {
        return [0.0; 6];
    }
    if x >= 1.0 {
        return [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    }
    let mut out = [0.0; 6];
    // d-th derivative of sum_i S[i] x^(6+i)
    for (d, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (i, &c) in S.iter().enumerate() {
            let p = 6 + i;
            // falling factorial p (p-1) ... (p-d+1)
            let mut f = 1.0;
            for k in 0..d {
                f *= (p - k) as f64;
            }
            acc += c * f * powi(x, (p - d) as u32);
        }
        *o = acc;
    }
    out
}

fn powi(x: f64, n: u32) -> f64 {
    let mut r = 1.0;
    for _ in 0..n {
        r *= x;
    }
    r
}

/// One joint's rest-to-rest move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Start time (s).
    pub start: f64,
    /// Duration (s, > 0).
    pub duration: f64,
    /// Start position.
    pub from: f64,
    /// End position.
    pub to: f64,
}

impl Move {
    /// r and its derivatives at time t (held before the start and after the end).
    pub fn at(&self, t: f64) -> [f64; 6] {
        let x = (t - self.start) / self.duration;
        let s = smoothstep5(x);
        let mut out = [0.0; 6];
        let mut scale = self.to - self.from;
        for (o, sd) in out.iter_mut().zip(s) {
            *o = scale * sd;
            scale /= self.duration;
        }
        out[0] += self.from;
        out
    }
}

/// The reference of N joints, each following its own move.
pub fn reference<const N: usize>(moves: &[Move; N], t: f64) -> Reference<N> {
    let mut r = [SVector::<f64, N>::zeros(); 6];
    for (i, m) in moves.iter().enumerate() {
        let v = m.at(t);
        for (d, rd) in r.iter_mut().enumerate() {
            if let (Some(dst), Some(&val)) = (rd.get_mut(i), v.get(d)) {
                *dst = val;
            }
        }
    }
    Reference { r }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn smoothstep_ends_at_rest() {
        let a = smoothstep5(0.0);
        let b = smoothstep5(1.0 - 1e-12);
        assert!(a.iter().all(|x| x.abs() < 1e-12));
        assert!((b[0] - 1.0).abs() < 1e-9);
        for (d, bd) in b.iter().enumerate().skip(1) {
            assert!(bd.abs() < 1e-6, "derivative {d} = {bd}");
        }
    }

    #[test]
    fn derivatives_match_differences() {
        let m = Move {
            start: 0.2,
            duration: 1.5,
            from: -0.3,
            to: 0.9,
        };
        let h = 1e-6;
        for &t in &[0.3, 0.7, 1.1, 1.6] {
            let a = m.at(t);
            let p = m.at(t + h);
            let q = m.at(t - h);
            for d in 0..5 {
                let fd = (p[d] - q[d]) / (2.0 * h);
                let tol = 1e-5 * (1.0 + a[d + 1].abs());
                assert!(
                    (fd - a[d + 1]).abs() < tol,
                    "t {t} d {d}: {fd} vs {}",
                    a[d + 1]
                );
            }
        }
    }
}
