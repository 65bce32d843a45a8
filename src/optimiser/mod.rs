//! Optimisers over (speed, front damping, rear damping): the paper's immune algorithm, and the
//! plain searches it is measured against. Pure: no I/O, no clocks (a caller's time budget
//! enters as a callback).

pub mod bounds;
pub mod immune;
pub mod search;

pub use bounds::{Bounds, BoundsError, Range};
pub use immune::{GenerationTrace, ImmuneConfig, ImmuneOptimiser, OptimiserError, StopReason};
