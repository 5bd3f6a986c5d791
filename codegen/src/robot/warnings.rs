//! Grouped warnings: the same kind of unused input on many joints (the
//! Panda's seven `<safety_controller>` elements) becomes one diagnostic at the
//! first occurrence that names every joint, so the list stays short.
//!
//! Only collection and wording live here; what is worth a warning is decided
//! by the URDF reader and the reduction.

use std::collections::{BTreeMap, BTreeSet};

use super::tree::Loc;
use crate::diagnostic::Diagnostic;

/// Names listed in full up to this many; beyond, the rest are counted.
const MAX_NAMES: usize = 10;

struct Group {
    at: Loc,
    field: String,
    template: String,
    names: Vec<String>,
    items: Vec<String>,
    /// `names` and `items` as sets (prefixed "n" and "i"), for linear-time grouping.
    seen: BTreeSet<String>,
}

/// Warnings in first-seen order, grouped by key.
#[derive(Default)]
pub(crate) struct Warnings {
    groups: Vec<Group>,
    index: BTreeMap<String, usize>,
}

impl Warnings {
    /// Adds an occurrence. Occurrences with the same `key` share one
    /// diagnostic (at the first one's place, with the first one's field and
    /// template); `{names}` in the template becomes the list of `name`s and
    /// `{items}` the list of `item`s (e.g. attribute names), each without
    /// repetitions.
    pub fn add(
        &mut self,
        key: &str,
        at: &Loc,
        field: &str,
        template: &str,
        name: &str,
        item: Option<&str>,
    ) {
        let index = match self.index.get(key) {
            Some(&i) => i,
            None => {
                self.index.insert(key.to_owned(), self.groups.len());
                self.groups.push(Group {
                    at: at.clone(),
                    field: field.to_owned(),
                    template: template.to_owned(),
                    names: Vec::new(),
                    items: Vec::new(),
                    seen: BTreeSet::new(),
                });
                self.groups.len() - 1
            }
        };
        if let Some(g) = self.groups.get_mut(index) {
            if !name.is_empty() && g.seen.insert(format!("n{name}")) {
                g.names.push(name.to_owned());
            }
            if let Some(item) = item
                && g.seen.insert(format!("i{item}"))
            {
                g.items.push(item.to_owned());
            }
        }
    }

    /// One diagnostic per group, in file and then reading order.
    pub fn finish(self) -> Vec<Diagnostic> {
        let mut groups = self.groups;
        // Stable: groups at the same place keep their first-seen order.
        groups.sort_by(|a, b| {
            (&a.at.file, a.at.position.is_none(), a.at.position).cmp(&(
                &b.at.file,
                b.at.position.is_none(),
                b.at.position,
            ))
        });
        groups
            .into_iter()
            .map(|g| {
                let message = g
                    .template
                    .replace("{names}", &list(&g.names))
                    .replace("{items}", &list(&g.items));
                g.at.diag(g.field, message)
            })
            .collect()
    }
}

/// `a, b, c` or `a, b, ... and 7 more`, with backticks.
pub(crate) fn list(names: &[String]) -> String {
    let shown: Vec<String> = names
        .iter()
        .take(MAX_NAMES)
        .map(|n| format!("`{n}`"))
        .collect();
    let mut s = shown.join(", ");
    if names.len() > MAX_NAMES {
        s.push_str(&format!(" and {} more", names.len() - MAX_NAMES));
    }
    s
}
