//! speed-advisor: how fast to cross the speed bumps ahead, and how to set the semi-active
//! dampers, from a 4-DOF nonlinear half-car simulation and an immune-algorithm optimiser.
//!
//! The core (`model`, `objective`, `optimiser`) is pure: it knows nothing of ROS, files or
//! clocks. `params` reads ROS 2 parameter files into typed configuration.

pub mod advisor;
pub mod bag;
pub mod model;
pub mod msgs;
pub mod node;
pub mod objective;
pub mod optimiser;
pub mod params;
pub mod replay;
pub mod units;
