//! Robot descriptions in, validated model out: the TOML format of DESIGN.md
//! §4 (inline links and joints, or a URDF import), validation with located
//! diagnostics, and the reduction of fixed and locked joints into the
//! [`Robot`] that the dynamics stage reads.
//!
//! The stage does no IO of its own: every file is read through [`Files`]
//! ([`FsFiles`](crate::frontend::FsFiles) in front-ends, [`MemFiles`] in
//! tests and fuzzing). It knows
//! nothing about symbols, dynamics or design: the positive-definiteness of
//! M(q) and whether a sample rate realises a pole are checked later.
//!
//! The user documentation of the format is docs/description-format.md.

pub mod model;

mod reduce;
mod repair;
mod schema;
mod settings;
mod source;
mod spatial;
mod toml_format;
mod tree;
mod urdf;
mod validate;
mod warnings;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use model::*;
pub use reduce::{DEFAULT_PRISMATIC_LIMIT, DEFAULT_REVOLUTE_LIMIT};
pub use settings::DEFAULT_SAMPLE_TIME;
pub use source::MAX_FILE_BYTES;
pub use urdf::MAX_URDF_NODES;
pub use validate::{INERTIA_TOLERANCE, RESERVED_NAMES};

use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::error::Error;
use schema::{Reader, did_you_mean, num};
use source::Source;
use toml_format::{Description, FrictionOverride, TreeSource};
use tree::{KindSpec, Loc, Tree};
use warnings::Warnings;

/// The joints of the reduced model with their drive data and friction
/// (the URDF's, field by field overridden by `[friction.NAME]`).
fn reduced_joints(
    reduced: Vec<reduce::Reduced>,
    tree: &Tree,
    drives: &BTreeMap<String, Option<Drive>>,
    friction_overrides: &BTreeMap<String, FrictionOverride>,
) -> Vec<Joint> {
    let mut joints = Vec::with_capacity(reduced.len());
    for r in reduced {
        let Some(spec) = tree.joints.get(r.spec) else {
            continue;
        };
        let Some(Some(drive)) = drives.get(&spec.name).copied() else {
            continue; // unreachable: checked above
        };
        let o = friction_overrides
            .get(&spec.name)
            .copied()
            .unwrap_or_default();
        let friction = Friction {
            viscous: o.viscous.unwrap_or(spec.friction.viscous),
            coulomb: o.coulomb.unwrap_or(spec.friction.coulomb),
        };
        joints.push(Joint {
            name: spec.name.clone(),
            kind: r.kind,
            parent: r.parent,
            placement: r.placement,
            axis: r.axis,
            limits: r.limits,
            body: r.body,
            link: r.link,
            merged_links: r.merged_links,
            drive,
            friction,
        });
    }
    joints
}

/// Where the stage reads files from.
pub trait Files {
    /// The bytes of `path` (as given, or joined to a description's folder).
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>>;
}

// The file system lives on the front-end side; re-exported here, where
// users reach it since the first release (`jointgen::robot::FsFiles`).
// tidy: allow front-end re-export
pub use crate::frontend::FsFiles;

/// Files in memory, for tests and fuzzing: a path not in the map is
/// `NotFound`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MemFiles(pub BTreeMap<PathBuf, Vec<u8>>);

impl MemFiles {
    /// No files.
    pub fn new() -> Self {
        MemFiles::default()
    }

    /// With one more file.
    pub fn with(mut self, path: impl Into<PathBuf>, bytes: impl Into<Vec<u8>>) -> Self {
        self.0.insert(path.into(), bytes.into());
        self
    }
}

impl Files for MemFiles {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        self.0.get(path).cloned().ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("{} is not among the in-memory files", path.display()),
            )
        })
    }
}

/// Reads and validates the description at `description` (and the URDF it
/// imports) through `files`.
///
/// # Errors
/// [`Error::Io`] when the description cannot be read; [`Error::Invalid`]
/// with every problem found, located, when it (or its URDF) is invalid.
pub fn load(description: &Path, files: &dyn Files) -> Result<Robot, Error> {
    let _import = crate::timings::span(crate::timings::Phase::Import);
    let bytes = files.read(description).map_err(|source| Error::Io {
        path: description.to_path_buf(),
        source,
    })?;
    parse(description, &bytes, files)
}

/// Validates a description given as bytes; `description` is its path (for
/// messages, the name check and to find the URDF, relative to its folder).
///
/// # Errors
/// [`Error::Invalid`] with every problem found, located.
pub fn parse(description: &Path, bytes: &[u8], files: &dyn Files) -> Result<Robot, Error> {
    let _import = crate::timings::span(crate::timings::Phase::Import);
    let src = Source::decode(description, bytes).map_err(Error::invalid)?;
    let root = toml::de::DeTable::parse(&src.text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0);
        Error::invalid(src.diag(
            offset,
            "",
            format!("invalid TOML: {}", e.message().trim_end_matches('.')),
        ))
    })?;
    let mut r = Reader::new(&src);
    let desc = toml_format::read(&mut r, root.get_ref());
    Build::new(description, &mut r).run(desc, files)
}

/// The state of one build, from read description to robot.
struct Build<'r, 's> {
    description: PathBuf,
    r: &'r mut Reader<'s>,
    warnings: Warnings,
    inputs: Vec<PathBuf>,
}

impl<'r, 's> Build<'r, 's> {
    fn new(description: &Path, r: &'r mut Reader<'s>) -> Self {
        Build {
            description: description.to_path_buf(),
            r,
            warnings: Warnings::default(),
            inputs: vec![description.to_path_buf()],
        }
    }

    fn error(&mut self, d: Diagnostic) {
        self.r.diags.push(d);
    }

    fn here(&self, field: &str, message: impl Into<String>) -> Diagnostic {
        Diagnostic::new(&self.description, field, message)
    }

    /// The tree of the description; `None` when it could not be read at all.
    fn tree(&mut self, source: TreeSource, files: &dyn Files) -> Option<(Tree, Loc)> {
        match source {
            TreeSource::Inline(t) => Some((t, Loc::file(&self.description))),
            TreeSource::Missing => None,
            TreeSource::Urdf(path) => {
                let folder = self.description.parent().unwrap_or(Path::new(""));
                let file = folder.join(&path.value);
                self.inputs.push(file.clone());
                let bytes = match files.read(&file) {
                    Ok(b) => b,
                    Err(e) => {
                        let d = path
                            .at
                            .diag("urdf", format!("cannot read `{}`: {e}", file.display()));
                        self.error(d);
                        return None;
                    }
                };
                let usrc = match Source::decode(&file, &bytes) {
                    Ok(s) => s,
                    Err(d) => {
                        self.error(d);
                        return None;
                    }
                };
                let tree = urdf::read(&usrc, &mut self.r.diags, &mut self.warnings)?;
                if tree.links.is_empty() {
                    self.error(Diagnostic::new(&file, "", "the URDF has no links"));
                    return None;
                }
                Some((tree, Loc::file(&file)))
            }
        }
    }

    fn run(mut self, desc: Description<'_, '_>, files: &dyn Files) -> Result<Robot, Error> {
        // Name.
        let name = desc.name.clone();
        if let Some(n) = &name {
            let stem = self.description.file_stem().and_then(|s| s.to_str());
            if let Some(problem) = validate::name_problem(&n.value, stem) {
                let d = n.at.diag("name", problem);
                self.error(d);
            }
        }

        let tree = self.tree(desc.tree, files);
        // Without a tree, checks that refer to it would only add noise.
        let tree_ok = tree.is_some();
        let (mut tree, tree_loc) =
            tree.unwrap_or_else(|| (Tree::default(), Loc::file(&self.description)));
        if let Some(list) = &desc.repair_inertia {
            repair::repair_inertias(&mut tree, list, &mut self.r.diags, &mut self.warnings);
        }
        validate::physics(&tree, &mut self.r.diags);
        let topo = if tree_ok {
            validate::structure(&tree, &tree_loc, &mut self.r.diags)
        } else {
            None
        };

        // Joint order and actuation.
        let by_name: BTreeMap<&str, usize> = {
            let mut m = BTreeMap::new();
            for (i, j) in tree.joints.iter().enumerate() {
                if !j.name.is_empty() {
                    m.entry(j.name.as_str()).or_insert(i);
                }
            }
            m
        };
        let before = self.r.diags.len();
        let order = self.actuation(&tree, &by_name, desc.actuated.as_ref(), tree_ok);
        // With a broken tree or `actuated` list, "not actuated" would be a guess.
        let checks_ok = tree_ok && self.r.diags.len() == before;
        let mut actuated = vec![false; tree.joints.len()];
        for &j in &order {
            if let Some(a) = actuated.get_mut(j) {
                *a = true;
            }
        }
        let names: Vec<String> = order
            .iter()
            .filter_map(|&j| tree.joints.get(j).map(|j| j.name.clone()))
            .collect();
        let why_not = |name: &str| -> Option<String> {
            if !checks_ok {
                return None;
            }
            Some(match by_name.get(name) {
                None => {
                    let hint = did_you_mean(name, names.iter().map(String::as_str));
                    format!("there is no joint `{name}`{hint}")
                }
                Some(&j) if tree.joints.get(j).is_some_and(|j| j.kind.is_fixed()) => {
                    format!("joint `{name}` is fixed")
                }
                Some(_) => format!(
                    "joint `{name}` is not actuated (it is locked; list it in `actuated` to drive it)"
                ),
            })
        };
        let is_actuated = |name: &str| {
            by_name
                .get(name)
                .is_some_and(|&j| actuated.get(j).copied().unwrap_or(false))
        };

        // Locks and mimics.
        let lock = self.locks(&tree, &by_name, &actuated, &desc.lock, tree_ok);

        // Drives and friction.
        let drives = self.drives(&desc.drives, &names, tree_ok, &is_actuated, &why_not);
        let friction_overrides = self.friction_overrides(&desc.frictions, &is_actuated, &why_not);
        let design = settings::read(self.r, desc.design, &names, &why_not);

        if let Some(e) = self.take_errors() {
            return Err(e);
        }
        let Some(topo) = topo else {
            // Unreachable: a tree that failed `structure` left a diagnostic.
            return Err(Error::invalid(
                self.here("", "the description has no valid kinematic tree"),
            ));
        };

        let reduction = reduce::reduce(&tree, &topo, &order, &lock);
        self.unused_after_reduction(&tree, &actuated, &reduction.dropped);

        let joints = reduced_joints(reduction.joints, &tree, &drives, &friction_overrides);
        Ok(Robot {
            name: name.map(|n| n.value).unwrap_or_default(),
            description: self.description,
            inputs: self.inputs,
            gravity: desc.gravity.unwrap_or_default(),
            joints,
            design,
            emit: desc.emit,
            warnings: self
                .warnings
                .finish()
                .into_iter()
                .map(entity_style)
                .collect(),
        })
    }

    /// Every problem found, in reading order (the description first, then
    /// by file; unlocated last), as one error; `None` when there is none.
    fn take_errors(&mut self) -> Option<Error> {
        if self.r.diags.is_empty() {
            return None;
        }
        let mut diags: Vec<Diagnostic> = std::mem::take(&mut self.r.diags)
            .into_iter()
            .map(entity_style)
            .collect();
        let description = self.description.clone();
        diags.sort_by(|a, b| {
            let key = |d: &Diagnostic| {
                (
                    d.file != description,
                    d.file.clone(),
                    d.position.is_none(),
                    d.position,
                )
            };
            key(a).cmp(&key(b))
        });
        Some(Error::Invalid(Diagnostics(diags)))
    }

    /// The `[drive.NAME]` tables by joint name: a drive of a joint that is
    /// not actuated and a missing drive of an actuated joint are errors.
    fn drives(
        &mut self,
        given: &[(tree::At<String>, Option<Drive>)],
        names: &[String],
        tree_ok: bool,
        is_actuated: &dyn Fn(&str) -> bool,
        why_not: &dyn Fn(&str) -> Option<String>,
    ) -> BTreeMap<String, Option<Drive>> {
        let drives = self.per_actuated_joint(given, "drive", "a drive is", is_actuated, why_not);
        if tree_ok {
            for n in names {
                if !drives.contains_key(n) {
                    let d = self.here(
                        &format!("drive.{n}"),
                        format!(
                            "missing: actuated joint `{n}` needs a `[drive.{n}]` table (stiffness, motor_inertia, motor_damping, time_constant, gain)"
                        ),
                    );
                    self.error(d);
                }
            }
        }
        drives
    }

    /// The `[friction.NAME]` overrides by joint name (only for actuated joints).
    fn friction_overrides(
        &mut self,
        given: &[(tree::At<String>, FrictionOverride)],
        is_actuated: &dyn Fn(&str) -> bool,
        why_not: &dyn Fn(&str) -> Option<String>,
    ) -> BTreeMap<String, FrictionOverride> {
        self.per_actuated_joint(given, "friction", "friction is", is_actuated, why_not)
    }

    /// The `[TABLE.NAME]` tables by joint name; a table of a joint that is
    /// not actuated is an error (`what` begins its message).
    fn per_actuated_joint<T: Copy>(
        &mut self,
        given: &[(tree::At<String>, T)],
        table: &str,
        what: &str,
        is_actuated: &dyn Fn(&str) -> bool,
        why_not: &dyn Fn(&str) -> Option<String>,
    ) -> BTreeMap<String, T> {
        let mut by_joint = BTreeMap::new();
        for (joint, value) in given {
            if !is_actuated(&joint.value)
                && let Some(why) = why_not(&joint.value)
            {
                let d = joint.at.diag(
                    format!("{table}.{}", joint.value),
                    format!("{what} only for actuated joints, but {why}"),
                );
                self.error(d);
            }
            by_joint.insert(joint.value.clone(), *value);
        }
        by_joint
    }

    /// The actuated joints (indices into `tree.joints`) in joint order.
    fn actuation(
        &mut self,
        tree: &Tree,
        by_name: &BTreeMap<&str, usize>,
        list: Option<&tree::At<Vec<tree::At<String>>>>,
        tree_ok: bool,
    ) -> Vec<usize> {
        let movable: Vec<usize> = (0..tree.joints.len())
            .filter(|&j| tree.joints.get(j).is_some_and(|j| !j.kind.is_fixed()))
            .collect();
        let Some(list) = list else {
            if tree_ok && movable.is_empty() && tree.joints.iter().all(|j| !j.poisoned) {
                let d = self.here(
                    "",
                    "the robot has no movable joint (revolute, continuous or prismatic): nothing to control",
                );
                self.error(d);
            }
            return movable;
        };
        if list.value.is_empty() {
            let d = list.at.diag("actuated", "must list at least one joint");
            self.error(d);
        }
        let mut order: Vec<usize> = Vec::new();
        let mut listed = vec![false; tree.joints.len()];
        for entry in &list.value {
            let field = "actuated";
            match by_name.get(entry.value.as_str()) {
                None if tree_ok => self.no_such_joint(
                    entry,
                    field,
                    movable
                        .iter()
                        .filter_map(|&j| tree.joints.get(j).map(|j| j.name.as_str())),
                ),
                None => {}
                Some(&j) if tree.joints.get(j).is_some_and(|j| j.kind.is_fixed()) => {
                    let d = entry.at.diag(
                        field,
                        format!("joint `{}` is fixed and cannot be actuated", entry.value),
                    );
                    self.error(d);
                }
                Some(&j) if listed.get(j).copied().unwrap_or(false) => {
                    let d = entry
                        .at
                        .diag(field, format!("joint `{}` is listed twice", entry.value));
                    self.error(d);
                }
                Some(&j) => {
                    set(&mut listed, j, true);
                    order.push(j);
                }
            }
        }
        order
    }

    /// Positions of the joints that are not actuated: `lock`, else a mimic's
    /// `multiplier * leader + offset`, else 0. Reports bad `lock` entries and
    /// mimics, and warns about what is not modelled.
    fn locks(
        &mut self,
        tree: &Tree,
        by_name: &BTreeMap<&str, usize>,
        actuated: &[bool],
        entries: &[(tree::At<String>, f64)],
        tree_ok: bool,
    ) -> Vec<f64> {
        let (mut value, explicit) = self.explicit_locks(tree, by_name, actuated, entries, tree_ok);
        let mut done = self.check_mimics(tree, by_name, actuated, &explicit);
        self.resolve_mimic_chains(tree, by_name, actuated, &mut value, &mut done);
        self.report_mimic_cycles(tree, &done, &explicit);
        self.warn_locked_outside_limits(tree, actuated, &value, &explicit);
        value
    }

    /// Reports a reference to a joint that does not exist, suggesting the
    /// closest of `candidates`.
    fn no_such_joint<'a>(
        &mut self,
        name: &tree::At<String>,
        field: &str,
        candidates: impl Iterator<Item = &'a str>,
    ) {
        let hint = did_you_mean(&name.value, candidates);
        let d = name
            .at
            .diag(field, format!("there is no joint `{}`{hint}", name.value));
        self.error(d);
    }

    /// The `lock` entries: their positions and where each was given.
    fn explicit_locks(
        &mut self,
        tree: &Tree,
        by_name: &BTreeMap<&str, usize>,
        actuated: &[bool],
        entries: &[(tree::At<String>, f64)],
        tree_ok: bool,
    ) -> (Vec<f64>, Vec<Option<Loc>>) {
        let mut value = vec![0.0; tree.joints.len()];
        let mut explicit: Vec<Option<Loc>> = vec![None; tree.joints.len()];
        for (joint, q) in entries {
            let field = format!("lock.{}", joint.value);
            match by_name.get(joint.value.as_str()) {
                None if tree_ok => self.no_such_joint(
                    joint,
                    &field,
                    tree.joints
                        .iter()
                        .enumerate()
                        .filter(|(i, j)| {
                            !j.kind.is_fixed() && !actuated.get(*i).copied().unwrap_or(true)
                        })
                        .map(|(_, j)| j.name.as_str()),
                ),
                None => {}
                Some(&j) if tree.joints.get(j).is_some_and(|j| j.kind.is_fixed()) => {
                    let d = joint.at.diag(
                        field,
                        format!(
                            "joint `{}` is fixed: it has no position to lock",
                            joint.value
                        ),
                    );
                    self.error(d);
                }
                Some(&j) if actuated.get(j).copied().unwrap_or(false) => {
                    let d = joint.at.diag(
                        field,
                        format!(
                            "joint `{}` is actuated: only joints that are not actuated are locked",
                            joint.value
                        ),
                    );
                    self.error(d);
                }
                Some(&j) => {
                    if let Some(v) = value.get_mut(j) {
                        *v = *q;
                    }
                    if let Some(e) = explicit.get_mut(j) {
                        *e = Some(joint.at.clone());
                    }
                }
            }
        }

        (value, explicit)
    }

    /// Bad mimics reported; per joint whether its position is settled
    /// (no mimic, actuated, locked explicitly, or a broken mimic).
    fn check_mimics(
        &mut self,
        tree: &Tree,
        by_name: &BTreeMap<&str, usize>,
        actuated: &[bool],
        explicit: &[Option<Loc>],
    ) -> Vec<bool> {
        // Mimics, resolved leader first (chains allowed, cycles not).
        let mut done: Vec<bool> = (0..tree.joints.len())
            .map(|j| {
                let spec = tree.joints.get(j);
                spec.is_none_or(|s| s.mimic.is_none())
                    || actuated.get(j).copied().unwrap_or(false)
                    || explicit.get(j).is_some_and(Option::is_some)
            })
            .collect();
        for (j, spec) in tree.joints.iter().enumerate() {
            let Some(m) = &spec.mimic else { continue };
            match by_name.get(m.leader.as_str()) {
                None => {
                    let hint = did_you_mean(&m.leader, by_name.keys().copied());
                    let d = m.at.diag(
                        &spec.field,
                        format!(
                            "<mimic> follows joint `{}`, which does not exist{hint}",
                            m.leader
                        ),
                    );
                    self.error(d);
                    set(&mut done, j, true);
                }
                Some(&l) if tree.joints.get(l).is_some_and(|l| l.kind.is_fixed()) => {
                    let d = m.at.diag(
                        &spec.field,
                        format!("<mimic> follows joint `{}`, which is fixed", m.leader),
                    );
                    self.error(d);
                    set(&mut done, j, true);
                }
                Some(_) if actuated.get(j).copied().unwrap_or(false) => {
                    self.warnings.add(
                        &format!("mimic actuated {j}"),
                        &m.at,
                        "<mimic>",
                        &format!(
                            "joint `{}` is actuated, so its <mimic> of `{}` is not modelled: it moves independently",
                            spec.name, m.leader
                        ),
                        "",
                        None,
                    );
                }
                Some(_) => {}
            }
        }
        done
    }

    /// Mimic positions, leader first (chains allowed, cycles left
    /// unsettled), each joint once (linear).
    fn resolve_mimic_chains(
        &mut self,
        tree: &Tree,
        by_name: &BTreeMap<&str, usize>,
        actuated: &[bool],
        value: &mut [f64],
        done: &mut [bool],
    ) {
        let leader_of = |j: usize| -> Option<usize> {
            let m = tree.joints.get(j)?.mimic.as_ref()?;
            by_name.get(m.leader.as_str()).copied()
        };
        let mut on_path = vec![false; tree.joints.len()];
        for start in 0..tree.joints.len() {
            let mut chain = Vec::new();
            let mut cur = Some(start);
            while let Some(c) = cur {
                if done.get(c).copied().unwrap_or(true) || on_path.get(c).copied().unwrap_or(true) {
                    break; // resolved, or a cycle (left unresolved, reported below)
                }
                set(&mut on_path, c, true);
                chain.push(c);
                cur = leader_of(c);
            }
            for &j in chain.iter().rev() {
                let (Some(spec), Some(l)) = (tree.joints.get(j), leader_of(j)) else {
                    continue;
                };
                let Some(m) = &spec.mimic else { continue };
                if !done.get(l).copied().unwrap_or(false) {
                    continue; // the leader is on a cycle
                }
                let leader_actuated = actuated.get(l).copied().unwrap_or(false);
                let ql = if leader_actuated {
                    0.0
                } else {
                    value.get(l).copied().unwrap_or(0.0)
                };
                let q = m.multiplier * ql + m.offset;
                set(value, j, q);
                set(done, j, true);
                let leader_note = if leader_actuated {
                    format!("`{}` = 0, its reference position", m.leader)
                } else {
                    format!("`{}` locked at {}", m.leader, num(ql))
                };
                self.warnings.add(
                    &format!("mimic {j}"),
                    &m.at,
                    "<mimic>",
                    &format!(
                        "joint `{}` mimics `{}`: it is locked at {} * {} {} {} = {} ({leader_note}); the coupling is not modelled",
                        spec.name,
                        m.leader,
                        num(m.multiplier),
                        m.leader,
                        if m.offset < 0.0 { "-" } else { "+" },
                        num(m.offset.abs()),
                        num(q)
                    ),
                    "",
                    None,
                );
            }
        }
    }

    /// Mimic cycles (errors) and mimics that `lock` overrides (warnings).
    fn report_mimic_cycles(&mut self, tree: &Tree, done: &[bool], explicit: &[Option<Loc>]) {
        for (j, spec) in tree.joints.iter().enumerate() {
            if !done.get(j).copied().unwrap_or(true)
                && let Some(m) = &spec.mimic
            {
                let d = m.at.diag(
                    &spec.field,
                    format!("<mimic> chain through `{}` forms a cycle", m.leader),
                );
                self.error(d);
            }
        }
        for (j, spec) in tree.joints.iter().enumerate() {
            if let (Some(m), Some(Some(at))) = (&spec.mimic, explicit.get(j)) {
                self.warnings.add(
                    &format!("mimic locked {j}"),
                    at,
                    "<mimic>",
                    &format!(
                        "joint `{}` mimics `{}`, but `lock` sets its position; the coupling is not modelled",
                        spec.name, m.leader
                    ),
                    "",
                    None,
                );
            }
        }
    }

    /// Locked outside the limits: allowed, but probably a mistake.
    fn warn_locked_outside_limits(
        &mut self,
        tree: &Tree,
        actuated: &[bool],
        value: &[f64],
        explicit: &[Option<Loc>],
    ) {
        for (j, spec) in tree.joints.iter().enumerate() {
            if spec.kind.is_fixed() || actuated.get(j).copied().unwrap_or(true) {
                continue;
            }
            let q = value.get(j).copied().unwrap_or(0.0);
            if let Some(l) = &spec.limits
                && spec.kind != KindSpec::Continuous
                && (q < l.value.lower || q > l.value.upper)
            {
                let at = explicit
                    .get(j)
                    .cloned()
                    .flatten()
                    .unwrap_or_else(|| spec.at.clone());
                self.warnings.add(
                    &format!("lock outside {j}"),
                    &at,
                    &format!("lock.{}", spec.name),
                    &format!(
                        "joint `{}` is locked at {}, outside its limits [{}, {}]",
                        spec.name,
                        num(q),
                        num(l.value.lower),
                        num(l.value.upper)
                    ),
                    "",
                    None,
                );
            }
        }
    }

    /// Warnings about input the reduction makes irrelevant.
    fn unused_after_reduction(&mut self, tree: &Tree, actuated: &[bool], dropped: &[usize]) {
        for (j, spec) in tree.joints.iter().enumerate() {
            if actuated.get(j).copied().unwrap_or(true) {
                continue;
            }
            if let Some(at) = &spec.friction_at
                && (spec.friction.viscous != 0.0 || spec.friction.coulomb != 0.0)
            {
                self.warnings.add(
                    "dynamics locked",
                    at,
                    "<dynamics>",
                    "`damping` and `friction` of locked joints have no effect: the joints do not move (joints {names})",
                    &spec.name,
                    None,
                );
            }
        }
        for link in dropped.iter().filter_map(|&i| tree.links.get(i)) {
            if link.inertia.mass == 0.0 {
                continue;
            }
            self.warnings.add(
                "dropped base links",
                &link.at,
                "",
                "the mass properties of links rigidly attached to the base are not used: they do not move (links {names})",
                &link.name,
                None,
            );
        }
    }
}

/// STYLE.md's form for links and joints: the entity is the field and the
/// key starts the message (`joint `elbow`: axis must be non-zero, ...`),
/// where the readers wrote a dotted field (`joint `elbow`.axis`).
fn entity_style(mut d: Diagnostic) -> Diagnostic {
    let split = ["link ", "joint "].iter().find_map(|kind| {
        let rest = d.field.strip_prefix(kind)?;
        let entity_len = if let Some(name) = rest.strip_prefix('`') {
            name.find('`')? + 2
        } else if rest.starts_with('#') {
            rest.find('.').unwrap_or(rest.len())
        } else {
            return None;
        };
        let end = kind.len() + entity_len;
        let subject = d.field.get(end..)?.strip_prefix('.')?;
        Some((end, subject.to_owned()))
    });
    if let Some((end, subject)) = split {
        let m = &d.message;
        let colon =
            m.starts_with("unknown key") || m.starts_with("missing") || m.starts_with(['`', '<']);
        d.message = if colon {
            format!("{subject}: {m}")
        } else {
            format!("{subject} {m}")
        };
        d.field.truncate(end);
    }
    d
}

fn set<T>(v: &mut [T], i: usize, x: T) {
    if let Some(slot) = v.get_mut(i) {
        *slot = x;
    }
}
