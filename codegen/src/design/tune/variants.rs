//! The changed plants `jointgen tune` stabilises besides the nominal one
//! (`--payload`, `--stiffness`: each change alone and, with both, together;
//! `--vary`: every corner of a box of drive-data and payload factors) and
//! the error a tuning that is not stable on every plant ends in.

use std::path::Path;

use super::{PlantVariant, Tuning};
use crate::diagnostic::Diagnostic;
use crate::dynamics::workspace;
use crate::error::Error;
use crate::robot::{PlantChange, Robot, VaryFactor};

/// The plant variants of `--payload SCALE` (the body of the last joint in
/// joint order, mass and inertia about the COM, scaled) and `--stiffness
/// SCALE` (every K scaled): each change alone and, with both, both
/// together, with their workspace facts. A variant whose M(q) is not
/// positive definite is an input error naming the change.
pub fn plant_variants(
    robot: &Robot,
    payload: Option<f64>,
    stiffness: Option<f64>,
) -> Result<Vec<PlantVariant>, Error> {
    let mut changes = Vec::new();
    if let Some(p) = payload {
        changes.push((p, 1.0, format!("--payload {p}")));
    }
    if let Some(k) = stiffness {
        changes.push((1.0, k, format!("--stiffness {k}")));
    }
    if let (Some(p), Some(k)) = (payload, stiffness) {
        changes.push((p, k, format!("--payload {p} --stiffness {k}")));
    }
    changes
        .into_iter()
        .map(|(p, k, label)| {
            let change = PlantChange {
                payload: p,
                stiffness: k,
                ..PlantChange::NONE
            };
            changed_plant(robot, &change, label)
        })
        .collect()
}

/// The robot with `change` and its workspace facts, labelled; a changed
/// M(q) that is not positive definite is an input error naming the change.
fn changed_plant(
    robot: &Robot,
    change: &PlantChange,
    label: String,
) -> Result<PlantVariant, Error> {
    let changed = robot.with_plant_change(change);
    let facts = workspace::facts(&changed).map_err(|e| match e {
        Error::Invalid(mut ds) => {
            for d in &mut ds.0 {
                d.message = format!("on the plant with {label}: {}", d.message);
            }
            Error::Invalid(ds)
        }
        other => other,
    })?;
    Ok(PlantVariant {
        label,
        robot: changed,
        facts,
    })
}

/// The box of `--vary J=0.9..1.1,G=0.9..1.1,T=0.5..2,K=0.8..1.2,payload=1..2`:
/// per factor its range `lo ..= hi` (a single value `NAME=V` is the range
/// `V..V`), in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// (factor, lo, hi).
    pub factors: Vec<(VaryFactor, f64, f64)>,
}

impl Vary {
    /// Parses the `--vary` text; each value finite within `range`, `lo <=
    /// hi`, each factor at most once. The error says which part is wrong.
    pub fn parse(text: &str, range: (f64, f64)) -> Result<Vary, String> {
        let names = VaryFactor::ALL.map(VaryFactor::name).join(", ");
        let mut factors: Vec<(VaryFactor, f64, f64)> = Vec::new();
        for part in text.split(',').map(str::trim) {
            let Some((name, value)) = part.split_once('=') else {
                return Err(format!(
                    "`{part}`: expected NAME=LO..HI or NAME=VALUE (NAME one of {names})"
                ));
            };
            let name = name.trim();
            let Some(factor) = VaryFactor::ALL.into_iter().find(|f| f.name() == name) else {
                return Err(format!(
                    "`{name}` is not a factor `--vary` knows: one of {names}"
                ));
            };
            if factors.iter().any(|(f, _, _)| *f == factor) {
                return Err(format!("`{name}` is given twice"));
            }
            let number = |t: &str| -> Result<f64, String> {
                let (lo, hi) = range;
                match t.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
                    Ok(v) => Err(format!("`{part}`: {v} is not within {lo} .. {hi}")),
                    Err(_) => Err(format!("`{part}`: `{}` is not a number", t.trim())),
                }
            };
            let (lo, hi) = match value.split_once("..") {
                Some((a, b)) => (number(a)?, number(b)?),
                None => {
                    let v = number(value)?;
                    (v, v)
                }
            };
            if lo > hi {
                return Err(format!("`{part}`: the range runs backwards ({lo} > {hi})"));
            }
            factors.push((factor, lo, hi));
        }
        Ok(Vary { factors })
    }

    /// Every corner of the box: each factor at its low and its high end
    /// (once where they are equal), the first factor varying slowest.
    pub fn corners(&self) -> Vec<Vec<(VaryFactor, f64)>> {
        let mut out: Vec<Vec<(VaryFactor, f64)>> = vec![Vec::new()];
        for &(f, lo, hi) in &self.factors {
            let ends: &[f64] = if lo == hi { &[lo] } else { &[lo, hi] };
            out = out
                .into_iter()
                .flat_map(|c| {
                    ends.iter().map(move |&v| {
                        let mut c = c.clone();
                        c.push((f, v));
                        c
                    })
                })
                .collect();
        }
        out
    }

    /// The text `--vary` was given, normalised (` --vary J=0.9..1.1,...`).
    pub fn flag(&self) -> String {
        let parts: Vec<String> = self
            .factors
            .iter()
            .map(|&(f, lo, hi)| {
                if lo == hi {
                    format!("{}={lo}", f.name())
                } else {
                    format!("{}={lo}..{hi}", f.name())
                }
            })
            .collect();
        format!(" --vary {}", parts.join(","))
    }
}

/// The plant variants of `--vary`: every corner of the box that is not
/// the nominal plant, labelled `J x0.9, G x1.1, ...`, with their
/// workspace facts.
pub fn vary_variants(robot: &Robot, vary: &Vary) -> Result<Vec<PlantVariant>, Error> {
    vary.corners()
        .into_iter()
        .filter(|c| c.iter().any(|&(_, v)| v != 1.0))
        .map(|corner| {
            let mut change = PlantChange::NONE;
            for &(f, v) in &corner {
                f.apply(&mut change, v);
            }
            let label = corner
                .iter()
                .map(|&(f, v)| format!("{} x{v}", f.name()))
                .collect::<Vec<_>>()
                .join(", ");
            changed_plant(robot, &change, label)
        })
        .collect()
}

/// The command-line flags that chose the variants, as the printed command
/// repeats them (` --payload 1.5 --stiffness 0.8`).
pub fn variant_flags(payload: Option<f64>, stiffness: Option<f64>) -> String {
    [
        payload.map(|p| format!(" --payload {p}")),
        stiffness.map(|k| format!(" --stiffness {k}")),
    ]
    .into_iter()
    .flatten()
    .collect()
}

impl Tuning {
    /// `Ok` when the tuning is stable on every plant, else the
    /// [`Error::Design`] `jointgen tune` exits with, about `description`.
    pub fn require_stable(&self, description: &Path) -> Result<(), Error> {
        if self.stable {
            return Ok(());
        }
        let message = if self.spectral_radius < 1.0 {
            format!(
                "no tuning found that is stable on every plant: the nominal plant is stable ({:.6}), the largest radius on a changed plant is {:.6} >= 1 (see above for what may make one exist)",
                self.spectral_radius,
                self.robust.iter().fold(0.0f64, |a, v| a.max(v.radius))
            )
        } else {
            format!(
                "no stable tuning found: the best coupled spectral radius is {:.6} >= 1 (see above for what would make one exist)",
                self.spectral_radius
            )
        };
        Err(Error::Design(
            Diagnostic::new(description, "design.independent", message).into(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RANGE: (f64, f64) = (1e-3, 1e3);

    #[test]
    fn the_box_parses_and_has_every_corner() {
        let v = Vary::parse(
            "J=0.9..1.1, G=0.9..1.1,T=0.5..2,K=0.8..1.2,payload=1..2",
            RANGE,
        )
        .unwrap();
        assert_eq!(v.factors.len(), 5);
        let corners = v.corners();
        assert_eq!(corners.len(), 32);
        // every corner distinct, each factor at one of its ends
        for (k, c) in corners.iter().enumerate() {
            assert_eq!(c.len(), 5);
            for (&(f, x), &(g, lo, hi)) in c.iter().zip(&v.factors) {
                assert_eq!(f, g);
                assert!(x == lo || x == hi, "{f:?} = {x}");
            }
            assert!(!corners[..k].contains(c), "corner {k} repeated");
        }
        assert_eq!(
            v.flag(),
            " --vary J=0.9..1.1,G=0.9..1.1,T=0.5..2,K=0.8..1.2,payload=1..2"
        );
        // a single value is one end
        let one = Vary::parse("payload=1.5", RANGE).unwrap();
        assert_eq!(one.corners(), vec![vec![(VaryFactor::Payload, 1.5)]]);
    }

    #[test]
    fn every_corner_scales_its_quantities_and_nothing_else() {
        let text = include_str!("../../../../robots/spong1.toml");
        let robot = crate::robot::parse(
            Path::new("spong1.toml"),
            text.as_bytes(),
            &crate::robot::MemFiles::new(),
        )
        .unwrap();
        let vary = Vary::parse("J=0.9..1.1,G=0.8,T=2,K=0.5..1,payload=3", RANGE).unwrap();
        let variants = vary_variants(&robot, &vary).unwrap();
        assert_eq!(
            variants.len(),
            4,
            "J and K ranged, the others single values"
        );
        let (d0, b0) = (&robot.joints[0].drive, &robot.joints[0].body);
        for v in &variants {
            let (d, b) = (&v.robot.joints[0].drive, &v.robot.joints[0].body);
            let j = d.motor_inertia / d0.motor_inertia;
            let k = d.stiffness / d0.stiffness;
            assert!((j - 0.9).abs() < 1e-12 || (j - 1.1).abs() < 1e-12, "J x{j}");
            assert!((k - 0.5).abs() < 1e-12 || (k - 1.0).abs() < 1e-12, "K x{k}");
            assert!((d.gain / d0.gain - 0.8).abs() < 1e-12);
            assert!((d.time_constant / d0.time_constant - 2.0).abs() < 1e-12);
            assert!(
                (b.mass / b0.mass - 3.0).abs() < 1e-12,
                "payload on the last body"
            );
            assert!(
                (d.motor_damping - d0.motor_damping).abs() <= 1e-15 * d0.motor_damping,
                "D is not a factor"
            );
            assert!(v.label.contains(&format!(
                "J x{}",
                if (j - 0.9).abs() < 1e-12 { 0.9 } else { 1.1 }
            )));
            // the payload changes M(q), so the facts are the changed plant's
            assert!(v.facts.mass_matrices[0][0][0] > robot_facts_m00(&robot));
        }
    }

    fn robot_facts_m00(robot: &Robot) -> f64 {
        workspace::facts(robot).unwrap().mass_matrices[0][0][0]
    }

    #[test]
    fn bad_boxes_say_what_is_wrong() {
        for (text, says) in [
            ("J", "expected NAME=LO..HI"),
            ("M=0.9..1.1", "`M` is not a factor"),
            ("J=0.9..1.1,J=1..2", "given twice"),
            ("J=1.1..0.9", "runs backwards"),
            ("T=0..2", "not within"),
            ("G=x..1", "is not a number"),
            ("K=1..inf", "not within"),
        ] {
            let e = Vary::parse(text, RANGE).unwrap_err();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
