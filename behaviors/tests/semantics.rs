//! Control and decorator semantics on scripted leaves: each leaf answers from a per-name script
//! and logs its ticks and halts, so the tests see exactly what the tree did.

use std::collections::{HashMap, VecDeque};
use std::path::Path;
use std::time::Duration;

use garmentflow_behaviors::{Ctx, Leaf, LeafKind, PortSpec, Registry, Status, Tree};

#[derive(Default)]
struct World {
    scripts: HashMap<String, VecDeque<Status>>,
    log: Vec<String>,
}

impl World {
    fn script(&mut self, name: &str, statuses: &[Status]) {
        self.scripts.insert(name.into(), statuses.iter().copied().collect());
    }
    fn take_log(&mut self) -> Vec<String> {
        std::mem::take(&mut self.log)
    }
}

/// Answers the next status scripted for its name (Success when the script is empty).
struct Step;
impl Leaf<World> for Step {
    fn tick(&mut self, ctx: &mut Ctx<'_, World>) -> Status {
        let name = ctx.name().to_string();
        ctx.world.log.push(format!("tick {name}"));
        match ctx.world.scripts.get_mut(&name).and_then(VecDeque::pop_front).unwrap_or(Status::Success) {
            Status::Failure => ctx.fail(format!("{name} scripted to fail")),
            s => s,
        }
    }
    fn halt(&mut self, ctx: &mut Ctx<'_, World>) {
        let name = ctx.name().to_string();
        ctx.world.log.push(format!("halt {name}"));
    }
}

/// Copies `input` (a double) to `output`, doubled.
struct Double;
impl Leaf<World> for Double {
    fn tick(&mut self, ctx: &mut Ctx<'_, World>) -> Status {
        match ctx.input::<f64>("input") {
            Ok(x) => {
                ctx.world.log.push(format!("{} read {x}", ctx.name()));
                ctx.output("output", 2.0 * x).map_or_else(|e| ctx.fail(e), |_| Status::Success)
            }
            Err(e) => ctx.fail(e),
        }
    }
}

fn registry() -> Registry<World> {
    let mut r = Registry::new();
    r.register("Step", LeafKind::Action, vec![], || Step);
    r.register("Check", LeafKind::Condition, vec![], || Step);
    let ports =
        vec![PortSpec::input::<f64>("input", "a number"), PortSpec::output::<f64>("output", "twice the number")];
    r.register("Double", LeafKind::Action, ports, || Double);
    r
}

fn tree(body: &str) -> Tree<World> {
    let xml = format!(
        r#"<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main">{body}</BehaviorTree></root>"#
    );
    Tree::from_xml(&xml, Path::new("test.xml"), &registry()).unwrap_or_else(|e| panic!("{e}"))
}

fn ms(t: u64) -> Duration {
    Duration::from_millis(t)
}

use Status::{Failure, Running, Success};

#[test]
fn sequence_resumes_at_the_running_child_and_restarts_after_a_failure() {
    let mut t = tree(r#"<Sequence><Step name="a"/><Step name="b"/><Step name="c"/></Sequence>"#);
    let mut w = World::default();
    w.script("b", &[Running, Success]);
    w.script("c", &[Failure]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(w.take_log(), ["tick a", "tick b"]);
    assert_eq!(t.tick(&mut w, ms(1)), Failure);
    assert_eq!(w.take_log(), ["tick b", "tick c"], "a is not ticked again while b runs");
    assert_eq!(t.snapshot().last_failure.unwrap().node, "c");
    assert_eq!(t.tick(&mut w, ms(2)), Success);
    assert_eq!(w.take_log(), ["tick a", "tick b", "tick c"], "after a failure it starts over");
}

#[test]
fn reactive_sequence_rechecks_its_condition_and_halts_the_running_action() {
    let mut t = tree(r#"<ReactiveSequence><Check name="ok"/><Step name="act"/></ReactiveSequence>"#);
    let mut w = World::default();
    w.script("ok", &[Success, Success, Failure]);
    w.script("act", &[Running, Running]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(t.tick(&mut w, ms(1)), Running);
    assert_eq!(w.take_log(), ["tick ok", "tick act", "tick ok", "tick act"]);
    assert_eq!(t.tick(&mut w, ms(2)), Failure);
    assert_eq!(w.take_log(), ["tick ok", "halt act"]);
}

#[test]
fn fallback_stops_at_the_first_success_and_fails_when_all_fail() {
    let mut t = tree(r#"<Fallback><Step name="a"/><Step name="b"/><Step name="c"/></Fallback>"#);
    let mut w = World::default();
    w.script("a", &[Failure, Failure]);
    w.script("b", &[Running, Failure]);
    w.script("c", &[Failure]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(t.tick(&mut w, ms(1)), Failure);
    assert_eq!(w.take_log(), ["tick a", "tick b", "tick b", "tick c"]);
    assert_eq!(t.tick(&mut w, ms(2)), Success, "a fails once more, b succeeds");
    assert_eq!(t.tick(&mut w, ms(3)), Success);
    assert_eq!(w.take_log(), ["tick a", "tick b", "tick a"]);
}

#[test]
fn reactive_fallback_lets_a_higher_priority_child_preempt() {
    let mut t = tree(r#"<ReactiveFallback><Check name="done"/><Step name="work"/></ReactiveFallback>"#);
    let mut w = World::default();
    w.script("done", &[Failure, Failure, Success]);
    w.script("work", &[Running, Running]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(t.tick(&mut w, ms(1)), Running);
    w.take_log();
    assert_eq!(t.tick(&mut w, ms(2)), Success);
    assert_eq!(w.take_log(), ["tick done", "halt work"]);
}

#[test]
fn parallel_counts_successes_and_failures_and_halts_the_rest() {
    let mut t = tree(
        r#"<Parallel success_count="2" failure_count="2"><Step name="a"/><Step name="b"/><Step name="c"/></Parallel>"#,
    );
    let mut w = World::default();
    w.script("a", &[Success]);
    w.script("b", &[Running, Running]);
    w.script("c", &[Running, Success]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(w.take_log(), ["tick a", "tick b", "tick c"]);
    assert_eq!(t.tick(&mut w, ms(1)), Success);
    assert_eq!(w.take_log(), ["tick b", "tick c", "halt b"], "a finished and is not ticked again");

    let mut t = tree(r#"<Parallel><Step name="a"/><Step name="b"/></Parallel>"#);
    w.script("a", &[Running]);
    w.script("b", &[Failure]);
    assert_eq!(t.tick(&mut w, ms(0)), Failure, "default: all must succeed, one failure fails");
    assert_eq!(w.take_log(), ["tick a", "tick b", "halt a"]);
}

#[test]
fn retry_until_successful_retries_in_the_same_tick_and_reports_the_attempt() {
    let mut t =
        tree(r#"<RetryUntilSuccessful name="retry" num_attempts="3"><Step name="try"/></RetryUntilSuccessful>"#);
    let mut w = World::default();
    w.script("try", &[Failure, Running, Failure, Success]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(w.take_log(), ["tick try", "tick try"]);
    assert_eq!(t.snapshot().attempts[0].attempt, 2);
    assert_eq!(t.snapshot().running, ["try"]);
    assert_eq!(t.tick(&mut w, ms(1)), Success);
    assert_eq!(w.take_log(), ["tick try", "tick try"]);

    w.script("try", &[Failure, Failure, Failure, Success]);
    assert_eq!(t.tick(&mut w, ms(2)), Failure, "three attempts, all failed");
    assert_eq!(w.take_log().len(), 3);
    assert_eq!(t.tick(&mut w, ms(3)), Success, "the count starts over");
}

#[test]
fn retry_forever_yields_between_synchronous_failures() {
    let mut t = tree(r#"<RetryUntilSuccessful num_attempts="-1"><Step name="try"/></RetryUntilSuccessful>"#);
    let mut w = World::default();
    w.script("try", &[Failure; 5]);
    for k in 0..5 {
        assert_eq!(t.tick(&mut w, ms(k)), Running);
    }
    assert_eq!(t.tick(&mut w, ms(5)), Success);
    assert_eq!(w.take_log().len(), 6);
}

#[test]
fn repeat_runs_its_child_num_cycles_times_and_stops_on_failure() {
    let mut t = tree(r#"<Repeat num_cycles="3"><Step name="s"/></Repeat>"#);
    let mut w = World::default();
    assert_eq!(t.tick(&mut w, ms(0)), Success);
    assert_eq!(w.take_log().len(), 3);
    w.script("s", &[Success, Failure]);
    assert_eq!(t.tick(&mut w, ms(1)), Failure);
    assert_eq!(w.take_log().len(), 2);
}

#[test]
fn timeout_halts_a_child_that_runs_too_long() {
    let mut t = tree(r#"<Timeout msec="100"><Step name="slow"/></Timeout>"#);
    let mut w = World::default();
    w.script("slow", &[Running; 10]);
    assert_eq!(t.tick(&mut w, ms(1000)), Running);
    assert_eq!(t.tick(&mut w, ms(1099)), Running);
    assert_eq!(t.tick(&mut w, ms(1100)), Failure);
    assert_eq!(w.take_log(), ["tick slow", "tick slow", "halt slow"]);
    let failure = t.snapshot().last_failure.unwrap();
    assert_eq!((failure.node.as_str(), failure.reason.as_str()), ("Timeout", "timed out after 100 ms"));
    assert_eq!(t.tick(&mut w, ms(2000)), Running, "a new run gets a new timer");
    assert_eq!(t.tick(&mut w, ms(2050)), Running);
}

#[test]
fn inverter_and_forcing_decorators_map_results_but_not_running() {
    let mut w = World::default();
    for (decorator, child, expected) in [
        ("Inverter", Success, Failure),
        ("Inverter", Failure, Success),
        ("ForceSuccess", Failure, Success),
        ("ForceFailure", Success, Failure),
        ("Inverter", Running, Running),
        ("ForceSuccess", Running, Running),
    ] {
        let mut t = tree(&format!("<{decorator}><Step name=\"s\"/></{decorator}>"));
        w.script("s", &[child]);
        assert_eq!(t.tick(&mut w, ms(0)), expected, "{decorator} over {child:?}");
    }
}

#[test]
fn halting_the_tree_halts_the_running_leaf_once() {
    let mut t = tree(r#"<Sequence><Step name="a"/><Timeout msec="10"><Step name="b"/></Timeout></Sequence>"#);
    let mut w = World::default();
    w.script("b", &[Running]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert!(t.is_running());
    t.halt(&mut w, ms(1));
    t.halt(&mut w, ms(2));
    assert_eq!(w.take_log(), ["tick a", "tick b", "halt b"]);
    assert!(!t.is_running());
    assert!(t.snapshot().running.is_empty());
}

#[test]
fn sleep_waits_on_the_tick_clock() {
    let mut t = tree(r#"<Sequence><Sleep msec="50"/><Step name="after"/></Sequence>"#);
    let mut w = World::default();
    assert_eq!(t.tick(&mut w, ms(10)), Running);
    assert_eq!(t.tick(&mut w, ms(59)), Running);
    assert_eq!(t.tick(&mut w, ms(60)), Success);
    assert_eq!(w.take_log(), ["tick after"]);
}

#[test]
fn ports_carry_typed_values_through_the_blackboard_and_subtrees() {
    let xml = r#"<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main">
        <Sequence>
          <Double name="first" input="{x}" output="{y}"/>
          <SubTree ID="Twice" a="{y}" b="{z}"/>
          <SubTree ID="Auto" _autoremap="true" k="1.5"/>
        </Sequence>
      </BehaviorTree>
      <BehaviorTree ID="Twice"><Double name="inner" input="{a}" output="{b}"/></BehaviorTree>
      <BehaviorTree ID="Auto"><Sequence><Double name="lit" input="{k}" output="{w}"/><Double name="up" input="{z}" output="{z}"/></Sequence></BehaviorTree>
    </root>"#;
    let mut t = Tree::from_xml(xml, Path::new("ports.xml"), &registry()).unwrap();
    let mut w = World::default();
    assert_eq!(t.tick(&mut w, ms(0)), Failure, "x is unset");
    assert_eq!(t.snapshot().last_failure.unwrap().reason, "port `input`: blackboard entry `x` is not set");
    t.blackboard().set("x", 1.25);
    assert_eq!(t.tick(&mut w, ms(1)), Success);
    assert_eq!(w.take_log(), ["first read 1.25", "inner read 2.5", "lit read 1.5", "up read 5"]);
    assert_eq!(t.blackboard().get::<f64>("z"), Ok(Some(10.0)), "autoremapped write reaches the parent");
    assert_eq!(t.blackboard().get::<f64>("w"), Ok(Some(3.0)));
    assert_eq!(t.blackboard().get::<f64>("a"), Ok(None), "remapped keys stay in the subtree");
    t.blackboard().set("x", "text".to_string());
    assert_eq!(t.tick(&mut w, ms(2)), Failure);
    assert!(t.snapshot().last_failure.unwrap().reason.contains("`text` is not a valid double"));
}

#[test]
fn explicit_and_compact_forms_build_the_same_tree() {
    let compact = tree(r#"<Sequence><Step name="a"/><Check name="b"/></Sequence>"#);
    let explicit =
        tree(r#"<Control ID="Sequence"><Action ID="Step" name="a"/><Condition ID="Check" name="b"/></Control>"#);
    assert_eq!(compact.node_ids(), explicit.node_ids());
}

#[test]
fn decorator_ports_may_come_from_the_blackboard() {
    let mut t = tree(r#"<RetryUntilSuccessful num_attempts="{attempts}"><Step name="s"/></RetryUntilSuccessful>"#);
    let mut w = World::default();
    t.blackboard().set("attempts", 2_i64);
    w.script("s", &[Failure, Failure, Success]);
    assert_eq!(t.tick(&mut w, ms(0)), Failure);
}

#[test]
fn set_blackboard_writes_the_entry_its_output_key_names() {
    // BT.CPP's form: `output_key` holds the entry's name; a later `{key}` reads the value, in
    // the subtree too when it is autoremapped.
    let xml = r#"<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main">
        <Sequence>
          <SetBlackboard value="2.5" output_key="x"/>
          <Double name="first" input="{x}" output="{y}"/>
          <SubTree ID="Inner" _autoremap="true"/>
          <Double name="last" input="{x}" output="{z}"/>
        </Sequence>
      </BehaviorTree>
      <BehaviorTree ID="Inner"><SetBlackboard value="4" output_key="x"/></BehaviorTree>
    </root>"#;
    let mut t = Tree::from_xml(xml, Path::new("set.xml"), &registry()).unwrap();
    let mut w = World::default();
    assert_eq!(t.tick(&mut w, ms(0)), Success);
    assert_eq!(w.take_log(), ["first read 2.5", "last read 4"]);
    assert_eq!(t.blackboard().get::<f64>("y"), Ok(Some(5.0)));
}

#[test]
fn restarting_the_running_leaves_keeps_every_control_in_its_place() {
    let mut t = tree(
        r#"<RetryUntilSuccessful name="retry" num_attempts="3"><Sequence><Step name="a"/><Step name="b"/><Step name="c"/></Sequence></RetryUntilSuccessful>"#,
    );
    let mut w = World::default();
    w.script("a", &[Failure]);
    w.script("b", &[Running, Running, Success]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(t.snapshot().attempts[0].attempt, 2);
    assert_eq!(w.take_log(), ["tick a", "tick a", "tick b"]);
    t.restart_running_leaves(&mut w, ms(1));
    assert_eq!(w.take_log(), ["halt b"], "only the running leaf is halted");
    assert!(t.snapshot().running.is_empty());
    assert_eq!(t.tick(&mut w, ms(2)), Running);
    assert_eq!(w.take_log(), ["tick b"], "b starts again; a, done, is not run again");
    assert_eq!(t.snapshot().attempts[0].attempt, 2, "the retry keeps its attempt");
    assert_eq!(t.tick(&mut w, ms(3)), Success);
    assert_eq!(w.take_log(), ["tick b", "tick c"]);
}

#[test]
fn an_interrupt_fails_the_running_leaf_once_and_the_retry_starts_its_next_attempt() {
    let mut t = tree(
        r#"<RetryUntilSuccessful name="retry" num_attempts="3"><Sequence><Step name="a"/><Step name="b"/></Sequence></RetryUntilSuccessful>"#,
    );
    let mut w = World::default();
    w.script("b", &[Running, Running]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    w.take_log();
    t.interrupt("retry asked for by the operator");
    assert_eq!(t.tick(&mut w, ms(1)), Running);
    assert_eq!(
        w.take_log(),
        ["halt b", "tick a", "tick b"],
        "b is halted and fails; attempt 2 starts in the same tick and runs normally"
    );
    assert_eq!(t.snapshot().attempts[0].attempt, 2);
    let failure = t.snapshot().last_failure.unwrap();
    assert_eq!((failure.node.as_str(), failure.reason.as_str()), ("b", "retry asked for by the operator"));
    assert_eq!(t.tick(&mut w, ms(2)), Success, "the interrupt is spent: b runs to its end");
}

#[test]
fn a_timeout_of_zero_is_no_timeout_as_in_bt_cpp() {
    let mut t = tree(r#"<Timeout msec="0"><Step name="slow"/></Timeout>"#);
    let mut w = World::default();
    w.script("slow", &[Running, Running, Success]);
    assert_eq!(t.tick(&mut w, ms(0)), Running);
    assert_eq!(t.tick(&mut w, ms(3_600_000)), Running, "an hour on, still running");
    assert_eq!(t.tick(&mut w, ms(7_200_000)), Success);
}

#[test]
fn a_control_port_that_cannot_be_read_is_an_error_that_stops_the_tree_not_a_failure_to_retry() {
    let mut t = tree(
        r#"<RetryUntilSuccessful num_attempts="5"><Sequence><Step name="a"/><Timeout msec="{nope}"><Step name="b"/></Timeout></Sequence></RetryUntilSuccessful>"#,
    );
    let mut w = World::default();
    assert_eq!(t.tick(&mut w, ms(0)), Failure);
    assert_eq!(w.take_log(), ["tick a"], "the retry does not run its child again after the error");
    let fault = t.fault().expect("an error at tick");
    assert_eq!(fault.node, "Timeout");
    assert!(fault.reason.contains("`nope` is not set"), "{}", fault.reason);
    assert!(!t.is_running() && t.snapshot().running.is_empty(), "the tree is halted");
    assert_eq!(t.tick(&mut w, ms(1)), Failure, "and stays stopped");
    assert!(w.take_log().is_empty());
}
