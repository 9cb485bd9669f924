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

/// The explicit element names, whose `ID` attribute names the node.
const EXPLICIT: [&str; 4] = ["Action", "Condition", "Control", "Decorator"];

impl<W: 'static> Tree<W> {
    /// Reads and builds the tree in `path`.
    pub fn load(path: &Path, registry: &Registry<W>) -> Result<Self, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        Self::from_xml(&text, path, registry)
    }

    /// Builds the tree in `text`; `path` names it in errors.
    pub fn from_xml(text: &str, path: &Path, registry: &Registry<W>) -> Result<Self, InputError> {
        let doc = Document::parse(text).map_err(|e| {
            let pos = e.pos();
            InputError::at(path, pos.row as usize, pos.col as usize, format!("malformed XML: {e}"))
        })?;
        let mut builder = Builder { doc: &doc, path, registry, trees: HashMap::new(), types: HashMap::new() };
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
        let mut tree = Tree { slots: Vec::new(), board: Blackboard::new(), root: 0, failure: None, file: path.into() };
        let mut stack = vec![main.clone()];
        tree.root = builder.tree_body(&mut tree, main_node, 0, &mut stack)?;
        Ok(tree)
    }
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

    fn node(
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
        tree.slots.push(Slot {
            id: id.to_string(),
            name,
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
        tree.slots.push(Slot {
            id: "SubTree".into(),
            name: node.attribute("name").unwrap_or(id).to_string(),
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
