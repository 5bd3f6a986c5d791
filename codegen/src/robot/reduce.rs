//! The reduced model, as Pinocchio's `buildReducedModel` builds it: every
//! joint that is not actuated is locked at its position, and fixed and
//! locked joints are merged into the body of the nearest actuated ancestor
//! (mass, COM and inertia combined exactly). Links rigidly attached to the
//! base do not move and are dropped.
//!
//! Input is a tree that passed [`super::validate`]; drives, friction and
//! settings are attached by the caller. Nothing here reports errors.

use super::model::{Inertia, JointKind, Limits, Placement, Vec3};
use super::spatial;
use super::tree::{KindSpec, Tree};
use super::validate::{Topology, unit};

/// Default range of revolute joints for the workspace samples (rad).
pub const DEFAULT_REVOLUTE_LIMIT: f64 = std::f64::consts::PI;
/// Default range of prismatic joints for the workspace samples (m).
pub const DEFAULT_PRISMATIC_LIMIT: f64 = 0.5;

/// One actuated joint of the reduced model, without drive and friction.
#[derive(Debug, Clone)]
pub(crate) struct Reduced {
    /// Index into `tree.joints`.
    pub spec: usize,
    pub kind: JointKind,
    /// Index (joint order) of the actuated joint whose body carries it.
    pub parent: Option<usize>,
    pub placement: Placement,
    pub axis: Vec3,
    pub limits: Limits,
    pub body: Inertia,
    pub link: String,
    pub merged_links: Vec<String>,
}

/// The result of the reduction.
#[derive(Debug)]
pub(crate) struct Reduction {
    /// In joint order.
    pub joints: Vec<Reduced>,
    /// Links rigidly attached to the base (dropped): indices into `tree.links`.
    pub dropped: Vec<usize>,
}

/// Reduces `tree`. `order` lists the actuated joints (indices into
/// `tree.joints`) in joint order; `lock[j]` is the position of joint `j`
/// when it is not actuated (ignored for fixed and actuated joints).
pub(crate) fn reduce(tree: &Tree, topo: &Topology, order: &[usize], lock: &[f64]) -> Reduction {
    let n_links = topo.links.len();
    // Per link: the actuated joint (joint order) whose body it belongs to,
    // and its frame in that body's (joint) frame.
    let mut owner: Vec<Option<usize>> = vec![None; n_links];
    let mut frame: Vec<Placement> = vec![Placement::IDENTITY; n_links];
    // Per link, in traversal order: `true` when it is the child of an actuated joint.
    let mut visit: Vec<(usize, bool)> = Vec::with_capacity(n_links);
    let mut joints: Vec<Option<Reduced>> = vec![None; order.len()];
    // Per joint of the tree: its place in joint order, if actuated.
    let mut slot_of: Vec<Option<usize>> = vec![None; tree.joints.len()];
    for (k, &ji) in order.iter().enumerate() {
        set(&mut slot_of, ji, Some(k));
    }

    // Depth first from the root, children in file order.
    let mut stack = vec![topo.root];
    visit.push((topo.root, false));
    let mut pending: Vec<usize> = Vec::new();
    while let Some(link) = stack.pop() {
        let p_owner = owner.get(link).copied().flatten();
        let p_frame = frame.get(link).copied().unwrap_or(Placement::IDENTITY);
        let kids = topo
            .child_joints
            .get(link)
            .map(Vec::as_slice)
            .unwrap_or_default();
        pending.clear();
        for &ji in kids {
            let (Some(j), Some(&(_, child))) = (tree.joints.get(ji), topo.joint_links.get(ji))
            else {
                continue;
            };
            let at_origin = spatial::compose(&p_frame, &j.origin);
            let axis = unit(&j.axis.value).unwrap_or([1.0, 0.0, 0.0]);
            if let Some(k) = slot_of.get(ji).copied().flatten() {
                let (kind, default) = match j.kind {
                    KindSpec::Prismatic => (JointKind::Prismatic, DEFAULT_PRISMATIC_LIMIT),
                    _ => (JointKind::Revolute, DEFAULT_REVOLUTE_LIMIT),
                };
                let limits = match (&j.limits, j.kind) {
                    (Some(l), KindSpec::Revolute | KindSpec::Prismatic) => l.value,
                    _ => Limits {
                        lower: -default,
                        upper: default,
                    },
                };
                if let Some(slot) = joints.get_mut(k) {
                    *slot = Some(Reduced {
                        spec: ji,
                        kind,
                        parent: p_owner,
                        placement: at_origin,
                        axis,
                        limits,
                        body: Inertia::ZERO,
                        link: j.child.value.clone(),
                        merged_links: Vec::new(),
                    });
                }
                set(&mut owner, child, Some(k));
                set(&mut frame, child, Placement::IDENTITY);
                visit.push((child, true));
            } else {
                let q = lock.get(ji).copied().unwrap_or(0.0);
                let motion = match j.kind {
                    KindSpec::Fixed => Placement::IDENTITY,
                    KindSpec::Prismatic => Placement {
                        rotation: Placement::IDENTITY.rotation,
                        translation: [axis[0] * q, axis[1] * q, axis[2] * q],
                    },
                    KindSpec::Revolute | KindSpec::Continuous => Placement {
                        rotation: spatial::axis_angle(&axis, q),
                        translation: [0.0; 3],
                    },
                };
                set(&mut owner, child, p_owner);
                set(&mut frame, child, spatial::compose(&at_origin, &motion));
                visit.push((child, false));
            }
            pending.push(child);
        }
        // Reverse so the first child is visited first.
        stack.extend(pending.iter().rev());
    }

    // Bodies: every link's mass properties in its owner's joint frame.
    let mut parts: Vec<Vec<Inertia>> = vec![Vec::new(); order.len()];
    let mut dropped = Vec::new();
    for &(link, is_joint_child) in &visit {
        let Some(si) = topo.spec.get(link).copied().flatten() else {
            continue; // the implicit base
        };
        let Some(spec) = tree.links.get(si) else {
            continue;
        };
        let x = frame.get(link).copied().unwrap_or(Placement::IDENTITY);
        match owner.get(link).copied().flatten() {
            Some(k) => {
                if let Some(p) = parts.get_mut(k) {
                    p.push(spatial::transform_inertia(&x, &spec.inertia));
                }
                if !is_joint_child && let Some(Some(r)) = joints.get_mut(k) {
                    r.merged_links.push(spec.name.clone());
                }
            }
            None => dropped.push(si),
        }
    }
    let joints = joints
        .into_iter()
        .zip(parts)
        .filter_map(|(r, p)| {
            r.map(|mut r| {
                r.body = spatial::combine(&p);
                r
            })
        })
        .collect();
    Reduction { joints, dropped }
}

fn set<T>(v: &mut [T], i: usize, x: T) {
    if let Some(slot) = v.get_mut(i) {
        *slot = x;
    }
}
