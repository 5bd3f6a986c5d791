//! The reverse-linearization coupled check through the independent one
//! ([`coupled_check_variants`]): on link-side robots the shortcut gives
//! the full sweep's radius and worst sample, and a controller that differs
//! is not taken for the same one.

use std::path::Path;

use super::coupled::{coupled_check, coupled_check_variants, same_feedback};
use super::settings::{Resolved, resolve_settings};
use super::{JointDrive, Sampling, design_axes, independent_controller, reverse_controller};
use crate::dynamics::workspace_facts;
use crate::robot::FsFiles;

fn controllers(
    path: &str,
) -> (
    crate::dynamics::WorkspaceFacts,
    Vec<JointDrive>,
    Vec<super::SampledController>,
    Vec<super::SampledController>,
    Sampling,
) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path);
    let robot = crate::robot::load(&file, &FsFiles).unwrap_or_else(|e| panic!("{e}"));
    let facts = workspace_facts(&robot).expect("facts");
    let Resolved { models, specs, .. } = resolve_settings(&robot, &facts).expect("settings");
    let outcomes = design_axes(&robot, &models, &specs).expect("axes");
    let ind: Vec<_> = outcomes.iter().filter_map(independent_controller).collect();
    let rev: Vec<_> = outcomes.iter().filter_map(reverse_controller).collect();
    assert_eq!((ind.len(), rev.len()), (robot.dof(), robot.dof()), "{path}");
    let drives = models.iter().map(|(_, m)| m.into()).collect();
    let sampling = Sampling {
        ts: robot.design.sample_time,
        delay: robot.design.delay,
    };
    (facts, drives, ind, rev, sampling)
}

#[test]
fn the_shortcut_gives_the_full_sweep_of_the_reverse_variant() {
    // spong1: one link-side joint with a delay; big_tree: 9 joints, 117
    // links, undelayed
    for path in ["robots/spong1.toml", "tests/data/unusual/big_tree.toml"] {
        let (facts, drives, ind, rev, sampling) = controllers(path);
        assert!(
            same_feedback(&ind, &rev),
            "{path}: not the same controllers"
        );
        let (_, shortcut) =
            coupled_check_variants(&facts, &drives, Some((&ind, &[])), Some(&rev), sampling);
        let shortcut = shortcut.expect("reverse result");
        let full = coupled_check(&facts, &drives, &rev, sampling, &[]).expect("full sweep");
        let rel = (shortcut.spectral_radius - full.spectral_radius).abs() / full.spectral_radius;
        eprintln!(
            "{path}: reverse radius {} (shortcut) vs {} (every sample), {rel:.1e}",
            shortcut.spectral_radius, full.spectral_radius
        );
        assert!(rel < 1e-9, "{path}: {rel:e}");
        assert_eq!(shortcut.worst_index, full.worst_index, "{path}");
    }
}

#[test]
fn a_different_controller_is_not_the_same_feedback() {
    let (_, _, ind, mut rev, _) = controllers("tests/data/unusual/big_tree.toml");
    // 1 % on one axis's observer gain: a different controller
    let last = rev.len() - 1;
    rev[last].le = rev[last].le.scale(1.01);
    assert!(!same_feedback(&ind, &rev));
    assert!(!same_feedback(&ind, &rev[..last]), "different axis counts");
}
