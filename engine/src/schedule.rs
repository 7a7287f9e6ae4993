//! The frame, in one place: the system sets and their order.
//!
//! motion -> transform propagation -> acceleration-structure update ->
//! light-sample selection -> trace.
//!
//! Light-sample selection is Wyman, Hansen and Shirley 2004, sec. 5.1 step 1: once per
//! frame per caustic object, independent of the pixel.

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::SingleThreadedExecutor;

use crate::caustics::select_light_samples;
use crate::render::{trace_frame, update_acceleration};
use crate::scene::{advance_clock, apply_keyframes, apply_motion, propagate_transforms};

/// The stages of a frame, run in declaration order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameSystems {
    /// Advance the clock and move animated entities.
    Motion,
    /// Write global transforms from local ones.
    TransformPropagation,
    /// Build mesh BVHs on first use, rebuild the top level, gather camera and lights.
    AccelerationUpdate,
    /// Choose each caustic object's light samples for the frame.
    SelectLightSamples,
    /// Trace the image.
    Trace,
}

/// The frame schedule. Single-threaded: each stage is one system and the trace
/// parallelises internally with rayon.
pub fn frame_schedule() -> Schedule {
    let mut schedule = Schedule::default();
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule.configure_sets(
        (
            FrameSystems::Motion,
            FrameSystems::TransformPropagation,
            FrameSystems::AccelerationUpdate,
            FrameSystems::SelectLightSamples,
            FrameSystems::Trace,
        )
            .chain(),
    );
    schedule.add_systems((
        (advance_clock, apply_motion, apply_keyframes)
            .chain()
            .in_set(FrameSystems::Motion),
        propagate_transforms.in_set(FrameSystems::TransformPropagation),
        update_acceleration.in_set(FrameSystems::AccelerationUpdate),
        select_light_samples.in_set(FrameSystems::SelectLightSamples),
        trace_frame.in_set(FrameSystems::Trace),
    ));
    schedule
}
