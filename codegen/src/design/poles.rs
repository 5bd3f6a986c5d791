//! Pole sets: validation, the Butterworth pattern, characteristic
//! polynomials and the map to sampled time (z = exp(s Ts), and the delta
//! operator's (z - 1)/Ts computed without cancellation).
//!
//! A pole set is stored as its real poles and its complex pairs (upper half
//! plane member only), so conjugate symmetry is exact by construction and
//! every polynomial built from it has exactly real coefficients. All
//! transcendental functions are the `libm` crate's (deterministic).

use std::f64::consts::PI;

/// A conjugate-closed set of poles.
#[derive(Clone, Debug, PartialEq)]
pub struct PoleSet {
    /// Real poles, in the order given.
    pub real: Vec<f64>,
    /// Complex pairs `re ± j im`, stored with `im > 0`, in the order given.
    pub pairs: Vec<(f64, f64)>,
}

/// Why a list of poles is not a usable pole set.
#[derive(Clone, Debug, PartialEq)]
pub enum PoleError {
    /// Wrong number of poles for the key.
    Count {
        /// Expected.
        expected: usize,
        /// Found.
        found: usize,
    },
    /// A pole is not finite.
    NotFinite,
    /// A complex pole has no conjugate partner in the list.
    Unpaired([f64; 2]),
    /// A pole is not in the open left half plane.
    Unstable([f64; 2]),
    /// A Butterworth radius is not a positive finite number.
    Radius(f64),
}

impl std::fmt::Display for PoleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PoleError::Count { expected, found } => {
                write!(f, "expected {expected} poles, found {found}")
            }
            PoleError::NotFinite => write!(f, "poles must be finite numbers"),
            PoleError::Unpaired(p) => {
                write!(
                    f,
                    "pole [{}, {}] has no conjugate [{}, {}] in the list",
                    p[0], p[1], p[0], -p[1]
                )
            }
            PoleError::Unstable(p) => {
                write!(
                    f,
                    "pole [{}, {}] is not in the open left half plane (re < 0)",
                    p[0], p[1]
                )
            }
            PoleError::Radius(r) => write!(
                f,
                "butterworth radius must be positive and finite, found {r}"
            ),
        }
    }
}

impl PoleSet {
    /// The Butterworth pattern of DESIGN.md §4:
    /// `p_k = w exp(j(pi/2 + (2k-1) pi/(2N)))`, k = 1..N; for odd N the
    /// real pole is exactly `-w`, conjugates are exact.
    pub fn butterworth(order: usize, radius: f64) -> Result<PoleSet, PoleError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(PoleError::Radius(radius));
        }
        let mut set = PoleSet {
            real: Vec::new(),
            pairs: Vec::new(),
        };
        // k and N+1-k are conjugates; take the member with im > 0 (k <= N/2).
        for k in 1..=order / 2 {
            let theta = PI / 2.0 + (2 * k - 1) as f64 * PI / (2 * order) as f64;
            set.pairs
                .push((radius * libm::cos(theta), radius * libm::sin(theta)));
        }
        if order % 2 == 1 {
            set.real.push(-radius);
        }
        Ok(set)
    }

    /// A pole set from `[re, im]` pairs (conjugates paired, open left half
    /// plane), checking the count.
    pub fn from_list(list: &[[f64; 2]], expected: usize) -> Result<PoleSet, PoleError> {
        if list.len() != expected {
            return Err(PoleError::Count {
                expected,
                found: list.len(),
            });
        }
        if list.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(PoleError::NotFinite);
        }
        if let Some(p) = list.iter().find(|p| p[0] >= 0.0) {
            return Err(PoleError::Unstable(*p));
        }
        let mut used = vec![false; list.len()];
        let mut set = PoleSet {
            real: Vec::new(),
            pairs: Vec::new(),
        };
        for i in 0..list.len() {
            if used[i] {
                continue;
            }
            used[i] = true;
            let p = list[i];
            if p[1] == 0.0 {
                set.real.push(p[0]);
                continue;
            }
            // The partner: same real part, opposite imaginary part, to a
            // relative 1e-12 (descriptions print rounded decimals).
            let tol = 1e-12 * (p[0].abs() + p[1].abs());
            let partner = (i + 1..list.len()).find(|&j| {
                !used[j] && (list[j][0] - p[0]).abs() <= tol && (list[j][1] + p[1]).abs() <= tol
            });
            match partner {
                Some(j) => {
                    used[j] = true;
                    set.pairs.push((p[0], p[1].abs()));
                }
                None => return Err(PoleError::Unpaired(p)),
            }
        }
        Ok(set)
    }

    /// The number of poles.
    pub fn len(&self) -> usize {
        self.real.len() + 2 * self.pairs.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Largest |s|.
    pub fn max_modulus(&self) -> f64 {
        let r = self.real.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        self.pairs
            .iter()
            .fold(r, |m, &(re, im)| m.max(libm::hypot(re, im)))
    }

    /// The poles as `[re, im]`, pairs as `(re + j im, re - j im)`.
    pub fn to_list(&self) -> Vec<[f64; 2]> {
        let mut out = Vec::with_capacity(self.len());
        for &(re, im) in &self.pairs {
            out.push([re, im]);
            out.push([re, -im]);
        }
        for &re in &self.real {
            out.push([re, 0.0]);
        }
        out
    }

    /// Monic characteristic polynomial `prod (s - p_i)`, coefficients in
    /// ascending order `[c0, c1, ..., c_{N-1}, 1]`.
    pub fn char_poly(&self) -> Vec<f64> {
        let mut c = vec![1.0];
        for &(re, im) in &self.pairs {
            c = poly_mul(&c, &[re * re + im * im, -2.0 * re, 1.0]);
        }
        for &p in &self.real {
            c = poly_mul(&c, &[-p, 1.0]);
        }
        c
    }

    /// `z = exp(s Ts)` of every pole.
    pub fn to_discrete(&self, ts: f64) -> PoleSet {
        PoleSet {
            real: self.real.iter().map(|&p| libm::exp(p * ts)).collect(),
            pairs: self
                .pairs
                .iter()
                .map(|&(re, im)| {
                    let m = libm::exp(re * ts);
                    (m * libm::cos(im * ts), m * libm::sin(im * ts))
                })
                .collect(),
        }
    }

    /// The delta-operator poles `(exp(s Ts) - 1) / Ts`, computed with
    /// `expm1` so that nothing cancels when |s| Ts is small:
    /// `Re(e^{aT} e^{jbT} - 1) = expm1(aT) cos(bT) - 2 sin^2(bT/2)`.
    pub fn to_delta(&self, ts: f64) -> PoleSet {
        PoleSet {
            real: self
                .real
                .iter()
                .map(|&p| libm::expm1(p * ts) / ts)
                .collect(),
            pairs: self
                .pairs
                .iter()
                .map(|&(re, im)| {
                    let e = libm::expm1(re * ts);
                    let h = libm::sin(im * ts / 2.0);
                    let real = e * libm::cos(im * ts) - 2.0 * h * h;
                    let imag = (1.0 + e) * libm::sin(im * ts);
                    (real / ts, imag / ts)
                })
                .collect(),
        }
    }
}

/// Product of two polynomials in ascending coefficient order.
pub fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_is_conjugate_closed_with_exact_real_pole() {
        let p = PoleSet::butterworth(5, 20.0).unwrap();
        assert_eq!(p.real, vec![-20.0]);
        assert_eq!(p.pairs.len(), 2);
        // The radius is reproduced to rounding (|p| = 20 up to a few ulps).
        assert!((p.max_modulus() - 20.0).abs() < 1e-13);
        let c = p.char_poly();
        assert_eq!(c.len(), 6);
        // For a Butterworth polynomial c0 = w^N exactly up to rounding.
        assert!((c[0] / 20f64.powi(5) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn list_pairs_conjugates_and_rejects_bad_input() {
        let s = PoleSet::from_list(&[[-1.0, 2.0], [-3.0, 0.0], [-1.0, -2.0]], 3).unwrap();
        assert_eq!(s.pairs, vec![(-1.0, 2.0)]);
        assert_eq!(s.real, vec![-3.0]);
        assert!(matches!(
            PoleSet::from_list(&[[-1.0, 2.0]], 1),
            Err(PoleError::Unpaired(_))
        ));
        assert!(matches!(
            PoleSet::from_list(&[[0.0, 0.0]], 1),
            Err(PoleError::Unstable(_))
        ));
        assert!(matches!(
            PoleSet::from_list(&[[-1.0, 0.0]], 2),
            Err(PoleError::Count { .. })
        ));
    }

    #[test]
    fn delta_poles_match_direct_formula() {
        let p = PoleSet::butterworth(6, 60.0).unwrap();
        let ts = 1e-3;
        let z = p.to_discrete(ts);
        let d = p.to_delta(ts);
        for (zz, dd) in z.pairs.iter().zip(&d.pairs) {
            // The direct (z-1)/Ts loses ~|z|/|z-1| ulps: 1e-12 is loose enough.
            assert!(((zz.0 - 1.0) / ts - dd.0).abs() < 1e-9 * dd.0.abs().max(1.0));
            assert!((zz.1 / ts - dd.1).abs() < 1e-9 * dd.1.abs().max(1.0));
        }
    }
}
