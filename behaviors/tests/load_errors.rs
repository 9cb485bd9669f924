//! Trees that must be rejected at load, each with the file, the line and the problem named.

use std::path::Path;

use garmentflow_behaviors::{nodes_model_xml, Ctx, Leaf, LeafKind, PortSpec, Registry, Status, Tree};

struct Noop;
impl Leaf<()> for Noop {
    fn tick(&mut self, _: &mut Ctx<'_, ()>) -> Status {
        Status::Success
    }
}

fn registry() -> Registry<()> {
    let mut r = Registry::new();
    let ports = vec![
        PortSpec::input::<f64>("distance", "metres").with_default("0.05"),
        PortSpec::input::<i64>("count", "how many"),
        PortSpec::output::<f64>("result", "the answer"),
    ];
    r.register("Move", LeafKind::Action, ports, || Noop);
    r.register("Near", LeafKind::Condition, vec![PortSpec::input::<String>("what", "a name")], || Noop);
    r
}

fn load(xml: &str) -> Result<Tree<()>, String> {
    Tree::from_xml(xml, Path::new("trees/bad.xml"), &registry()).map_err(|e| e.to_string())
}

fn wrap(body: &str) -> String {
    format!("<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"Main\">\n{body}\n</BehaviorTree>\n</root>")
}

fn rejects(xml: &str, line: usize, message: &str) {
    let err = match load(xml) {
        Ok(_) => panic!("accepted: {xml}"),
        Err(e) => e,
    };
    assert!(err.starts_with(&format!("trees/bad.xml:{line}:")), "wrong place in `{err}`, wanted line {line}");
    assert!(err.contains(message), "`{err}` does not say `{message}`");
}

#[test]
fn a_good_tree_loads() {
    let tree = load(&wrap(r#"<Sequence><Move count="2" result="{r}"/><Near what="peg"/></Sequence>"#)).unwrap();
    assert_eq!(tree.node_ids(), ["Sequence", "Move", "Near"]);
}

#[test]
fn the_outline_gives_every_node_its_depth_and_name() {
    let tree = load(&wrap(
        r#"<Fallback name="Either"><Sequence name="First"><Move count="1" result="{r}" name="Go"/></Sequence><Near what="peg"/></Fallback>"#,
    ))
    .unwrap();
    let outline = tree.outline();
    let got: Vec<(usize, &str, &str)> = outline.iter().map(|n| (n.depth, n.id.as_str(), n.name.as_str())).collect();
    assert_eq!(got, [(0, "Fallback", "Either"), (1, "Sequence", "First"), (2, "Move", "Go"), (1, "Near", "Near")]);
}

#[test]
fn malformed_xml_names_the_line() {
    rejects(
        "<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"Main\">\n<Sequence>\n</BehaviorTree></root>",
        4,
        "malformed XML",
    );
}

#[test]
fn the_format_must_be_v4() {
    rejects("<root>\n<BehaviorTree ID=\"M\"><Near what=\"x\"/></BehaviorTree></root>", 1, "BTCPP_format");
    rejects("<root BTCPP_format=\"3\"><BehaviorTree ID=\"M\"/></root>", 1, "only format 4");
    rejects("<tree BTCPP_format=\"4\"/>", 1, "not <root>");
}

#[test]
fn unknown_nodes_and_ports_are_rejected() {
    rejects(&wrap("<Sequence>\n<Grab/>\n</Sequence>"), 4, "unknown node `Grab`");
    rejects(
        &wrap("<Move count=\"1\" result=\"{r}\" speed=\"2\"/>"),
        3,
        "`Move` has no port `speed` (its ports: distance, count, result)",
    );
    rejects(
        &wrap("<Sequence foo=\"1\"><Near what=\"x\"/></Sequence>"),
        3,
        "`Sequence` has no port `foo` (its ports: none)",
    );
}

#[test]
fn malformed_attributes_are_rejected() {
    rejects(&wrap("<Move count=\"two\" result=\"{r}\"/>"), 3, "port `count`: `two` is not a valid int");
    rejects(&wrap("<Move count=\"1\" distance=\"5cm\" result=\"{r}\"/>"), 3, "`5cm` is not a valid double");
    rejects(&wrap("<Timeout msec=\"-5\"><Near what=\"x\"/></Timeout>"), 3, "is not a valid unsigned int");
    rejects(
        &wrap("<RetryUntilSuccessful><Near what=\"x\"/></RetryUntilSuccessful>"),
        3,
        "lacks its required port `num_attempts`",
    );
    rejects(&wrap("<Move result=\"{r}\"/>"), 3, "lacks its required port `count`");
    rejects(&wrap("<Move count=\"1\" result=\"0.5\"/>"), 3, "output port `result` must name a blackboard entry");
    rejects(&wrap("<Move count=\"1\" result=\"{}\"/>"), 3, "empty blackboard key");
    rejects(&wrap("<Near what=\"x\" _skipIf=\"a\"/>"), 3, "scripting attributes are not supported");
}

#[test]
fn one_entry_has_one_type() {
    rejects(
        &wrap("<Sequence>\n<Move count=\"{n}\" result=\"{r}\"/>\n<Move count=\"{r}\" result=\"{x}\"/>\n</Sequence>"),
        5,
        "entry `r` is a int here but a double on line 4",
    );
    // Strings convert to anything.
    load(&wrap("<Sequence><Move count=\"1\" result=\"{r}\"/><Near what=\"{r}\"/></Sequence>")).unwrap();
}

#[test]
fn structure_is_checked() {
    rejects(&wrap("<Inverter/>"), 3, "decorator `Inverter` needs exactly one child, has 0");
    rejects(&wrap("<Inverter><Near what=\"a\"/><Near what=\"b\"/></Inverter>"), 3, "has 2");
    rejects(&wrap("<Sequence/>"), 3, "control `Sequence` needs at least one child");
    rejects(&wrap("<Near what=\"a\"><Near what=\"b\"/></Near>"), 3, "is a leaf and cannot have children");
    rejects("<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"M\"/></root>", 2, "exactly one child");
    rejects(
        "<root BTCPP_format=\"4\"><BehaviorTree ID=\"A\"><Near what=\"a\"/></BehaviorTree>\n<BehaviorTree ID=\"B\"><Near what=\"a\"/></BehaviorTree></root>",
        1,
        "several trees and no main_tree_to_execute",
    );
    rejects("<root BTCPP_format=\"4\" main_tree_to_execute=\"X\"><BehaviorTree ID=\"A\"><Near what=\"a\"/></BehaviorTree></root>", 1, "names `X`");
}

#[test]
fn subtrees_must_exist_and_not_recurse() {
    rejects(&wrap("<Sequence>\n<SubTree ID=\"Nope\"/></Sequence>"), 4, "SubTree names `Nope`");
    let looped = "<root BTCPP_format=\"4\" main_tree_to_execute=\"A\">\n<BehaviorTree ID=\"A\"><SubTree ID=\"B\"/></BehaviorTree>\n<BehaviorTree ID=\"B\">\n<SubTree ID=\"A\"/></BehaviorTree></root>";
    rejects(looped, 4, "SubTree `A` includes itself (A > B)");
}

#[test]
fn the_nodes_model_must_agree_with_the_registry() {
    let model = nodes_model_xml(&registry());
    let good =
        format!("<root BTCPP_format=\"4\">\n<BehaviorTree ID=\"M\"><Near what=\"a\"/></BehaviorTree>\n{model}</root>");
    load(&good).unwrap();
    assert!(
        model.contains(r#"<input_port name="distance" type="double" default="0.05">metres</input_port>"#),
        "{model}"
    );
    assert!(!model.contains("Sleep"), "built-ins are left out");

    let wrong_type = good.replace(r#"name="count" type="int""#, r#"name="count" type="double""#);
    rejects(&wrong_type, 6, "`Move` port `count` has type int, not double");
    let wrong_kind =
        good.replace(r#"<Condition ID="Near">"#, r#"<Action ID="Near">"#).replace("</Condition>", "</Action>");
    rejects(&wrong_kind, 9, "declares `Near` as Action, it is registered as Condition");
    let missing = good.replace(r#"<input_port name="what" type="std::string">a name</input_port>"#, "");
    rejects(&missing, 9, "`Near` lacks its port `what`");
    let unknown = good.replace("<TreeNodesModel>", "<TreeNodesModel>\n<Action ID=\"Fly\"/>");
    rejects(&unknown, 4, "declares `Fly`, which is not registered");
}

#[test]
fn hostile_sizes_are_refused_before_they_exhaust_the_stack_or_memory() {
    // Thousands of levels deep: refused at the level past the limit, not a stack overflow.
    let depth = 5_000;
    let deep = wrap(&format!("{}<Move count=\"1\"/>{}", "<Sequence>\n".repeat(depth), "</Sequence>".repeat(depth)));
    rejects(&deep, 3 + garmentflow_behaviors::MAX_DEPTH, "nested more than");
    // Subtrees that include the next ten times each: 10^6 leaves if expanded.
    let mut xml = String::from("<root BTCPP_format=\"4\" main_tree_to_execute=\"T0\">\n");
    for level in 0..6 {
        let calls = format!("<SubTree ID=\"T{}\"/>", level + 1).repeat(10);
        xml.push_str(&format!("<BehaviorTree ID=\"T{level}\"><Sequence>{calls}</Sequence></BehaviorTree>\n"));
    }
    xml.push_str("<BehaviorTree ID=\"T6\"><Near what=\"x\"/></BehaviorTree>\n</root>");
    let err = load(&xml).map(|_| ()).unwrap_err();
    assert!(err.contains("more than 20000 nodes"), "{err}");
    // A file too large to be a tree is refused by its size.
    let dir = std::env::temp_dir().join(format!("garmentflow-bt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.xml");
    std::fs::write(&big, vec![b' '; (garmentflow_behaviors::MAX_FILE_BYTES + 1) as usize]).unwrap();
    let err = Tree::load(&big, &registry()).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("more than") && err.contains("big.xml"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
