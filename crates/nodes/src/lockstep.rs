//! Lockstep: a dataflow file's nodes run in one process, on one simulated clock.
//!
//! dora runs every node as its own process and delivers each message when it arrives, so a run
//! of the simulated cell depends on the machine's timing (which frame the executive sees when a
//! motion ends, which message a full queue drops). Lockstep runs the very same stages — the
//! [`Stage`] each node wraps, built from the node's own `args` and `env` — in one thread: timers
//! fire on a simulated clock, and every message a node sends is delivered, in order, to every
//! input wired to it before the clock moves on. Nothing is dropped, so queue sizes and policies
//! do not apply, and two runs of the same dataflow are identical message for message. The
//! benchmark harness (`garmentflow eval hanging`) and the determinism tests use it.
//!
//! Each tick carries the simulated time as [`CLOCK_NS`] in its metadata: nodes that keep time
//! (the executive's timeouts and sleeps) read it instead of the wall clock. A timer of period p
//! first fires at p (not at 0). A stage that panics ends the run: there is no `restart_policy`
//! here, and a message loop that never settles within one instant is an error, not a hang.

use std::collections::{HashMap, VecDeque};
use std::time::Duration;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};

use crate::dataflow::{Dataflow, NodeSpec, Source};
use crate::runtime::{Outbox, Payload, RegionFollower, Stage, CLOCK_NS};

/// Deliveries allowed within one instant before the run is refused as a loop (a node answering
/// its own output, directly or round a cycle): the sim dataflow needs a few dozen.
const MAX_DELIVERIES_PER_INSTANT: usize = 100_000;

/// A message one node sent, as the runner hands it to its watcher.
pub struct Sent<'a> {
    /// The simulated time it was sent at.
    pub time: Duration,
    /// The sending node's id.
    pub node: &'a str,
    /// The output.
    pub output: &'a str,
    /// Its metadata.
    pub metadata: &'a MetadataParameters,
    /// Its data.
    pub data: &'a DoraArray,
}

struct Delivery {
    to: usize,
    input: String,
    metadata: MetadataParameters,
    data: DoraArray,
}

/// A dataflow's stages, run in lockstep on a simulated clock.
pub struct Lockstep {
    ids: Vec<String>,
    /// `None`: a node left out of the run (its outputs never come).
    stages: Vec<Option<Box<dyn Stage>>>,
    /// (sender, output) → the (receiver, input) pairs wired to it, in file order.
    routes: HashMap<(usize, String), Vec<(usize, String)>>,
    /// Every timer input: (period, receiver, input), in file order.
    timers: Vec<(u64, usize, String)>,
    now_ms: u64,
    queue: VecDeque<Delivery>,
    /// Per stage, the region profile its frames name (as [`crate::runtime::run_stage`] keeps it).
    regions: Vec<RegionFollower>,
}

impl Lockstep {
    /// Builds every node with `build` (`Ok(None)` leaves the node out); an error names the node.
    pub fn new(
        flow: &Dataflow,
        mut build: impl FnMut(&NodeSpec) -> eyre::Result<Option<Box<dyn Stage>>>,
    ) -> eyre::Result<Self> {
        let ids: Vec<String> = flow.nodes.iter().map(|n| n.id.clone()).collect();
        let timed = flow.nodes.iter().any(|n| n.inputs.iter().any(|(_, s)| matches!(s, Source::Timer { .. })));
        if !timed {
            eyre::bail!("{}: no node takes a timer, so nothing would ever run", flow.file.display());
        }
        let mut stages = Vec::new();
        for n in &flow.nodes {
            stages.push(build(n).map_err(|e| eyre::eyre!("{}: node `{}`: {e:#}", flow.file.display(), n.id))?);
        }
        let mut routes: HashMap<(usize, String), Vec<(usize, String)>> = HashMap::new();
        let mut timers = Vec::new();
        for (to, n) in flow.nodes.iter().enumerate() {
            for (input, source) in &n.inputs {
                match source {
                    Source::Timer { period_ms } => timers.push((*period_ms, to, input.clone())),
                    Source::Output { node, output } => {
                        let from = ids.iter().position(|id| id == node).expect("checked when the file was read");
                        routes.entry((from, output.clone())).or_default().push((to, input.clone()));
                    }
                }
            }
        }
        let regions = ids.iter().map(|_| RegionFollower::default()).collect();
        Ok(Self { ids, stages, routes, timers, now_ms: 0, queue: VecDeque::new(), regions })
    }

    /// Every node's id and stage (`None`: left out), in file order: to hand the stages what
    /// comes from outside the dataflow (the cell's orders) between steps.
    pub fn stages_mut(&mut self) -> impl Iterator<Item = (&str, Option<&mut (dyn Stage + 'static)>)> + '_ {
        self.ids.iter().map(String::as_str).zip(self.stages.iter_mut().map(|s| s.as_deref_mut()))
    }

    /// Forgets which region each stage follows: an operator's order has just set their
    /// profiles (see [`RegionFollower::forget`]).
    pub fn forget_regions(&mut self) {
        self.regions.iter_mut().for_each(RegionFollower::forget);
    }

    /// The simulated time.
    pub fn now(&self) -> Duration {
        Duration::from_millis(self.now_ms)
    }

    /// Moves the clock to the next instant a timer fires, fires every timer due then (in file
    /// order) and delivers everything that follows from them. `watch` sees every message sent.
    /// Fails when the messages of one instant never settle (a loop in the graph).
    pub fn step(&mut self, watch: &mut dyn FnMut(&Sent<'_>)) -> eyre::Result<()> {
        let next = self.timers.iter().map(|(p, ..)| (self.now_ms / p + 1) * p).min().expect("timers are not empty");
        self.now_ms = next;
        let due: Vec<(usize, String)> =
            self.timers.iter().filter(|(p, ..)| next % p == 0).map(|(_, to, input)| (*to, input.clone())).collect();
        for (to, input) in due {
            let mut metadata = MetadataParameters::new();
            metadata.insert(CLOCK_NS.into(), Parameter::Integer((next * 1_000_000) as i64));
            self.queue.push_back(Delivery { to, input, metadata, data: Payload::U8(Vec::new()).into_arrow() });
        }
        self.deliver_all(watch)
    }

    /// Stops every node (each one's `on_stop`, in file order) and delivers what they send.
    pub fn stop(&mut self, watch: &mut dyn FnMut(&Sent<'_>)) -> eyre::Result<()> {
        for from in 0..self.stages.len() {
            let mut out = Outbox::default();
            if let Some(stage) = self.stages[from].as_mut() {
                stage.on_stop(&mut out);
            }
            self.route(from, &mut out, watch);
            self.deliver_all(watch)?;
        }
        Ok(())
    }

    fn deliver_all(&mut self, watch: &mut dyn FnMut(&Sent<'_>)) -> eyre::Result<()> {
        let mut delivered = 0;
        while let Some(d) = self.queue.pop_front() {
            delivered += 1;
            if delivered > MAX_DELIVERIES_PER_INSTANT {
                eyre::bail!(
                    "at {:.3} s the messages never settle ({} deliveries, the last to `{}` input `{}`): a loop in the graph?",
                    self.now().as_secs_f64(),
                    MAX_DELIVERIES_PER_INSTANT,
                    self.ids[d.to],
                    d.input
                );
            }
            let mut out = Outbox::default();
            let Some(stage) = self.stages[d.to].as_mut() else { continue };
            let handled = self.regions[d.to]
                .follow(stage.as_mut(), &d.metadata)
                .and_then(|()| stage.on_input(&d.input, &d.metadata, &d.data, &mut out));
            if let Err(e) = handled {
                // As under dora: one bad message is reported and dropped, the node goes on.
                eprintln!("warning: {} input `{}`: {e:#}", self.ids[d.to], d.input);
            }
            self.route(d.to, &mut out, watch);
        }
        Ok(())
    }

    fn route(&mut self, from: usize, out: &mut Outbox, watch: &mut dyn FnMut(&Sent<'_>)) {
        for (output, metadata, payload) in out.drain() {
            let data = payload.into_arrow();
            watch(&Sent { time: self.now(), node: &self.ids[from], output: &output, metadata: &metadata, data: &data });
            if let Some(receivers) = self.routes.get(&(from, output)) {
                for (to, input) in receivers {
                    self.queue.push_back(Delivery {
                        to: *to,
                        input: input.clone(),
                        metadata: metadata.clone(),
                        data: data.clone(),
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;

    use super::*;
    use crate::runtime::clock_of;

    /// Logs every input with the clock it came at, and answers `ping` with `pong`.
    struct Probe {
        log: Rc<RefCell<Vec<String>>>,
        echo: bool,
    }

    impl Stage for Probe {
        fn on_input(&mut self, id: &str, m: &MetadataParameters, _: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
            let at = clock_of(m).map(|t| format!(" at {} ms", t.as_millis())).unwrap_or_default();
            self.log.borrow_mut().push(format!("{id}{at}"));
            if id == "tick" || self.echo {
                out.send("out", MetadataParameters::new(), Payload::U8(vec![1]));
            }
            Ok(())
        }
    }

    fn flow(name: &str, yaml: &str) -> Dataflow {
        let path = std::env::temp_dir().join(format!("gf-lockstep-{}-{name}.yml", std::process::id()));
        std::fs::write(&path, yaml).unwrap();
        let flow = Dataflow::from_yaml_file(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        flow
    }

    #[test]
    fn ticks_fire_in_file_order_and_their_messages_arrive_before_the_clock_moves() {
        let f = flow(
            "order",
            "nodes:\n  - id: a\n    path: x\n    inputs:\n      tick: dora/timer/millis/20\n    outputs: [out]\n  \
             - id: b\n    path: x\n    inputs:\n      tick: dora/timer/millis/50\n      from_a: a/out\n    outputs: [out]\n",
        );
        let log = Rc::new(RefCell::new(Vec::new()));
        let mut l =
            Lockstep::new(&f, |_| Ok(Some(Box::new(Probe { log: log.clone(), echo: false }) as Box<dyn Stage>)))
                .unwrap();
        let mut sent = 0;
        while l.now() < Duration::from_millis(100) {
            l.step(&mut |_| sent += 1).unwrap();
        }
        let expect = [
            "tick at 20 ms",
            "from_a",
            "tick at 40 ms",
            "from_a",
            "tick at 50 ms",
            "tick at 60 ms",
            "from_a",
            "tick at 80 ms",
            "from_a",
            "tick at 100 ms",
            "tick at 100 ms",
            "from_a",
        ];
        assert_eq!(*log.borrow(), expect);
        assert_eq!(sent, 7, "a's five outputs and b's two, each seen once");
    }

    #[test]
    fn a_message_loop_is_an_error_naming_where_it_runs_round() {
        let f = flow(
            "loop",
            "nodes:\n  - id: a\n    path: x\n    inputs:\n      tick: dora/timer/millis/10\n      again: a/out\n    outputs: [out]\n",
        );
        let log = Rc::new(RefCell::new(Vec::new()));
        let mut l = Lockstep::new(&f, |_| Ok(Some(Box::new(Probe { log: log.clone(), echo: true }) as Box<dyn Stage>)))
            .unwrap();
        let err = l.step(&mut |_| {}).unwrap_err().to_string();
        assert!(err.contains("never settle") && err.contains("`a` input `again`"), "{err}");
    }
}
