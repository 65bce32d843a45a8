//! The physics of docs/model.md: vehicle, road, equations of motion, integrator, metrics, and a
//! simulated run that ties them together. Pure: no I/O, no clocks.

pub mod batch;
pub mod comfort;
pub mod dynamics;
pub mod integrator;
pub mod metrics;
pub mod road;
pub mod simulation;
pub mod steady;
pub mod vehicle;

pub use batch::simulate_batch;
pub use comfort::{ComfortMetrics, SafetyMetrics, SeatComfort, SeatPositions};
pub use metrics::{Figures, Metrics, RmsMetrics, Sample, TimeSeries};
pub use road::{BumpShape, Road, RoadError};
pub use simulation::{
    simulate, simulate_baseline, simulate_observed, OperatingPoint, SimulationConfig,
    SimulationError,
};
pub use vehicle::{Vehicle, VehicleError, VehicleParams};
