//! URDF import: `<link>` with `<inertial>` and `<joint>` (revolute,
//! continuous, prismatic, fixed) read with roxmltree into a [`Tree`], every
//! value with its line:column.
//!
//! Everything the importer does not use is a warning, never silently
//! dropped (the list is in docs/description-format.md); purely visual
//! elements (`visual`, `collision`, `material`, `gazebo`) are ignored
//! quietly. DTDs are refused (no entity expansion) and the node count is
//! capped. This is not a general URDF library: no xacro, no meshes, no
//! sensors.

use roxmltree::{Document, Node, ParsingOptions};

use super::model::{Friction, Inertia, Limits, Placement, Vec3};
use super::schema::did_you_mean;
use super::source::Source;
use super::spatial;
use super::tree::{At, JointSpec, KindSpec, LinkSpec, Loc, Mimic, Tree};
use super::warnings::Warnings;
use crate::diagnostic::Diagnostic;

/// Most XML nodes (elements, attributes' text, comments) accepted in a URDF.
pub const MAX_URDF_NODES: u32 = 1_000_000;

/// Reads a URDF. Errors go to `diags`, unused input to `warnings`; `None`
/// when the file is not a URDF at all (not XML, or not a `<robot>`).
pub(crate) fn read(
    src: &Source,
    diags: &mut Vec<Diagnostic>,
    warnings: &mut Warnings,
) -> Option<Tree> {
    let options = ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_URDF_NODES,
        ..ParsingOptions::default()
    };
    let doc = match Document::parse_with_options(&src.text, options) {
        Ok(doc) => doc,
        Err(e) => {
            diags.push(xml_error(src, &e));
            return None;
        }
    };
    let mut u = Urdf {
        src,
        diags,
        warnings,
    };
    u.robot(doc.root_element())
}

fn xml_error(src: &Source, e: &roxmltree::Error) -> Diagnostic {
    match e {
        roxmltree::Error::DtdDetected => {
            let offset = src.text.find("<!DOCTYPE").unwrap_or(0);
            src.diag(
                offset,
                "",
                "document type declarations (<!DOCTYPE ...>) are not supported: entities are never expanded",
            )
        }
        // roxmltree places this one at 1:1; the file ends at its end
        roxmltree::Error::UnexpectedEndOfStream => src.diag(
            src.text.len(),
            "",
            "invalid XML: unexpected end of the file (is it truncated?)",
        ),
        roxmltree::Error::NodesLimitReached => Diagnostic::new(
            &src.file,
            "",
            format!("too many XML nodes: the limit is {MAX_URDF_NODES}"),
        ),
        other => {
            let pos = other.pos();
            let message = other.to_string().replace(&format!(" at {pos}"), "");
            Diagnostic::new(&src.file, "", format!("invalid XML: {message}")).at(pos.row, pos.col)
        }
    }
}

struct Urdf<'a> {
    src: &'a Source,
    diags: &'a mut Vec<Diagnostic>,
    warnings: &'a mut Warnings,
}

/// Joint types of the URDF specification.
const JOINT_TYPES: &[&str] = &[
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
];

impl Urdf<'_> {
    fn loc(&self, node: Node<'_, '_>) -> Loc {
        Loc {
            file: self.src.file.clone(),
            position: Some(self.src.position(node.range().start)),
        }
    }

    fn attr_loc(&self, node: Node<'_, '_>, name: &str) -> Loc {
        match node.attribute_node(name) {
            Some(a) => Loc {
                file: self.src.file.clone(),
                position: Some(self.src.position(a.range_value().start)),
            },
            None => self.loc(node),
        }
    }

    fn err(&mut self, at: &Loc, field: &str, message: impl Into<String>) {
        self.diags.push(at.diag(field, message));
    }

    /// Warns about an element the importer does not use, grouped by `key`.
    fn unused_element(&mut self, node: Node<'_, '_>, owner: &str, owner_name: &str, why: &str) {
        let tag = node.tag_name().name();
        let key = format!("element {owner}/{tag}");
        let template = if owner_name.is_empty() {
            format!("not used: {why}")
        } else {
            format!("not used: {why} ({owner}s {{names}})")
        };
        let at = self.loc(node);
        self.warnings
            .add(&key, &at, &format!("<{tag}>"), &template, owner_name, None);
    }

    /// Warns about child elements of an element that has none in URDF.
    fn leaf_children(&mut self, node: Node<'_, '_>, owner_name: &str) {
        let tag = node.tag_name().name();
        for child in node.children().filter(Node::is_element) {
            let key = format!("element {tag}/{}", child.tag_name().name());
            let at = self.loc(child);
            let template = if owner_name.is_empty() {
                format!("not used: unknown element in <{tag}>")
            } else {
                format!("not used: unknown element in <{tag}> (of {{names}})")
            };
            let field = format!("<{}>", child.tag_name().name());
            self.warnings
                .add(&key, &at, &field, &template, owner_name, None);
        }
    }

    /// Warns about attributes of `node` outside `known` (and, for elements
    /// that have no children in URDF, about child elements).
    fn unknown_attributes(
        &mut self,
        node: Node<'_, '_>,
        known: &[&str],
        owner: &str,
        owner_name: &str,
    ) {
        for a in node.attributes() {
            if known.contains(&a.name()) || a.namespace().is_some() {
                continue;
            }
            let tag = node.tag_name().name();
            let key = format!("attribute {owner}/{tag}");
            let at = Loc {
                file: self.src.file.clone(),
                position: Some(self.src.position(a.range().start)),
            };
            let template = if owner_name.is_empty() {
                "unknown attributes {items} are not used".to_owned()
            } else {
                format!("unknown attributes {{items}} are not used ({owner}s {{names}})")
            };
            self.warnings.add(
                &key,
                &at,
                &format!("<{tag}>"),
                &template,
                owner_name,
                Some(a.name()),
            );
        }
        const LEAVES: &[&str] = &[
            "origin", "mass", "inertia", "axis", "mimic", "parent", "child",
        ];
        if LEAVES.contains(&node.tag_name().name()) {
            self.leaf_children(node, owner_name);
        }
    }

    fn robot(&mut self, root: Node<'_, '_>) -> Option<Tree> {
        let mut tree = Tree::default();
        if root.tag_name().name() != "robot" {
            let at = self.loc(root);
            self.err(
                &at,
                "",
                format!(
                    "the root element must be <robot>, found <{}>",
                    root.tag_name().name()
                ),
            );
            return None;
        }
        self.unknown_attributes(root, &["name", "version"], "robot", "");
        for child in root.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "link" => {
                    if let Some(l) = self.link(child, tree.links.len()) {
                        tree.links.push(l);
                    }
                }
                "joint" => {
                    if let Some(j) = self.joint(child, tree.joints.len()) {
                        tree.joints.push(j);
                    }
                }
                "transmission" => {
                    let name = child.attribute("name").unwrap_or("").to_owned();
                    self.unused_element(
                        child,
                        "transmission",
                        &name,
                        "the drive of each joint comes from `[drive.NAME]` in the description",
                    );
                }
                "gazebo" | "material" => {}
                _ => self.unused_element(child, "robot", "", "unknown element"),
            }
        }
        Some(tree)
    }

    /// The `name` attribute of a link or joint.
    fn name_of(&mut self, node: Node<'_, '_>, kind: &str, index: usize) -> (String, String) {
        let numbered = format!("{kind} #{}", index + 1);
        match node.attribute("name") {
            Some(n) if !n.is_empty() && !n.chars().any(char::is_control) => {
                (n.to_owned(), format!("{kind} `{n}`"))
            }
            Some(_) => {
                let at = self.attr_loc(node, "name");
                self.err(
                    &at,
                    &numbered,
                    "name must be non-empty, without control characters",
                );
                (String::new(), numbered)
            }
            None => {
                let at = self.loc(node);
                self.err(&at, &numbered, "missing required attribute `name`");
                (String::new(), numbered)
            }
        }
    }

    /// A finite number from an attribute; `default` when the attribute is absent.
    fn number(
        &mut self,
        node: Node<'_, '_>,
        attr: &str,
        field: &str,
        default: Option<f64>,
    ) -> Option<f64> {
        let Some(text) = node.attribute(attr) else {
            if default.is_none() {
                let at = self.loc(node);
                let tag = node.tag_name().name();
                self.err(
                    &at,
                    field,
                    format!("<{tag}> is missing required attribute `{attr}`"),
                );
            }
            return default;
        };
        let at = self.attr_loc(node, attr);
        match text.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Some(x),
            Ok(_) => {
                self.err(
                    &at,
                    field,
                    format!("`{attr}` must be finite, found \"{text}\""),
                );
                None
            }
            Err(_) => {
                self.err(
                    &at,
                    field,
                    format!("`{attr}` must be a number, found \"{text}\""),
                );
                None
            }
        }
    }

    /// Three finite numbers from an attribute; `default` when absent.
    fn vec3(&mut self, node: Node<'_, '_>, attr: &str, field: &str, default: Vec3) -> Option<Vec3> {
        let Some(text) = node.attribute(attr) else {
            return Some(default);
        };
        let at = self.attr_loc(node, attr);
        let parts: Vec<&str> = text.split_whitespace().collect();
        let values: Vec<Option<f64>> = parts.iter().map(|p| p.parse::<f64>().ok()).collect();
        match *values.as_slice() {
            [Some(a), Some(b), Some(c)] if [a, b, c].iter().all(|x| x.is_finite()) => {
                Some([a, b, c])
            }
            [Some(_), Some(_), Some(_)] => {
                self.err(
                    &at,
                    field,
                    format!("`{attr}` must be finite, found \"{text}\""),
                );
                None
            }
            _ => {
                self.err(
                    &at,
                    field,
                    format!("`{attr}` must be three numbers, found \"{text}\""),
                );
                None
            }
        }
    }

    /// The one child element `tag`, reporting duplicates.
    fn single<'n, 'i>(
        &mut self,
        node: Node<'n, 'i>,
        tag: &str,
        field: &str,
    ) -> Option<Node<'n, 'i>> {
        let mut found = node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == tag);
        let first = found.next()?;
        if let Some(second) = found.next() {
            let at = self.loc(second);
            self.err(
                &at,
                field,
                format!(
                    "more than one <{tag}> (the first is at {})",
                    self.loc(first).short()
                ),
            );
        }
        Some(first)
    }

    fn origin(&mut self, node: Node<'_, '_>, field: &str) -> Option<Placement> {
        let Some(o) = self.single(node, "origin", field) else {
            return Some(Placement::IDENTITY);
        };
        self.unknown_attributes(o, &["xyz", "rpy"], "origin", "");
        let xyz = self.vec3(o, "xyz", &format!("{field}.origin"), [0.0; 3]);
        let rpy = self.vec3(o, "rpy", &format!("{field}.origin"), [0.0; 3]);
        Some(spatial::placement(&xyz?, &rpy?))
    }

    fn link(&mut self, node: Node<'_, '_>, index: usize) -> Option<LinkSpec> {
        let (name, field) = self.name_of(node, "link", index);
        let before = self.diags.len();
        self.unknown_attributes(node, &["name"], "link", &name);
        for child in node.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "inertial" | "visual" | "collision" => {}
                _ => self.unused_element(child, "link", &name, "unknown element"),
            }
        }
        let at = self.loc(node);
        let mut spec = LinkSpec {
            name,
            at: at.clone(),
            field: field.clone(),
            inertia: Inertia::ZERO,
            mass_at: at.clone(),
            tensor_at: at,
            tensor_as_written: [[0.0; 3]; 3],
            poisoned: false,
        };
        if let Some(inertial) = self.single(node, "inertial", &field) {
            self.inertial(inertial, &mut spec);
        }
        spec.poisoned = self.diags.len() > before;
        Some(spec)
    }

    fn inertial(&mut self, node: Node<'_, '_>, spec: &mut LinkSpec) {
        let field = format!("{}.inertial", spec.field);
        let name = spec.name.clone();
        self.unknown_attributes(node, &[], "inertial", &name);
        for child in node.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "origin" | "mass" | "inertia" => {}
                _ => self.unused_element(child, "link", &name, "unknown element in <inertial>"),
            }
        }
        let frame = self.origin(node, &field).unwrap_or(Placement::IDENTITY);
        let mass = match self.single(node, "mass", &field) {
            Some(m) => {
                self.unknown_attributes(m, &["value"], "mass", &name);
                spec.mass_at = self.attr_loc(m, "value");
                self.number(m, "value", &format!("{field}.mass"), None)
                    .unwrap_or(0.0)
            }
            None => {
                let at = self.loc(node);
                self.err(&at, &field, "<inertial> is missing <mass>");
                0.0
            }
        };
        let tensor = match self.single(node, "inertia", &field) {
            Some(i) => {
                const KEYS: [&str; 6] = ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"];
                self.unknown_attributes(i, &KEYS, "inertia", &name);
                spec.tensor_at = self.loc(i);
                let f = format!("{field}.inertia");
                let v: Vec<f64> = KEYS
                    .iter()
                    .map(|k| self.number(i, k, &f, None).unwrap_or(0.0))
                    .collect();
                match v.as_slice() {
                    &[ixx, ixy, ixz, iyy, iyz, izz] => {
                        [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
                    }
                    _ => [[0.0; 3]; 3],
                }
            }
            None => {
                let at = self.loc(node);
                self.err(&at, &field, "<inertial> is missing <inertia>");
                [[0.0; 3]; 3]
            }
        };
        spec.tensor_as_written = tensor;
        spec.inertia = Inertia {
            mass,
            com: frame.translation,
            inertia: spatial::rotate_inertia(&frame.rotation, &tensor),
        };
    }

    fn joint(&mut self, node: Node<'_, '_>, index: usize) -> Option<JointSpec> {
        let (name, field) = self.name_of(node, "joint", index);
        let before = self.diags.len();
        self.unknown_attributes(node, &["name", "type"], "joint", &name);
        let at = self.loc(node);

        let kind = match node.attribute("type") {
            Some("revolute") => Some(KindSpec::Revolute),
            Some("continuous") => Some(KindSpec::Continuous),
            Some("prismatic") => Some(KindSpec::Prismatic),
            Some("fixed") => Some(KindSpec::Fixed),
            Some(t @ ("floating" | "planar")) => {
                let a = self.attr_loc(node, "type");
                self.err(
                    &a,
                    &field,
                    format!(
                        "joint type `{t}` is not supported: jointgen models joints with one degree of freedom (revolute, continuous, prismatic) and fixed joints"
                    ),
                );
                None
            }
            Some(t) => {
                let a = self.attr_loc(node, "type");
                let hint = did_you_mean(t, JOINT_TYPES.iter().copied());
                self.err(&a, &field, format!("unknown joint type `{t}`{hint}"));
                None
            }
            None => {
                self.err(&at, &field, "missing required attribute `type`");
                None
            }
        };

        let link_ref = |u: &mut Self, tag: &str| -> At<String> {
            match u.single(node, tag, &field) {
                Some(e) => {
                    u.unknown_attributes(e, &["link"], tag, &name);
                    let link_at = u.attr_loc(e, "link");
                    match e.attribute("link") {
                        Some(l) => At {
                            value: l.to_owned(),
                            at: link_at,
                        },
                        None => {
                            u.err(
                                &link_at,
                                &field,
                                format!("<{tag}> is missing required attribute `link`"),
                            );
                            At {
                                value: String::new(),
                                at: link_at,
                            }
                        }
                    }
                }
                None => {
                    u.err(&at, &field, format!("missing <{tag} link=\"...\"/>"));
                    At {
                        value: String::new(),
                        at: at.clone(),
                    }
                }
            }
        };
        let parent = link_ref(self, "parent");
        let child = link_ref(self, "child");
        let origin = self.origin(node, &field).unwrap_or(Placement::IDENTITY);

        let axis = match self.single(node, "axis", &field) {
            Some(a) => {
                self.unknown_attributes(a, &["xyz"], "axis", &name);
                At {
                    value: self
                        .vec3(a, "xyz", &format!("{field}.axis"), [1.0, 0.0, 0.0])
                        .unwrap_or([1.0, 0.0, 0.0]),
                    at: self.attr_loc(a, "xyz"),
                }
            }
            None => At {
                value: [1.0, 0.0, 0.0],
                at: at.clone(),
            },
        };

        let mut limits = None;
        if let Some(l) = self.single(node, "limit", &field) {
            limits = self.limit(l, &name, &field, kind);
        }

        let mut friction = Friction::default();
        let mut friction_at = None;
        if let Some(d) = self.single(node, "dynamics", &field) {
            friction_at = Some(self.loc(d));
            friction = self.dynamics(d, &name, &field);
        }

        let mut mimic = None;
        for child in node.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "origin" | "parent" | "child" | "axis" | "limit" | "dynamics" => {}
                "mimic" if mimic.is_none() => mimic = self.mimic(child, &name, &field),
                "mimic" => {
                    let a = self.loc(child);
                    self.err(&a, &field, "more than one <mimic>");
                }
                "safety_controller" => self.unused_element(
                    child,
                    "joint",
                    &name,
                    "soft limits and their gains are not modelled",
                ),
                "calibration" => self.unused_element(
                    child,
                    "joint",
                    &name,
                    "joint angles are measured from the URDF zero, reference positions are not modelled",
                ),
                _ => self.unused_element(child, "joint", &name, "unknown element"),
            }
        }

        Some(JointSpec {
            name,
            at,
            field,
            // Unreadable types count as movable so they cause no follow-up errors.
            kind: kind.unwrap_or(KindSpec::Revolute),
            parent,
            child,
            origin,
            axis,
            limits,
            friction,
            friction_at,
            mimic,
            poisoned: self.diags.len() > before || kind.is_none(),
        })
    }

    fn limit(
        &mut self,
        l: Node<'_, '_>,
        name: &str,
        field: &str,
        kind: Option<KindSpec>,
    ) -> Option<At<Limits>> {
        self.leaf_children(l, name);
        for a in l.attributes() {
            match a.name() {
                "lower" | "upper" => {}
                other => {
                    let known = matches!(other, "effort" | "velocity");
                    let at = Loc {
                        file: self.src.file.clone(),
                        position: Some(self.src.position(a.range().start)),
                    };
                    let (key, template) = if known {
                        (
                            "limit effort/velocity",
                            "attributes {items} are not used: jointgen has no effort or velocity bounds; give `voltage_limit` in `[drive.NAME]` to bound the input (joints {names})",
                        )
                    } else {
                        (
                            "limit unknown",
                            "unknown attributes {items} are not used (joints {names})",
                        )
                    };
                    self.warnings
                        .add(key, &at, "<limit>", template, name, Some(other));
                }
            }
        }
        let f = format!("{field}.limit");
        let continuous = kind == Some(KindSpec::Continuous);
        if continuous {
            if l.attribute("lower").is_some() || l.attribute("upper").is_some() {
                let at = self.loc(l);
                self.warnings.add(
                    "limit continuous",
                    &at,
                    "<limit>",
                    "`lower` and `upper` of continuous joints are not used: the workspace samples span -pi..pi (joints {names})",
                    name,
                    None,
                );
            }
            return None;
        }
        let (default_lower, default_upper) = if kind == Some(KindSpec::Prismatic) {
            (-0.5, 0.5)
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        let lower = self.number(l, "lower", &f, Some(default_lower));
        let upper = self.number(l, "upper", &f, Some(default_upper));
        Some(At {
            value: Limits {
                lower: lower?,
                upper: upper?,
            },
            at: self.loc(l),
        })
    }

    fn dynamics(&mut self, d: Node<'_, '_>, name: &str, field: &str) -> Friction {
        self.leaf_children(d, name);
        for a in d.attributes() {
            if matches!(a.name(), "damping" | "friction") {
                continue;
            }
            let at = Loc {
                file: self.src.file.clone(),
                position: Some(self.src.position(a.range().start)),
            };
            self.warnings.add(
                "dynamics nonstandard",
                &at,
                "<dynamics>",
                "non-standard attributes {items} are not used: link-side friction is `damping` (viscous) and `friction` (Coulomb), or `[friction.NAME]` in the description (joints {names})",
                name,
                Some(a.name()),
            );
        }
        let f = format!("{field}.dynamics");
        let viscous = self.number(d, "damping", &f, Some(0.0)).unwrap_or(0.0);
        let coulomb = self.number(d, "friction", &f, Some(0.0)).unwrap_or(0.0);
        Friction { viscous, coulomb }
    }

    fn mimic(&mut self, m: Node<'_, '_>, name: &str, field: &str) -> Option<Mimic> {
        self.unknown_attributes(m, &["joint", "multiplier", "offset"], "mimic", name);
        let f = format!("{field}.mimic");
        let at = self.loc(m);
        let leader = match m.attribute("joint") {
            Some(j) => j.to_owned(),
            None => {
                self.err(&at, &f, "<mimic> is missing required attribute `joint`");
                return None;
            }
        };
        let multiplier = self.number(m, "multiplier", &f, Some(1.0))?;
        let offset = self.number(m, "offset", &f, Some(0.0))?;
        Some(Mimic {
            leader,
            multiplier,
            offset,
            at,
        })
    }
}
