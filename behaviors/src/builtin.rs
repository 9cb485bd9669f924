//! The nodes every tree has: BT.CPP's controls and decorators (their ports and arity) and a few
//! leaves.

use std::time::Duration;

use crate::ports::PortSpec;
use crate::registry::{Ctx, Leaf, LeafKind, Registry};
use crate::tree::Status;

/// A built-in control or decorator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Control {
    Sequence,
    ReactiveSequence,
    Fallback,
    ReactiveFallback,
    Parallel,
    Retry,
    Repeat,
    Timeout,
    Inverter,
    ForceSuccess,
    ForceFailure,
}

impl Control {
    /// The control or decorator of this XML ID.
    pub fn from_id(id: &str) -> Option<Self> {
        Some(match id {
            "Sequence" => Control::Sequence,
            "ReactiveSequence" => Control::ReactiveSequence,
            "Fallback" => Control::Fallback,
            "ReactiveFallback" => Control::ReactiveFallback,
            "Parallel" => Control::Parallel,
            "RetryUntilSuccessful" => Control::Retry,
            "Repeat" => Control::Repeat,
            "Timeout" => Control::Timeout,
            "Inverter" => Control::Inverter,
            "ForceSuccess" => Control::ForceSuccess,
            "ForceFailure" => Control::ForceFailure,
            _ => return None,
        })
    }

    /// Decorators take exactly one child; controls at least one.
    pub fn is_decorator(self) -> bool {
        !matches!(
            self,
            Control::Sequence
                | Control::ReactiveSequence
                | Control::Fallback
                | Control::ReactiveFallback
                | Control::Parallel
        )
    }

    /// The ports, as BT.CPP declares them.
    pub fn ports(self) -> Vec<PortSpec> {
        match self {
            Control::Parallel => vec![
                PortSpec::input::<i64>("success_count", "successes needed; -1 = all children").with_default("-1"),
                PortSpec::input::<i64>("failure_count", "failures that fail the node; -1 = all").with_default("1"),
            ],
            Control::Retry => {
                vec![PortSpec::input::<i64>("num_attempts", "attempts before failing; -1 = forever")]
            }
            Control::Repeat => vec![PortSpec::input::<i64>("num_cycles", "successes to repeat; -1 = forever")],
            Control::Timeout => vec![PortSpec::input::<u64>("msec", "time the child may run, milliseconds")],
            _ => Vec::new(),
        }
    }
}

/// Succeeds at once.
struct AlwaysSuccess;
impl<W> Leaf<W> for AlwaysSuccess {
    fn tick(&mut self, _: &mut Ctx<'_, W>) -> Status {
        Status::Success
    }
}

/// Fails at once.
struct AlwaysFailure;
impl<W> Leaf<W> for AlwaysFailure {
    fn tick(&mut self, ctx: &mut Ctx<'_, W>) -> Status {
        ctx.fail("AlwaysFailure")
    }
}

/// Runs for `msec`, then succeeds.
struct Sleep {
    until: Duration,
}
impl<W> Leaf<W> for Sleep {
    fn tick(&mut self, ctx: &mut Ctx<'_, W>) -> Status {
        if ctx.is_starting() {
            match ctx.input::<u64>("msec") {
                Ok(ms) => self.until = ctx.now + Duration::from_millis(ms),
                Err(e) => return ctx.fail(e),
            }
        }
        if ctx.now >= self.until {
            Status::Success
        } else {
            Status::Running
        }
    }
}

/// Writes the text `value` to the entry named `output_key`, as BT.CPP does: the port holds the
/// entry's name (`output_key="answer"`), not a `{key}` reference.
struct SetBlackboard;
impl<W> Leaf<W> for SetBlackboard {
    fn tick(&mut self, ctx: &mut Ctx<'_, W>) -> Status {
        match ctx.input::<String>("value").and_then(|v| Ok((v, ctx.input::<String>("output_key")?))) {
            Ok((value, key)) if !key.is_empty() => {
                ctx.write_entry_text(&key, &value);
                Status::Success
            }
            Ok(_) => ctx.fail("SetBlackboard: output_key names no entry"),
            Err(e) => ctx.fail(e),
        }
    }
}

/// The IDs of the built-in leaves (left out of a generated TreeNodesModel: Groot2 knows them).
pub(crate) const LEAVES: [&str; 4] = ["AlwaysSuccess", "AlwaysFailure", "Sleep", "SetBlackboard"];

pub(crate) fn register_leaves<W: 'static>(r: &mut Registry<W>) {
    r.register("AlwaysSuccess", LeafKind::Action, Vec::new(), || AlwaysSuccess);
    r.register("AlwaysFailure", LeafKind::Action, Vec::new(), || AlwaysFailure);
    let msec = PortSpec::input::<u64>("msec", "how long, milliseconds");
    r.register("Sleep", LeafKind::Action, vec![msec], || Sleep { until: Duration::ZERO });
    let ports = vec![
        PortSpec::input::<String>("value", "text to write"),
        PortSpec::input::<String>("output_key", "the name of the entry to write it to"),
    ];
    r.register("SetBlackboard", LeafKind::Action, ports, || SetBlackboard);
}
