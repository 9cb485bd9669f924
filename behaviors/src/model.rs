//! TreeNodesModel: the node palette Groot2 reads from a tree file. We write it from the registry
//! and, when a file carries one, check that it says what the registry says.

use std::fmt::Write;

use garmentflow_types::InputError;
use roxmltree::Node;

use crate::builtin::{Control, LEAVES};
use crate::ports::PortSpec;
use crate::registry::Registry;
use crate::xml::{elements, Builder};

/// The `<TreeNodesModel>` element for every application leaf of `registry` (built-ins left out),
/// indented for inclusion under `<root>`.
pub fn nodes_model_xml<W: 'static>(registry: &Registry<W>) -> String {
    let mut out = String::from("  <TreeNodesModel>\n");
    for (id, kind, ports) in registry.leaves().filter(|(id, ..)| !LEAVES.contains(id)) {
        if ports.is_empty() {
            let _ = writeln!(out, "    <{} ID=\"{id}\"/>", kind.tag());
            continue;
        }
        let _ = writeln!(out, "    <{} ID=\"{id}\">", kind.tag());
        for p in ports {
            let default = p.default.map(|d| format!(" default=\"{}\"", escape(d))).unwrap_or_default();
            let _ = writeln!(
                out,
                "      <{tag} name=\"{}\" type=\"{}\"{default}>{}</{tag}>",
                p.name,
                escape(p.type_name),
                escape(p.description),
                tag = p.direction.model_tag()
            );
        }
        let _ = writeln!(out, "    </{}>", kind.tag());
    }
    out.push_str("  </TreeNodesModel>\n");
    out
}

pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Checks a file's TreeNodesModel against the registry: every entry names a registered leaf (or a
/// defined subtree) of the right kind, with the registered ports, directions and types.
pub(crate) fn check_model<W: 'static>(b: &Builder<'_, '_, W>, model: Node) -> Result<(), InputError> {
    for entry in elements(model) {
        let tag = entry.tag_name().name();
        let id = b.required(entry, "ID")?;
        if tag == "SubTree" {
            if !b.trees.contains_key(id) {
                return Err(b.error(entry, format!("TreeNodesModel declares SubTree `{id}`, which is not defined")));
            }
            continue;
        }
        if Control::from_id(id).is_some() {
            continue;
        }
        let Some(leaf) = b.registry.leaves.get(id) else {
            return Err(b.error(entry, format!("TreeNodesModel declares `{id}`, which is not registered")));
        };
        if tag != leaf.kind.tag() {
            return Err(b.error(
                entry,
                format!("TreeNodesModel declares `{id}` as {tag}, it is registered as {}", leaf.kind.tag()),
            ));
        }
        let mut seen = Vec::new();
        for port in elements(entry) {
            let name = b.required(port, "name")?;
            let Some(spec) = leaf.ports.iter().find(|p| p.name == name) else {
                return Err(b.error(port, format!("TreeNodesModel: `{id}` has no port `{name}`")));
            };
            check_port(b, port, id, spec)?;
            seen.push(name);
        }
        if let Some(missing) = leaf.ports.iter().find(|p| !seen.contains(&p.name)) {
            return Err(b.error(entry, format!("TreeNodesModel: `{id}` lacks its port `{}`", missing.name)));
        }
    }
    Ok(())
}

fn check_port<W: 'static>(b: &Builder<'_, '_, W>, port: Node, id: &str, spec: &PortSpec) -> Result<(), InputError> {
    let tag = port.tag_name().name();
    if tag != spec.direction.model_tag() {
        let msg =
            format!("TreeNodesModel: `{id}` port `{}` is an {}, not {tag}", spec.name, spec.direction.model_tag());
        return Err(b.error(port, msg));
    }
    if let Some(ty) = port.attribute("type") {
        if ty != spec.type_name {
            let msg = format!("TreeNodesModel: `{id}` port `{}` has type {}, not {ty}", spec.name, spec.type_name);
            return Err(b.error(port, msg));
        }
    }
    Ok(())
}
