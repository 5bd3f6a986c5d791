//! `repair_inertia` (docs/description-format.md, "Repairing an impossible
//! inertia"): the listed links' physically impossible inertias replaced by
//! the nearest valid ones before validation, each with a warning.

use super::schema::did_you_mean;
use super::spatial;
use super::tree::{At, Tree};
use super::validate;
use super::warnings::Warnings;
use crate::diagnostic::Diagnostic;

/// `repair_inertia`: each listed link's inertia, where it is physically
/// impossible, replaced by the nearest physical one
/// ([`spatial::nearest_physical_inertia`]) with a warning that says
/// what changed; a listed link that is fine gets a warning, an unknown
/// one an error.
pub(crate) fn repair_inertias(
    tree: &mut Tree,
    list: &At<Vec<At<String>>>,
    diags: &mut Vec<Diagnostic>,
    warnings: &mut Warnings,
) {
    let names: Vec<String> = tree.links.iter().map(|l| l.name.clone()).collect();
    for (i, entry) in list.value.iter().enumerate() {
        let field = format!("repair_inertia[{i}]");
        let Some(link) = tree.links.iter_mut().find(|l| l.name == entry.value) else {
            let hint = did_you_mean(&entry.value, names.iter().map(String::as_str));
            let d = entry
                .at
                .diag(field, format!("no link `{}`{hint}", entry.value));
            diags.push(d);
            continue;
        };
        if link.poisoned {
            continue;
        }
        let Some(problem) = validate::inertia_problem(&link.tensor_as_written) else {
            let msg = format!(
                "link `{}` has a physically valid inertia: nothing to repair (remove it from `repair_inertia`)",
                link.name
            );
            warnings.add(
                &format!("repair-noop:{}", link.name),
                &entry.at,
                &field,
                &msg,
                "",
                None,
            );
            continue;
        };
        let repaired = spatial::nearest_physical_inertia(&link.tensor_as_written);
        let after = spatial::symmetric_eigenvalues(&repaired);
        link.tensor_as_written = repaired;
        link.inertia.inertia = spatial::nearest_physical_inertia(&link.inertia.inertia);
        let moments: Vec<String> = after.iter().map(|x| format!("{x:.6e}")).collect();
        let msg = format!(
            "repaired (`repair_inertia`): it {problem}; replaced by the nearest physically valid tensor (Frobenius norm, same principal axes): principal moments [{}] kg m^2",
            moments.join(", ")
        );
        let at = link.tensor_at.clone();
        let lfield = format!("{}.inertia", link.field);
        warnings.add(
            &format!("repair:{}", link.name),
            &at,
            &lfield,
            &msg,
            "",
            None,
        );
    }
}
