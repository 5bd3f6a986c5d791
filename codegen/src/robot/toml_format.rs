//! The TOML description format of DESIGN.md §4 (documented for users in
//! docs/description-format.md): top-level keys, inline `[[link]]` /
//! `[[joint]]`, `urdf`, `actuated`, `lock`, `[drive.NAME]` and
//! `[friction.NAME]`, read into plain values with the place of each.
//!
//! Checks here are the ones a single value allows (types, finiteness, signs
//! of drive data, unknown keys). Cross-references (does the joint exist, is
//! it actuated), the tree and the physics are checked in
//! [`super::validate`]; `[design]` is read in [`super::settings`] once the
//! joint order is known.

use std::ops::Range;

use toml::de::DeTable;

use super::model::{
    Drive, EmitSettings, Float, Inertia, Limits, Measured, Placement, Sensor, Sensors, Vec3,
};
use super::schema::{Reader, Value, join};
use super::spatial;
use super::tree::{At, JointSpec, KindSpec, LinkSpec, Tree};
use crate::diagnostic::Diagnostic;

/// The keys allowed at the top level.
const TOP_KEYS: &[&str] = &[
    "name",
    "gravity",
    "urdf",
    "link",
    "joint",
    "actuated",
    "lock",
    "repair_inertia",
    "drive",
    "friction",
    "design",
    "emit",
];
const LINK_KEYS: &[&str] = &["name", "mass", "com", "inertia"];
const INERTIA_KEYS: &[&str] = &["ixx", "iyy", "izz", "ixy", "ixz", "iyz"];
const JOINT_KEYS: &[&str] = &[
    "name", "kind", "parent", "child", "origin", "axis", "limits",
];
const ORIGIN_KEYS: &[&str] = &["xyz", "rpy"];
const LIMITS_KEYS: &[&str] = &["lower", "upper"];
const DRIVE_KEYS: &[&str] = &[
    "stiffness",
    "motor_inertia",
    "motor_damping",
    "time_constant",
    "gain",
    "voltage_limit",
    "measured",
    "sensors",
];
/// The signals a `[drive.NAME.sensors]` table may declare.
const SENSOR_KEYS: &[&str] = &["link", "motor", "torque", "motor_torque"];
const SENSOR_FIELDS: &[&str] = &["resolution", "noise"];
const FRICTION_KEYS: &[&str] = &["viscous", "coulomb"];

/// Where the links and joints come from.
#[derive(Debug)]
pub(crate) enum TreeSource {
    /// `urdf = "file.urdf"` (the string as written).
    Urdf(At<String>),
    /// `[[link]]` and `[[joint]]`.
    Inline(Tree),
    /// Neither could be read (already reported).
    Missing,
}

/// `[friction.NAME]` fields given.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct FrictionOverride {
    pub viscous: Option<f64>,
    pub coulomb: Option<f64>,
}

/// A top-level description, read but not cross-checked.
#[derive(Debug)]
pub(crate) struct Description<'v, 'i> {
    pub name: Option<At<String>>,
    pub gravity: Option<Vec3>,
    pub tree: TreeSource,
    /// `actuated`, when given (at the list).
    pub actuated: Option<At<Vec<At<String>>>>,
    /// `lock` entries: joint (at the key) and value.
    pub lock: Vec<(At<String>, f64)>,
    /// `repair_inertia`, when given: links whose impossible inertia is
    /// replaced by the nearest physical one.
    pub repair_inertia: Option<At<Vec<At<String>>>>,
    /// `[drive.NAME]` tables: joint (at the key) and the drive, `None` when
    /// it could not be read (already reported).
    pub drives: Vec<(At<String>, Option<Drive>)>,
    /// `[friction.NAME]` tables.
    pub frictions: Vec<(At<String>, FrictionOverride)>,
    /// `[design]`, read later.
    pub design: Option<&'v Value<'i>>,
    /// `[emit]`.
    pub emit: EmitSettings,
}

/// Reads the top level of a description.
pub(crate) fn read<'v, 'i>(r: &mut Reader<'_>, root: &'v DeTable<'i>) -> Description<'v, 'i> {
    r.check_keys(root, TOP_KEYS, "");
    let name = match root.get("name") {
        Some(v) => r.string(v, "name").map(|s| At {
            value: s.to_owned(),
            at: r.loc(&v.span()),
        }),
        None => {
            r.missing_top("name");
            None
        }
    };
    let gravity = match root.get("gravity") {
        Some(v) => r.vec3(v, "gravity"),
        None => {
            r.missing_top("gravity");
            None
        }
    };

    let tree = read_tree_source(r, root);
    let actuated = root
        .get("actuated")
        .and_then(|v| read_names(r, v, "actuated"));
    let repair_inertia = root
        .get("repair_inertia")
        .and_then(|v| read_names(r, v, "repair_inertia"));
    let lock = root
        .get("lock")
        .map(|v| read_lock(r, v))
        .unwrap_or_default();
    let drives = named_tables(r, root, "drive")
        .into_iter()
        .map(|(joint, span, t)| {
            let field = join("drive", &joint.value);
            let drive = read_drive(r, t, &span, &field);
            (joint, drive)
        })
        .collect();
    let frictions = named_tables(r, root, "friction")
        .into_iter()
        .map(|(joint, _, t)| {
            let field = join("friction", &joint.value);
            (joint, read_friction(r, t, &field))
        })
        .collect();
    Description {
        name,
        gravity,
        tree,
        actuated,
        lock,
        repair_inertia,
        drives,
        frictions,
        design: root.get("design"),
        emit: root
            .get("emit")
            .map(|v| read_emit(r, v))
            .unwrap_or_default(),
    }
}

/// `[emit] float = "f64" | "f32"`.
fn read_emit(r: &mut Reader<'_>, v: &Value<'_>) -> EmitSettings {
    let mut out = EmitSettings::default();
    let Some(t) = r.table(v, "emit") else {
        return out;
    };
    r.check_keys(t, &["float"], "emit");
    if let Some(f) = t.get("float")
        && let Some(i) = r.choice(f, "emit.float", &["f64", "f32"])
    {
        out.float = if i == 1 { Float::F32 } else { Float::F64 };
    }
    out
}

fn read_tree_source(r: &mut Reader<'_>, root: &DeTable<'_>) -> TreeSource {
    let links = root.get("link");
    let joints = root.get("joint");
    match root.get("urdf") {
        Some(u) => {
            for (key, v) in [("link", links), ("joint", joints)] {
                if let Some(v) = v {
                    r.err(
                        &v.span(),
                        key,
                        format!("`[[{key}]]` cannot be combined with `urdf`: the URDF defines the links and joints"),
                    );
                }
            }
            match r.string(u, "urdf") {
                Some(s) if !s.is_empty() => TreeSource::Urdf(At {
                    value: s.to_owned(),
                    at: r.loc(&u.span()),
                }),
                Some(_) => {
                    r.err(
                        &u.span(),
                        "urdf",
                        "must be a file path, found an empty string",
                    );
                    TreeSource::Missing
                }
                None => TreeSource::Missing,
            }
        }
        None if links.is_none() && joints.is_none() => {
            r.diags.push(Diagnostic::new(
                &r.src.file,
                "",
                "the description has no links and joints: give `urdf = \"file.urdf\"` or `[[link]]` and `[[joint]]` tables",
            ));
            TreeSource::Missing
        }
        None => {
            let mut tree = Tree {
                implicit_base: true,
                ..Tree::default()
            };
            if let Some(v) = links {
                for (i, t, span) in array_of_tables(r, v, "link") {
                    tree.links.push(read_link(r, t, &span, i));
                }
            }
            if let Some(v) = joints {
                for (i, t, span) in array_of_tables(r, v, "joint") {
                    tree.joints.push(read_joint(r, t, &span, i));
                }
            }
            TreeSource::Inline(tree)
        }
    }
}

/// The tables of `[[key]]`, with their 0-based index and span.
fn array_of_tables<'v, 'i>(
    r: &mut Reader<'_>,
    v: &'v Value<'i>,
    key: &str,
) -> Vec<(usize, &'v DeTable<'i>, Range<usize>)> {
    let Some(items) = r.array(v, key) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        if let Some(t) = r.table(item, &format!("{key}[{i}]")) {
            out.push((i, t, item.span()));
        }
    }
    out
}

/// The sub-tables of `[key.NAME]`: name (at the key), span and table.
fn named_tables<'v, 'i>(
    r: &mut Reader<'_>,
    root: &'v DeTable<'i>,
    key: &str,
) -> Vec<(At<String>, Range<usize>, &'v DeTable<'i>)> {
    let Some(v) = root.get(key) else {
        return Vec::new();
    };
    let Some(t) = r.table(v, key) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (name, sub) in t.iter() {
        let field = join(key, name.get_ref());
        if let Some(st) = r.table(sub, &field) {
            out.push((
                At {
                    value: name.get_ref().to_string(),
                    at: r.loc(&name.span()),
                },
                sub.span(),
                st,
            ));
        }
    }
    out
}

/// The `name` of a `[[link]]` / `[[joint]]` entry and its field prefix.
fn entry_name(
    r: &mut Reader<'_>,
    t: &DeTable<'_>,
    span: &Range<usize>,
    kind: &str,
    i: usize,
) -> (String, String) {
    let numbered = format!("{kind} #{}", i + 1);
    match t.get("name") {
        Some(v) => match r.name(v, &numbered) {
            Some(n) => {
                let field = format!("{kind} `{n}`");
                (n, field)
            }
            None => (String::new(), numbered),
        },
        None => {
            r.missing(span, &numbered, "name");
            (String::new(), numbered)
        }
    }
}

fn read_link(r: &mut Reader<'_>, t: &DeTable<'_>, span: &Range<usize>, i: usize) -> LinkSpec {
    let (name, field) = entry_name(r, t, span, "link", i);
    let before = r.diags.len();
    r.check_keys(t, LINK_KEYS, &field);
    let at = r.loc(span);
    let mut mass_at = at.clone();
    let mass = match t.get("mass") {
        Some(v) => {
            mass_at = r.loc(&v.span());
            r.number(v, &join(&field, "mass")).unwrap_or(0.0)
        }
        None => {
            r.missing(span, &field, "mass");
            0.0
        }
    };
    let com = t
        .get("com")
        .and_then(|v| r.vec3(v, &join(&field, "com")))
        .unwrap_or([0.0; 3]);
    let mut tensor_at = at.clone();
    let inertia = match t.get("inertia") {
        Some(v) => {
            tensor_at = r.loc(&v.span());
            read_inertia(r, v, &join(&field, "inertia"))
        }
        None if mass != 0.0 => {
            r.err(
                span,
                &field,
                "missing required key `inertia` (only a massless link may leave it out)",
            );
            [[0.0; 3]; 3]
        }
        None => [[0.0; 3]; 3],
    };
    LinkSpec {
        name,
        at,
        field,
        inertia: Inertia { mass, com, inertia },
        mass_at,
        tensor_at,
        tensor_as_written: inertia,
        poisoned: r.diags.len() > before,
    }
}

fn read_inertia(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> [[f64; 3]; 3] {
    let Some(t) = r.table(v, field) else {
        return [[0.0; 3]; 3];
    };
    r.check_keys(t, INERTIA_KEYS, field);
    let mut get = |key: &str, required: bool| match t.get(key) {
        Some(x) => r.number(x, &join(field, key)).unwrap_or(0.0),
        None => {
            if required {
                r.missing(&v.span(), field, key);
            }
            0.0
        }
    };
    let (ixx, iyy, izz) = (get("ixx", true), get("iyy", true), get("izz", true));
    let (ixy, ixz, iyz) = (get("ixy", false), get("ixz", false), get("iyz", false));
    [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
}

fn read_joint(r: &mut Reader<'_>, t: &DeTable<'_>, span: &Range<usize>, i: usize) -> JointSpec {
    let (name, field) = entry_name(r, t, span, "joint", i);
    let before = r.diags.len();
    r.check_keys(t, JOINT_KEYS, &field);
    let at = r.loc(span);

    let kind = match t.get("kind") {
        Some(v) => r
            .choice(
                v,
                &join(&field, "kind"),
                &["revolute", "prismatic", "fixed"],
            )
            .map(|i| [KindSpec::Revolute, KindSpec::Prismatic, KindSpec::Fixed][i.min(2)]),
        None => {
            r.missing(span, &field, "kind");
            None
        }
    };
    let mut link_ref = |key: &str| match t.get(key) {
        Some(v) => At {
            value: r.name(v, &join(&field, key)).unwrap_or_default(),
            at: r.loc(&v.span()),
        },
        None => {
            r.missing(span, &field, key);
            At {
                value: String::new(),
                at: at.clone(),
            }
        }
    };
    let parent = link_ref("parent");
    let child = link_ref("child");

    let origin = match t.get("origin") {
        Some(v) => read_origin(r, v, &join(&field, "origin")),
        None => Placement::IDENTITY,
    };

    let fixed = kind == Some(KindSpec::Fixed);
    let axis = match t.get("axis") {
        Some(v) if fixed => {
            r.err(&v.span(), &field, "a fixed joint has no `axis`");
            At {
                value: [1.0, 0.0, 0.0],
                at: r.loc(&v.span()),
            }
        }
        Some(v) => At {
            value: r.vec3(v, &join(&field, "axis")).unwrap_or([1.0, 0.0, 0.0]),
            at: r.loc(&v.span()),
        },
        None => {
            if !fixed && kind.is_some() {
                r.missing(span, &field, "axis");
            }
            At {
                value: [1.0, 0.0, 0.0],
                at: at.clone(),
            }
        }
    };
    let limits = match t.get("limits") {
        Some(v) if fixed => {
            r.err(&v.span(), &field, "a fixed joint has no `limits`");
            None
        }
        Some(v) => read_limits(r, v, &join(&field, "limits")),
        None => None,
    };
    JointSpec {
        name,
        at,
        field,
        // Unreadable kinds count as movable so they cause no follow-up errors.
        kind: kind.unwrap_or(KindSpec::Revolute),
        parent,
        child,
        origin,
        axis,
        limits,
        friction: Default::default(),
        friction_at: None,
        mimic: None,
        poisoned: r.diags.len() > before || kind.is_none(),
    }
}

fn read_origin(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> Placement {
    let Some(t) = r.table(v, field) else {
        return Placement::IDENTITY;
    };
    r.check_keys(t, ORIGIN_KEYS, field);
    let xyz = t
        .get("xyz")
        .and_then(|x| r.vec3(x, &join(field, "xyz")))
        .unwrap_or([0.0; 3]);
    let rpy = t
        .get("rpy")
        .and_then(|x| r.vec3(x, &join(field, "rpy")))
        .unwrap_or([0.0; 3]);
    spatial::placement(&xyz, &rpy)
}

fn read_limits(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> Option<At<Limits>> {
    let t = r.table(v, field)?;
    r.check_keys(t, LIMITS_KEYS, field);
    let mut get = |key: &str| match t.get(key) {
        Some(x) => r.number(x, &join(field, key)),
        None => {
            r.missing(&v.span(), field, key);
            None
        }
    };
    let (lower, upper) = (get("lower"), get("upper"));
    Some(At {
        value: Limits {
            lower: lower?,
            upper: upper?,
        },
        at: r.loc(&v.span()),
    })
}

/// A list of names (`actuated`, `repair_inertia`).
fn read_names(r: &mut Reader<'_>, v: &Value<'_>, key: &str) -> Option<At<Vec<At<String>>>> {
    let items = r.array(v, key)?;
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        if let Some(n) = r.name(item, &format!("{key}[{i}]")) {
            out.push(At {
                value: n,
                at: r.loc(&item.span()),
            });
        }
    }
    Some(At {
        value: out,
        at: r.loc(&v.span()),
    })
}

fn read_lock(r: &mut Reader<'_>, v: &Value<'_>) -> Vec<(At<String>, f64)> {
    let Some(t) = r.table(v, "lock") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (k, x) in t.iter() {
        let field = join("lock", k.get_ref());
        if let Some(q) = r.number(x, &field) {
            out.push((
                At {
                    value: k.get_ref().to_string(),
                    at: r.loc(&k.span()),
                },
                q,
            ));
        }
    }
    out
}

fn read_drive(
    r: &mut Reader<'_>,
    t: &DeTable<'_>,
    span: &Range<usize>,
    field: &str,
) -> Option<Drive> {
    r.check_keys(t, DRIVE_KEYS, field);
    let positive = |x: f64| x > 0.0;
    let mut get = |key: &str, rule: &str, ok: &dyn Fn(f64) -> bool| match t.get(key) {
        Some(v) => r.number_where(v, &join(field, key), rule, ok),
        None => {
            r.missing(span, field, key);
            None
        }
    };
    let stiffness = get("stiffness", "positive", &positive);
    let motor_inertia = get("motor_inertia", "positive", &positive);
    let motor_damping = get("motor_damping", "non-negative", &|x| x >= 0.0);
    let time_constant = get("time_constant", "positive", &positive);
    let gain = get("gain", "positive", &positive);
    // Outer `None`: reported as bad; inner `None`: not given.
    let voltage_limit = match t.get("voltage_limit") {
        Some(v) => r
            .number_where(v, &join(field, "voltage_limit"), "positive", positive)
            .map(Some),
        None => Some(None),
    };
    let measured = match t.get("measured") {
        Some(v) => r
            .choice(v, &join(field, "measured"), &["link", "motor"])
            .map(|i| {
                if i == 0 {
                    Measured::Link
                } else {
                    Measured::Motor
                }
            }),
        None => Some(Measured::Link),
    };
    let sensors = match t.get("sensors") {
        Some(v) => read_sensors(r, v, &join(field, "sensors")),
        None => Some(Sensors::default()),
    };
    if let (Some(side), Some(declared)) = (measured, sensors)
        && !declared.is_empty()
        && declared.position(side).is_none()
    {
        let name = if side == Measured::Link {
            "link"
        } else {
            "motor"
        };
        let at = t.get("measured").map_or_else(|| span.clone(), |v| v.span());
        r.err(
            &at,
            &join(field, "measured"),
            format!(
                "the observers measure the {name} position, but `{}` declares no `{name}` sensor",
                join(field, "sensors")
            ),
        );
        return None;
    }
    Some(Drive {
        stiffness: stiffness?,
        motor_inertia: motor_inertia?,
        motor_damping: motor_damping?,
        time_constant: time_constant?,
        gain: gain?,
        voltage_limit: voltage_limit?,
        measured: measured?,
        sensors: sensors?,
    })
}

/// `sensors = { link = { resolution = R, noise = S }, .. }`: every entry
/// optional, an empty entry is an ideal sensor.
fn read_sensors(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> Option<Sensors> {
    let t = r.table(v, field)?;
    r.check_keys(t, SENSOR_KEYS, field);
    let mut ok = true;
    let mut one = |r: &mut Reader<'_>, key: &str| -> Option<Sensor> {
        let v = t.get(key)?;
        let at = join(field, key);
        let Some(s) = r.table(v, &at) else {
            ok = false;
            return None;
        };
        r.check_keys(s, SENSOR_FIELDS, &at);
        let mut get = |name: &str| match s.get(name) {
            Some(x) => r.number_where(x, &join(&at, name), "non-negative", |x| x >= 0.0),
            None => Some(0.0),
        };
        match (get("resolution"), get("noise")) {
            (Some(resolution), Some(noise)) => Some(Sensor { resolution, noise }),
            _ => {
                ok = false;
                None
            }
        }
    };
    let sensors = Sensors {
        link: one(r, "link"),
        motor: one(r, "motor"),
        torque: one(r, "torque"),
        motor_torque: one(r, "motor_torque"),
    };
    ok.then_some(sensors)
}

fn read_friction(r: &mut Reader<'_>, t: &DeTable<'_>, field: &str) -> FrictionOverride {
    r.check_keys(t, FRICTION_KEYS, field);
    let mut get = |key: &str| {
        t.get(key)
            .and_then(|v| r.number_where(v, &join(field, key), "non-negative", |x| x >= 0.0))
    };
    FrictionOverride {
        viscous: get("viscous"),
        coulomb: get("coulomb"),
    }
}
