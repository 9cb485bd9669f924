//! RGB-D sequences of garments being handled, for the labelling and training pipeline (the
//! simulated counterpart of the paper's video of garments with painted collars).
//!
//! Each garment is dropped, then picked up again and again by an invisible hand at a random
//! vertex, lifted, carried across the table and let go, while the camera records at a fixed rate
//! of simulated time. Every frame is physics, not a pose drawn at random.

use crate::cell::{SimCell, SimError};
use crate::garment::GarmentSpec;
use crate::render::{render, Frame};
use crate::scenario::{Kind, Scenario};
use crate::world::CellLayout;
use garmentflow_types::rng::Rng;

/// How a garment is recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordPlan {
    /// Frames to record.
    pub frames: usize,
    /// Frames per simulated second.
    pub fps: f64,
    /// Seed of the drop and of the hand's choices.
    pub seed: u64,
}

/// Records `plan.frames` frames of `garment` being handled; `sink` receives each frame with its
/// index and may stop the recording with an error.
pub fn record_garment<E: From<SimError>>(
    layout: &CellLayout,
    garment: &GarmentSpec,
    plan: RecordPlan,
    mut sink: impl FnMut(usize, &Frame) -> Result<(), E>,
) -> Result<(), E> {
    if !(plan.fps.is_finite() && plan.fps > 0.0) {
        return Err(SimError::Command(format!("fps must be positive, not {}", plan.fps)).into());
    }
    let scenario = Scenario { kind: Kind::Crumpled(1), seed: plan.seed, garments: vec![garment.clone()] };
    let mut cell = scenario.build(layout)?;
    let mut rng = Rng::new(plan.seed ^ 0x4A4D);
    let mut noise = Rng::new(plan.seed ^ 0xD435);
    let period = 1.0 / plan.fps;
    let mut next = cell.time();
    let mut written = 0;
    let mut tick = |cell: &mut SimCell, written: &mut usize, next: &mut f64| -> Result<bool, E> {
        cell.step();
        if cell.time() >= *next && *written < plan.frames {
            sink(*written, &render(cell, &mut noise))?;
            *written += 1;
            *next += period;
        }
        Ok(*written >= plan.frames)
    };
    let dt = layout.timestep;
    while written < plan.frames {
        // Pick a vertex, lift it, carry it to a random spot, let go, let it settle.
        let n = cell.garments()[0].placed.start.len();
        let v = rng.below(n);
        let from = cell.vertices(0)[v];
        let lift = rng.range(0.15, 0.45) + layout.table.z;
        let to = [rng.range(0.35, 0.7), rng.range(-0.25, 0.2), lift];
        let phases: [([f64; 3], [f64; 3], f64); 2] =
            [(from, [from[0], from[1], lift], 1.0), ([from[0], from[1], lift], to, 1.2)];
        for (a, b, seconds) in phases {
            let steps = (seconds / dt).round() as usize;
            for k in 1..=steps {
                let s = k as f64 / steps as f64;
                cell.hold(0, v, std::array::from_fn(|i| a[i] + (b[i] - a[i]) * s));
                if tick(&mut cell, &mut written, &mut next)? {
                    return Ok(());
                }
            }
        }
        cell.release_hand();
        for _ in 0..(1.0 / dt).round() as usize {
            if tick(&mut cell, &mut written, &mut next)? {
                return Ok(());
            }
        }
    }
    Ok(())
}
