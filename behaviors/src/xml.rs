//! Loading BehaviorTree.CPP v4 XML: `<root BTCPP_format="4" main_tree_to_execute="…">`, one or
//! more `<BehaviorTree ID="…">`, an optional `<TreeNodesModel>`. Nodes are written compactly
//! (`<Sequence>`, `<PreGrasp …/>`) or explicitly (`<Action ID="PreGrasp" …/>`).

use std::collections::HashMap;
use std::path::Path;

use garmentflow_types::InputError;
use roxmltree::{Document, Node};

use crate::blackboard::Blackboard;
use crate::builtin::Control;
use crate::model::check_model;
use crate::ports::{blackboard_key, Binding, PortSpec};
use crate::registry::{is_output, Registry};
use crate::tree::{Behaviour, NodeStatus, Progress, Slot, Tree};

/// The deepest nesting of nodes a tree may have, subtrees included (the loader and the tree's
/// tick recurse once per level: a file nested thousands deep would overflow the stack; real
/// trees are a few tens deep).
pub const MAX_DEPTH: usize = 128;
/// The most nodes a tree may expand to, subtrees included (a subtree used ten times in a tree
/// used ten times ... grows exponentially).
pub const MAX_NODES: usize = 20_000;
/// The largest tree file read, bytes.
pub const MAX_FILE_BYTES: u64 = 4 << 20;

/// The explicit element names, whose `ID` attribute names the node.
const EXPLICIT: [&str; 4] = ["Action", "Condition", "Control", "Decorator"];

impl<W: 'static> Tree<W> {
    /// Reads and builds the tree in `path`.
    pub fn load(path: &Path, registry: &Registry<W>) -> Result<Self, InputError> {
        let size = std::fs::metadata(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?.len();
        if size > MAX_FILE_BYTES {
            return Err(InputError::new(
                path,
                format!("{size} bytes, more than the {MAX_FILE_BYTES} a tree file may have"),
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        Self::from_xml(&text, path, registry)
    }

    /// Builds the tree in `text`; `path` names it in errors.
    pub fn from_xml(text: &str, path: &Path, registry: &Registry<W>) -> Result<Self, InputError> {
        // The XML parser recurses once per element level: measure the nesting before it runs.
        if let Some(offset) = too_deep(text.as_bytes(), MAX_DEPTH + XML_LEVELS_ABOVE_NODES) {
            let line = 1 + text.as_bytes()[..offset].iter().filter(|&&b| b == b'\n').count();
            let col = 1 + offset - text[..offset].rfind('\n').map_or(0, |n| n + 1);
            return Err(InputError::at(path, line, col, format!("nodes nested more than {MAX_DEPTH} deep")));
        }
        let doc = Document::parse(text).map_err(|e| {
            let pos = e.pos();
            InputError::at(path, pos.row as usize, pos.col as usize, format!("malformed XML: {e}"))
        })?;
        let mut builder = Builder { doc: &doc, path, registry, trees: HashMap::new(), types: HashMap::new(), depth: 0 };
        let root = doc.root_element();
        if root.tag_name().name() != "root" {
            return Err(builder.error(root, format!("the top element is <{}>, not <root>", root.tag_name().name())));
        }
        match root.attribute("BTCPP_format") {
            Some("4") => {}
            Some(v) => return Err(builder.error(root, format!("BTCPP_format=\"{v}\": only format 4 is read"))),
            None => return Err(builder.error(root, "<root> lacks BTCPP_format=\"4\"")),
        }
        let mut model = None;
        for child in elements(root) {
            match child.tag_name().name() {
                "BehaviorTree" => {
                    let id = builder.required(child, "ID")?;
                    if builder.trees.insert(id.to_string(), child).is_some() {
                        return Err(builder.error(child, format!("BehaviorTree `{id}` is defined twice")));
                    }
                }
                "TreeNodesModel" => model = Some(child),
                "include" => return Err(builder.error(child, "<include> is not supported: keep the trees in one file")),
                other => return Err(builder.error(child, format!("unexpected <{other}> under <root>"))),
            }
        }
        if let Some(model) = model {
            check_model(&builder, model)?;
        }
        let main = match root.attribute("main_tree_to_execute") {
            Some(id) => id.to_string(),
            None if builder.trees.len() == 1 => builder.trees.keys().next().cloned().unwrap_or_default(),
            None => return Err(builder.error(root, "several trees and no main_tree_to_execute")),
        };
        let Some(&main_node) = builder.trees.get(&main) else {
            return Err(builder.error(root, format!("main_tree_to_execute names `{main}`, which is not defined")));
        };
        let mut tree = Tree {
            slots: Vec::new(),
            board: Blackboard::new(),
            root: 0,
            failure: None,
            file: path.into(),
            interrupt: None,
            fault: None,
            transitions: None,
            main: main.clone(),
        };
        let mut stack = vec![main.clone()];
        tree.root = builder.tree_body(&mut tree, main_node, 0, &mut stack)?;
        Ok(tree)
    }
}

/// The attributes of `node` as written, but for those named in `skip`.
fn written_attrs(node: Node, skip: &[&str]) -> Vec<(String, String)> {
    node.attributes()
        .filter(|a| !skip.contains(&a.name()))
        .map(|a| (a.name().to_string(), a.value().to_string()))
        .collect()
}

/// Elements above a tree's first node: `<root>` and `<BehaviorTree>`.
const XML_LEVELS_ABOVE_NODES: usize = 2;

/// The byte offset of the first element nested deeper than `limit`, by a lexical scan that
/// skips comments, CDATA, processing instructions, declarations and quoted attribute values
/// (so it never counts fewer levels than a parser would).
fn too_deep(text: &[u8], limit: usize) -> Option<usize> {
    let find = |from: usize, pat: &[u8]| {
        text[from.min(text.len())..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(text.len(), |p| from + p + pat.len())
    };
    let (mut i, mut depth) = (0, 0usize);
    while i < text.len() {
        if text[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &text[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = find(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(i + 2, b">");
        } else {
            let start = i;
            let mut quote = None;
            i += 1;
            while i < text.len() {
                match (quote, text[i]) {
                    (Some(q), c) if c == q => quote = None,
                    (None, b'"' | b'\'') => quote = Some(text[i]),
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            if text.get(i.wrapping_sub(1)) != Some(&b'/') {
                depth += 1;
                if depth > limit {
                    return Some(start);
                }
            }
            i += 1;
        }
    }
    None
}

/// The child elements of a node, with comments and whitespace skipped.
pub(crate) fn elements<'a, 'i>(node: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(Node::is_element)
}

pub(crate) struct Builder<'d, 'i, W> {
    pub doc: &'d Document<'i>,
    pub path: &'d Path,
    pub registry: &'d Registry<W>,
    pub trees: HashMap<String, Node<'d, 'i>>,
    /// Type of every blackboard entry used so far, with the line of its first use.
    types: HashMap<(usize, String), (&'static str, usize)>,
    /// How deep the node being built is.
    depth: usize,
}

impl<W: 'static> Builder<'_, '_, W> {
    pub fn line(&self, node: Node) -> (usize, usize) {
        let pos = self.doc.text_pos_at(node.range().start);
        (pos.row as usize, pos.col as usize)
    }

    pub fn error(&self, node: Node, message: impl Into<String>) -> InputError {
        let (line, col) = self.line(node);
        InputError::at(self.path, line, col, message)
    }

    pub fn required<'a>(&self, node: Node<'a, '_>, attr: &str) -> Result<&'a str, InputError> {
        node.attribute(attr)
            .ok_or_else(|| self.error(node, format!("<{}> lacks the `{attr}` attribute", node.tag_name().name())))
    }

    /// A `<BehaviorTree>` has exactly one child: the tree's root node.
    fn tree_body(
        &mut self,
        tree: &mut Tree<W>,
        def: Node,
        scope: usize,
        stack: &mut Vec<String>,
    ) -> Result<usize, InputError> {
        let mut kids = elements(def);
        let (Some(first), None) = (kids.next(), kids.next()) else {
            return Err(self.error(def, "a BehaviorTree must have exactly one child node"));
        };
        self.node(tree, first, scope, stack)
    }

    /// Builds `node` and everything under it, refusing trees deeper than [`MAX_DEPTH`] or larger
    /// than [`MAX_NODES`] before they exhaust the stack or memory.
    fn node(
        &mut self,
        tree: &mut Tree<W>,
        node: Node,
        scope: usize,
        stack: &mut Vec<String>,
    ) -> Result<usize, InputError> {
        if self.depth >= MAX_DEPTH {
            return Err(self.error(node, format!("nodes nested more than {MAX_DEPTH} deep (subtrees included)")));
        }
        if tree.slots.len() >= MAX_NODES {
            return Err(
                self.error(node, format!("the tree expands to more than {MAX_NODES} nodes (subtrees included)"))
            );
        }
        self.depth += 1;
        let built = self.build_node(tree, node, scope, stack);
        self.depth -= 1;
        built
    }

    fn build_node(
        &mut self,
        tree: &mut Tree<W>,
        node: Node,
        scope: usize,
        stack: &mut Vec<String>,
    ) -> Result<usize, InputError> {
        let tag = node.tag_name().name();
        let explicit = EXPLICIT.contains(&tag);
        let id = if explicit { self.required(node, "ID")? } else { tag };
        if id == "SubTree" {
            return self.subtree(tree, node, scope, stack);
        }
        for text in node.children().filter(|c| c.is_text()) {
            if !text.text().unwrap_or("").trim().is_empty() {
                return Err(self.error(text, format!("unexpected text inside <{tag}>")));
            }
        }
        let children: Vec<Node> = elements(node).collect();
        let (behaviour, specs) = if let Some(control) = Control::from_id(id) {
            if control.is_decorator() && children.len() != 1 {
                return Err(
                    self.error(node, format!("decorator `{id}` needs exactly one child, has {}", children.len()))
                );
            }
            if children.is_empty() {
                return Err(self.error(node, format!("control `{id}` needs at least one child")));
            }
            (Behaviour::Control(control, Progress::default()), control.ports())
        } else if let Some(entry) = self.registry.leaves.get(id) {
            if !children.is_empty() {
                return Err(self.error(node, format!("`{id}` is a leaf and cannot have children")));
            }
            (Behaviour::Leaf((entry.factory)()), entry.ports.clone())
        } else {
            return Err(self.error(node, format!("unknown node `{id}` (not built in, not registered)")));
        };
        let ports = self.bind(&tree.board, node, id, explicit, &specs, scope)?;
        let name = node.attribute("name").unwrap_or(id).to_string();
        let index = tree.slots.len();
        let attrs = written_attrs(node, &["ID", "name"]);
        tree.slots.push(Slot {
            id: id.to_string(),
            name,
            attrs,
            children: Vec::new(),
            status: NodeStatus::Idle,
            ports,
            scope,
            behaviour,
        });
        for child in children {
            let c = self.node(tree, child, scope, stack)?;
            tree.slots[index].children.push(c);
        }
        Ok(index)
    }

    /// Binds the attributes of `node` to the declared ports; every port is accounted for.
    fn bind(
        &mut self,
        board: &Blackboard,
        node: Node,
        id: &str,
        explicit: bool,
        specs: &[PortSpec],
        scope: usize,
    ) -> Result<HashMap<&'static str, Binding>, InputError> {
        let mut ports = HashMap::new();
        for attr in node.attributes() {
            let name = attr.name();
            if name == "name" || (explicit && name == "ID") {
                continue;
            }
            if name.starts_with('_') {
                return Err(
                    self.error(node, format!("attribute `{name}`: BT.CPP scripting attributes are not supported"))
                );
            }
            let Some(spec) = specs.iter().find(|s| s.name == name) else {
                let known: Vec<&str> = specs.iter().map(|s| s.name).collect();
                let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
                return Err(self.error(node, format!("`{id}` has no port `{name}` (its ports: {known})")));
            };
            ports.insert(spec.name, self.binding(board, node, id, spec, attr.value(), scope)?);
        }
        for spec in specs {
            if ports.contains_key(spec.name) {
                continue;
            }
            let Some(default) = spec.default else {
                return Err(self.error(node, format!("`{id}` lacks its required port `{}`", spec.name)));
            };
            ports.insert(spec.name, self.binding(board, node, id, spec, default, scope)?);
        }
        Ok(ports)
    }

    fn binding(
        &mut self,
        board: &Blackboard,
        node: Node,
        id: &str,
        spec: &PortSpec,
        value: &str,
        scope: usize,
    ) -> Result<Binding, InputError> {
        if let Some(key) = blackboard_key(value) {
            if key.is_empty() {
                return Err(self.error(node, format!("`{id}` port `{}`: empty blackboard key", spec.name)));
            }
            self.check_type(node, board.resolve(scope, key), spec)?;
            return Ok(Binding::Key(key.to_string()));
        }
        if is_output(spec) {
            return Err(self.error(
                node,
                format!("`{id}` output port `{}` must name a blackboard entry, as `{{key}}`", spec.name),
            ));
        }
        (spec.parse)(value)
            .map(Binding::Literal)
            .map_err(|e| self.error(node, format!("`{id}` port `{}`: {e}", spec.name)))
    }

    /// One blackboard entry, one type (strings convert to anything, as in BT.CPP).
    fn check_type(&mut self, node: Node, key: (usize, String), spec: &PortSpec) -> Result<(), InputError> {
        const TEXT: &str = "std::string";
        let line = self.line(node).0;
        match self.types.get(&key) {
            Some(&(ty, _)) if ty == spec.type_name || ty == TEXT || spec.type_name == TEXT => {}
            Some(&(ty, first)) => {
                return Err(self
                    .error(node, format!("entry `{}` is a {} here but a {ty} on line {first}", key.1, spec.type_name)))
            }
            None => {
                self.types.insert(key, (spec.type_name, line));
            }
        }
        Ok(())
    }

    /// `<SubTree ID="X" port="{parent_key}" other="literal" _autoremap="true"/>`.
    fn subtree(
        &mut self,
        tree: &mut Tree<W>,
        node: Node,
        scope: usize,
        stack: &mut Vec<String>,
    ) -> Result<usize, InputError> {
        let id = self.required(node, "ID")?;
        let Some(&def) = self.trees.get(id) else {
            return Err(self.error(node, format!("SubTree names `{id}`, which is not defined")));
        };
        if stack.iter().any(|s| s == id) {
            return Err(self.error(node, format!("SubTree `{id}` includes itself ({})", stack.join(" > "))));
        }
        if elements(node).next().is_some() {
            return Err(self.error(node, "a SubTree element has no children"));
        }
        let mut remap = HashMap::new();
        let mut literals = Vec::new();
        let mut auto = false;
        for attr in node.attributes() {
            match attr.name() {
                "ID" | "name" => {}
                "_autoremap" => {
                    auto = match attr.value() {
                        "true" | "1" => true,
                        "false" | "0" => false,
                        v => return Err(self.error(node, format!("_autoremap=\"{v}\" is not a boolean"))),
                    }
                }
                n if n.starts_with('_') => {
                    return Err(
                        self.error(node, format!("attribute `{n}`: BT.CPP scripting attributes are not supported"))
                    )
                }
                n => match blackboard_key(attr.value()) {
                    Some(key) => {
                        remap.insert(n.to_string(), key.to_string());
                    }
                    None => literals.push((n.to_string(), attr.value().to_string())),
                },
            }
        }
        let child_scope = tree.board.add_scope(scope, remap, auto);
        for (key, text) in &literals {
            tree.board.set_local_text(child_scope, key, text);
        }
        let index = tree.slots.len();
        let attrs =
            std::iter::once(("ID".to_string(), id.to_string())).chain(written_attrs(node, &["ID", "name"])).collect();
        tree.slots.push(Slot {
            id: "SubTree".into(),
            name: node.attribute("name").unwrap_or(id).to_string(),
            attrs,
            children: Vec::new(),
            status: NodeStatus::Idle,
            ports: HashMap::new(),
            scope,
            behaviour: Behaviour::SubTree,
        });
        stack.push(id.to_string());
        let body = self.tree_body(tree, def, child_scope, stack)?;
        stack.pop();
        tree.slots[index].children.push(body);
        Ok(index)
    }
}

#[cfg(test)]
mod tests {
    use super::too_deep;

    #[test]
    fn nesting_is_measured_past_comments_quotes_and_self_closing_elements() {
        let xml = br#"<?xml version="1.0"?><!-- <a><a><a> --><r><a x="/>"><b/><c y='>'></c><![CDATA[<d><d>]]></a></r>"#;
        // r > a > c is the deepest (3): the comment, the quoted `/>` and `>`, <b/> and the CDATA
        // add nothing.
        assert_eq!(too_deep(xml, 3), None);
        assert_eq!(too_deep(xml, 2).map(|o| &xml[o..o + 2]), Some(&b"<c"[..]));
        assert_eq!(too_deep(xml, 1).map(|o| &xml[o..o + 2]), Some(&b"<a"[..]));
        assert_eq!(too_deep(b"<r><a><b/></a></r>", 2), None);
        assert!(too_deep(b"<r><a><b></b></a></r>", 2).is_some());
        assert_eq!(too_deep(b"<unclosed x=\"", 0), Some(0));
    }
}
