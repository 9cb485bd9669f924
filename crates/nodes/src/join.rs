//! Joining a node's inputs by frame: a stage that needs several inputs of the same frame (depth,
//! region and centre, say) collects them here until all have arrived.

use std::collections::VecDeque;

use dora_node_api::{DoraArray, MetadataParameters};

/// One received input, kept without copying its data.
pub struct Received {
    /// The message's metadata.
    pub metadata: MetadataParameters,
    /// The message's data (shared memory stays mapped while it is held).
    pub data: DoraArray,
}

/// Inputs of the most recent frames, by input name.
pub struct FrameJoin {
    inputs: Vec<&'static str>,
    frames: VecDeque<(String, Vec<Option<Received>>)>,
    capacity: usize,
}

impl FrameJoin {
    /// Joins `inputs`, holding at most `capacity` incomplete frames (older ones are dropped:
    /// a frame whose inputs never all arrive must not hold memory forever).
    pub fn new(inputs: &[&'static str], capacity: usize) -> Self {
        Self { inputs: inputs.to_vec(), frames: VecDeque::new(), capacity: capacity.max(1) }
    }

    /// Adds input `id` of frame `frame`; returns the frame's inputs, in the order given to
    /// [`FrameJoin::new`], once all have arrived. Unknown inputs are ignored.
    pub fn add(&mut self, id: &str, frame: String, received: Received) -> Option<Vec<Received>> {
        let slot = self.inputs.iter().position(|&i| i == id)?;
        let at = match self.frames.iter().position(|(f, _)| *f == frame) {
            Some(at) => at,
            None => {
                if self.frames.len() == self.capacity {
                    self.frames.pop_front();
                }
                self.frames.push_back((frame, (0..self.inputs.len()).map(|_| None).collect()));
                self.frames.len() - 1
            }
        };
        self.frames[at].1[slot] = Some(received);
        if self.frames[at].1.iter().all(Option::is_some) {
            let (_, parts) = self.frames.remove(at).expect("index is valid");
            return Some(parts.into_iter().map(|p| p.expect("all present")).collect());
        }
        None
    }
}
