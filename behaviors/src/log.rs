//! What BehaviorTree.CPP's loggers write about a tree besides its transitions
//! ([`crate::Transition`]): the tree as `WriteTreeToXML(tree, true, true)` writes it (each node
//! with its `_uid`, each subtree with its `_fullpath`, then the node models), and each node's
//! full path, so that a log of ours opens in Groot2 like one of BT.CPP's. The `.db3` and
//! `.btlog` files themselves are written by `crates/treelog` (it needs SQLite).

use std::fmt::Write as _;

use crate::model::escape;
use crate::tree::{Behaviour, Tree};

impl<W> Tree<W> {
    /// Each node's UID and full path, in UID order: the instance name (the `name` attribute,
    /// else the type followed by `::<uid>`), under the path of the subtree it is in
    /// (`Subtree::3/Grasp`), as BT.CPP's `TreeNode::fullPath` gives it.
    pub fn node_paths(&self) -> Vec<(u16, String)> {
        let mut out = Vec::new();
        self.paths_from(self.root, "", &mut out);
        out.sort_by_key(|(uid, _)| *uid);
        out
    }

    fn paths_from(&self, i: usize, prefix: &str, out: &mut Vec<(u16, String)>) {
        let slot = &self.slots[i];
        let uid = uid_of(i);
        let kind = self.type_of(i);
        let instance = if slot.name == kind { format!("{kind}::{uid}") } else { slot.name.clone() };
        let path = format!("{prefix}{instance}");
        out.push((uid, path.clone()));
        let inner = if matches!(slot.behaviour, Behaviour::SubTree) { format!("{path}/") } else { prefix.to_string() };
        for &c in &slot.children {
            self.paths_from(c, &inner, out);
        }
    }

    /// The tree as BT.CPP's `WriteTreeToXML(tree, true, true)` writes it for its loggers: one
    /// `<BehaviorTree>` per subtree instance (the main tree first, `_fullpath=""`), every node
    /// with its `_uid`, and `model` (a `<TreeNodesModel>` element, [`crate::nodes_model_xml`])
    /// at the end.
    pub fn metadata_xml(&self, model: &str) -> String {
        // In UID order: slot `i`'s path is at `i`.
        let paths = self.node_paths();
        let mut trees = vec![(self.main.clone(), String::new(), self.root)];
        self.trees_below(self.root, &paths, &mut trees);
        let mut xml = String::from("<root BTCPP_format=\"4\">\n");
        for (id, path, root) in &trees {
            let _ = writeln!(xml, "  <BehaviorTree ID=\"{}\" _fullpath=\"{}\">", escape(id), escape(path));
            self.write_node(*root, 2, &paths, &mut xml);
            xml.push_str("  </BehaviorTree>\n");
        }
        xml.push_str(model);
        if !model.ends_with('\n') {
            xml.push('\n');
        }
        xml.push_str("</root>\n");
        xml
    }

    /// The subtree instances under `i`, each as (tree ID, path, root), in the order BT.CPP makes
    /// them: depth first, a subtree's own subtrees right after it.
    fn trees_below(&self, i: usize, paths: &[(u16, String)], out: &mut Vec<(String, String, usize)>) {
        let mut found = Vec::new();
        self.subtrees_below(i, &mut found);
        for s in found {
            let body = self.slots[s].children[0];
            out.push((self.type_of(s), paths[s].1.clone(), body));
            self.trees_below(body, paths, out);
        }
    }

    /// The SubTree nodes under `i` within its own tree (not inside those subtrees), in order.
    fn subtrees_below(&self, i: usize, out: &mut Vec<usize>) {
        for &c in &self.slots[i].children {
            if matches!(self.slots[c].behaviour, Behaviour::SubTree) {
                out.push(c);
            } else {
                self.subtrees_below(c, out);
            }
        }
    }

    /// The node's type: a SubTree's is the ID of the tree it includes.
    fn type_of(&self, i: usize) -> String {
        let slot = &self.slots[i];
        match slot.behaviour {
            Behaviour::SubTree => {
                slot.attrs.iter().find(|(k, _)| k == "ID").map(|(_, v)| v.clone()).unwrap_or_default()
            }
            _ => slot.id.clone(),
        }
    }

    fn write_node(&self, i: usize, depth: usize, paths: &[(u16, String)], xml: &mut String) {
        let slot = &self.slots[i];
        let indent = "  ".repeat(depth);
        let mut attrs = String::new();
        if matches!(slot.behaviour, Behaviour::SubTree) {
            let _ = write!(attrs, " ID=\"{}\" _fullpath=\"{}\"", escape(&self.type_of(i)), escape(&paths[i].1));
        } else {
            let _ = write!(attrs, " name=\"{}\"", escape(&slot.name));
        }
        let _ = write!(attrs, " _uid=\"{}\"", uid_of(i));
        for (k, v) in slot.attrs.iter().filter(|(k, _)| k != "ID") {
            let _ = write!(attrs, " {k}=\"{}\"", escape(v));
        }
        let tag = &slot.id;
        let inline = matches!(slot.behaviour, Behaviour::SubTree) || slot.children.is_empty();
        if inline {
            let _ = writeln!(xml, "{indent}<{tag}{attrs}/>");
            return;
        }
        let _ = writeln!(xml, "{indent}<{tag}{attrs}>");
        for &c in &slot.children {
            self.write_node(c, depth + 1, paths, xml);
        }
        let _ = writeln!(xml, "{indent}</{tag}>");
    }
}

/// BT.CPP's UID of slot `i` (slots are made depth first from the root, as BT.CPP numbers nodes
/// from 1).
pub(crate) fn uid_of(i: usize) -> u16 {
    (i + 1).min(u16::MAX as usize) as u16
}
