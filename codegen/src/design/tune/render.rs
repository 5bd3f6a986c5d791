//! What `jointgen tune` prints: the `[design.independent]` tables as TOML
//! (stdout) and the summary of the search with its evidence (stderr).

use std::fmt::Write as _;

use super::{COMFORT_DECAY, HALTON_STARTS, SEARCH_SAMPLES, Shape, TUNE_MAX_POLE_TS, Tuning};

/// `x` rounded to three significant digits, not above `cap`; the value is
/// exactly what its printed digits say.
pub(super) fn round3(x: f64, cap: f64) -> f64 {
    let e = libm::floor(libm::log10(x)) as i32;
    let decimals = (2 - e).max(0) as usize;
    let scale = libm::pow(10.0, f64::from(2 - e));
    let mut r = libm::round(x * scale) / scale;
    if r > cap {
        r = libm::floor(x * scale) / scale;
    }
    format!("{r:.decimals$}").parse().unwrap_or(r)
}

/// A number as a TOML float: `800.0`, `21.1`.
pub(super) fn toml_float(x: f64) -> String {
    let s = format!("{x}");
    if s.contains(['.', 'e', 'E', 'i', 'N']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML key: bare when it can be.
pub(super) fn toml_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("{k:?}")
    }
}

pub(super) fn fmt_rho(r: Option<f64>) -> String {
    match r {
        Some(r) if r.is_finite() => format!("{r:.6}"),
        _ => "n/a".into(),
    }
}

impl Tuning {
    /// One summary line per changed plant.
    pub(super) fn plant_lines(&self) -> String {
        let mut s = String::new();
        for v in &self.robust {
            let _ = writeln!(
                s,
                "  plant with {}: spectral radius {:.6}{} (sample {} of {})",
                v.label,
                v.radius,
                if v.radius < 1.0 {
                    " < 1"
                } else {
                    " >= 1: UNSTABLE"
                },
                v.worst_index,
                self.samples
            );
        }
        s
    }

    /// The keys of the description's `[design.independent]` the printed
    /// table keeps: the domain the search designed in, the box `check`
    /// verifies, the command-noise bound the search kept to.
    fn kept_keys(&self, s: &mut String) {
        if self.discrete {
            let _ = writeln!(s, "controller_domain = \"discrete\"");
        }
        if let Some(factors) = &self.robust_box {
            let parts: Vec<String> = factors
                .iter()
                .map(|&(f, lo, hi)| {
                    format!("{} = [{}, {}]", f.name(), toml_float(lo), toml_float(hi))
                })
                .collect();
            let _ = writeln!(s, "robust = {{ {} }}", parts.join(", "));
        }
        if let Some(bound) = self.max_u_noise {
            let _ = writeln!(s, "max_u_noise = {}", toml_float(bound));
        }
    }

    /// The `[design.independent]` tables as TOML, commented with the
    /// achieved radius and the command that redoes them: paste them in place
    /// of the description's `[design.independent]` tables.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# From `jointgen tune {}{}` (rerun it to redo this tuning).",
            self.description, self.flags
        );
        let _ = writeln!(
            s,
            "# Pole radii in rad/s; the reference observer is 2.5x the controller."
        );
        let nominal_stable = self.spectral_radius < 1.0;
        if nominal_stable {
            let _ = writeln!(
                s,
                "# Coupled check: spectral radius {:.6}, the largest over the {} workspace",
                self.spectral_radius, self.samples
            );
            let _ = writeln!(
                s,
                "# samples (sample {}); the slowest mode decays at {:.1} rad/s.",
                self.worst_index,
                -libm::log(self.spectral_radius) / self.ts
            );
            if let Some(rms) = &self.u_noise_rms {
                let figures: Vec<String> = self
                    .axes
                    .iter()
                    .zip(rms)
                    .map(|(a, u)| format!("{} {:.3}", a.joint, u))
                    .collect();
                let _ = writeln!(
                    s,
                    "# RMS of u from the declared sensor noise there (V): {}.",
                    figures.join(", ")
                );
            }
        } else {
            let _ = writeln!(
                s,
                "# UNSTABLE: no stable tuning was found. The best has spectral radius {:.6}",
                self.spectral_radius
            );
            let _ = writeln!(
                s,
                "# >= 1 (sample {} of {}): it fails the coupled check; see the evidence that",
                self.worst_index, self.samples
            );
            let _ = writeln!(s, "# `jointgen tune` prints on stderr.");
        }
        for v in &self.robust {
            let _ = writeln!(
                s,
                "# On the plant with {}: spectral radius {:.6} (sample {}){}.",
                v.label,
                v.radius,
                v.worst_index,
                if v.radius < 1.0 { "" } else { ": UNSTABLE" }
            );
        }
        if nominal_stable && !self.stable {
            let _ = writeln!(
                s,
                "# UNSTABLE on a changed plant: the search found no tuning stable on every plant;"
            );
            let _ = writeln!(
                s,
                "# these tables pass `jointgen check` (the nominal plant), not the changed one."
            );
        }
        let _ = writeln!(s, "[design.independent]");
        self.kept_keys(&mut s);
        match (nominal_stable, self.warn) {
            (true, true) => {
                let _ = writeln!(
                    s,
                    "# (the description's coupled_check = \"warn\" is not needed: this tuning passes)"
                );
            }
            (false, true) => {
                let _ = writeln!(
                    s,
                    "# Kept from the description: no stable tuning exists for it (the evidence"
                );
                let _ = writeln!(
                    s,
                    "# is in the summary of `jointgen tune`), so the coupled check only warns."
                );
                let _ = writeln!(s, "coupled_check = \"warn\"");
            }
            (false, false) => {
                let _ = writeln!(
                    s,
                    "# To generate anyway, with a loud warning and the reason in a comment:"
                );
                let _ = writeln!(s, "# coupled_check = \"warn\"");
            }
            (true, false) => {}
        }
        if self.axes.iter().all(|a| !a.m0_given) {
            let _ = writeln!(s, "# m0: the workspace mean of M_ii (the default).");
        }
        for a in &self.axes {
            let _ = writeln!(s);
            let _ = writeln!(s, "[design.independent.joint.{}]", toml_key(&a.joint));
            if a.shape[1] == Shape::Kalman {
                let _ = writeln!(
                    s,
                    "# resonance {:.1} rad/s: controller {:.2}x, Kalman observer",
                    a.resonance,
                    a.controller / a.resonance,
                );
            } else {
                let _ = writeln!(
                    s,
                    "# resonance {:.1} rad/s: controller {:.2}x, observer {:.2}x",
                    a.resonance,
                    a.controller / a.resonance,
                    a.observer / a.resonance
                );
            }
            if a.m0_given {
                let _ = writeln!(s, "m0 = {}", toml_float(a.m0));
            }
            let _ = writeln!(s, "controller_poles = {}", a.shape[0].toml(5, a.controller));
            if a.shape[1] == Shape::Kalman {
                let _ = writeln!(s, "observer_kalman = {}", a.shape[1].toml(6, a.observer));
            } else {
                let _ = writeln!(s, "observer_poles = {}", a.shape[1].toml(6, a.observer));
            }
            let _ = writeln!(
                s,
                "reference_poles = {}",
                a.shape[1].reference().toml(6, a.reference)
            );
        }
        s
    }

    /// What was found and tried, for stderr: the radius and worst sample,
    /// the starts, the objective's two phases; when no stable tuning was
    /// found the evidence and what would make a stable tuning exist.
    pub fn summary(&self) -> String {
        let mut s = self.search_lines();
        s.push_str(&self.axis_table());
        s.push_str(&self.verdict());
        s
    }

    /// The settings, samples, starts and phases of the search.
    fn search_lines(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "tune `{}`: {} axes, Ts = {} s, every pole |s| Ts <= {TUNE_MAX_POLE_TS}",
            self.robot,
            self.axes.len(),
            self.ts
        );
        match &self.baseline {
            Ok(r) => {
                let _ = writeln!(
                    s,
                    "the description's own settings: spectral radius {r:.6}{}",
                    if *r < 1.0 { "" } else { " (unstable)" }
                );
            }
            Err(why) => {
                let _ = writeln!(s, "the description's own settings: {why}");
            }
        }
        let first = SEARCH_SAMPLES.min(self.samples);
        let seeded = first * (1 + self.robust.len());
        let extra = &self.search_samples[seeded.min(self.search_samples.len())..];
        let _ = writeln!(
            s,
            "search samples: {} of {}{} (the first {first}{}{})",
            self.search_samples.len(),
            self.samples * (1 + self.robust.len()),
            if self.robust.is_empty() {
                String::new()
            } else {
                format!(
                    ", {} per plant; index k S + s is sample s of plant k, 0 the nominal one",
                    self.samples
                )
            },
            if self.robust.is_empty() {
                ""
            } else {
                " of every plant"
            },
            if extra.is_empty() {
                String::new()
            } else {
                format!(" and, from the verifications, {extra:?}")
            }
        );
        let _ = writeln!(
            s,
            "screened {} starts ({} pole patterns{} x the defaults, staggered observer speeds, {HALTON_STARTS} Halton points); the best:",
            self.starts.len(),
            self.patterns,
            if self.patterns > 4 {
                " (2 of them Kalman observers of the declared sensors)"
            } else {
                ""
            }
        );
        for (k, st) in self.starts.iter().enumerate() {
            let Some(first) = st.first else {
                continue;
            };
            let _ = writeln!(
                s,
                "  {:<70} rho {} -> {first:.6}{}{}",
                st.label,
                fmt_rho(st.initial),
                st.second.map_or(String::new(), |f| format!(" -> {f:.6}")),
                if k == self.best_start {
                    " (refined)"
                } else {
                    ""
                }
            );
        }
        let _ = writeln!(s, "smallest rho found: {:.6} (all samples)", self.refined);
        if self.refined < 1.0 {
            let cap = self.refined.max(libm::exp(-COMFORT_DECAY * self.ts));
            match self.performance {
                Some(p) => {
                    let _ = writeln!(
                        s,
                        "faster controllers within rho <= {cap:.6}: rho {p:.6}, controllers {:.2}x faster (geometric mean)",
                        self.speedup
                    );
                }
                None => {
                    let _ = writeln!(s, "faster controllers within rho <= {cap:.6}: none found");
                }
            }
        }
        let _ = writeln!(s, "{} candidates evaluated", self.evaluations);
        s
    }

    /// One line per axis: the tuned radii.
    fn axis_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "joint              resonance  controller          observer            reference"
        );
        for a in &self.axes {
            // a Kalman observer's number is its disturbance intensity
            let ratio = if a.shape[1] == Shape::Kalman {
                "(N m/s^.5)".to_string()
            } else {
                format!("({:.2}x)", a.observer / a.resonance)
            };
            let _ = writeln!(
                s,
                "{:<18} {:<10.2} {:<8} ({:.2}x)    {:<8} {ratio}  {} ({}/{})",
                a.joint,
                a.resonance,
                toml_float(a.controller),
                a.controller / a.resonance,
                toml_float(a.observer),
                toml_float(a.reference),
                a.shape[0].name(),
                a.shape[1].name()
            );
        }
        s
    }

    /// The coupled radius of the tuning; when it is not stable on every
    /// plant, what would make it so (the evidence).
    fn verdict(&self) -> String {
        let mut s = String::new();
        let q = self
            .axes
            .iter()
            .zip(&self.worst_sample)
            .map(|(a, v)| format!("{} = {v:.4}", a.joint))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(s);
        if self.spectral_radius < 1.0 {
            let _ = writeln!(
                s,
                "coupled check: spectral radius {:.6} < 1 (margin {:.6}; slowest decay {:.1} rad/s) at {q} (sample {} of {})",
                self.spectral_radius,
                1.0 - self.spectral_radius,
                -libm::log(self.spectral_radius) / self.ts,
                self.worst_index,
                self.samples
            );
            s.push_str(&self.plant_lines());
            if !self.stable {
                let _ = writeln!(
                    s,
                    "NO TUNING FOUND THAT IS STABLE ON EVERY PLANT: the nominal plant is stable, a changed one is not; milder changes, a shorter design.sample_time (faster observers) or motor-side sensing (`measured = \"motor\"`) may make one exist"
                );
            }
            return s;
        }
        s.push_str(&self.plant_lines());
        let _ = writeln!(
            s,
            "NO STABLE TUNING FOUND: the smallest spectral radius is {:.6} >= 1, at {q} (sample {} of {})",
            self.spectral_radius, self.worst_index, self.samples
        );
        let _ = writeln!(s, "evidence:");
        let _ = writeln!(s, "  every start above ended unstable; the couplings:");
        for l in &self.coupling {
            let _ = writeln!(s, "    {l}");
        }
        let _ = writeln!(
            s,
            "  each axis alone (couplings removed, over its own M_ii range), best rho:"
        );
        for a in &self.alone {
            let _ = write!(
                s,
                "    {:<18} M_ii {:.4} .. {:.4} ({:.1}x): {:.6}",
                a.joint,
                a.range.0,
                a.range.1,
                a.range.1 / a.range.0,
                a.radius
            );
            match a.radius_mid {
                Some(r) => {
                    let _ = writeln!(
                        s,
                        "  UNSTABLE even alone; with m0 = {:.4} (the geometric midpoint): {r:.6}",
                        libm::sqrt(a.range.0 * a.range.1)
                    );
                }
                None => {
                    let _ = writeln!(s);
                }
            }
        }
        let _ = writeln!(
            s,
            "what would make a stable tuning exist (best rho of a shorter search with one change each):"
        );
        for e in &self.experiments {
            let _ = writeln!(
                s,
                "  {:<66} rho {:.6}{}",
                e.change,
                e.radius,
                if e.radius < 1.0 { "  stable" } else { "" }
            );
        }
        let helps: Vec<&str> = self
            .experiments
            .iter()
            .filter(|e| e.radius < 1.0)
            .map(|e| e.change.as_str())
            .collect();
        if helps.is_empty() {
            let _ = writeln!(
                s,
                "  none of these suffices alone: combine them, narrow the joint ranges where M_ii varies most, or measure on the motor side"
            );
        } else {
            let _ = writeln!(s, "  so: {}", helps.join("; or "));
        }
        s
    }
}
