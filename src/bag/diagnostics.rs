//! `diagnostic_msgs` types for the `/diagnostics` topic, wire-identical to ROS 2's (field
//! order and types as in the `.msg` files, so serde's CDR encoding is the ROS 2 wire form).

use crate::msgs::Header;
use serde::{Deserialize, Serialize};

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Label of the value.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// One of the level constants ([`DiagnosticStatus::OK`] ...).
    pub level: u8,
    /// Component name.
    pub name: String,
    /// Human-readable status.
    pub message: String,
    /// Hardware id (empty for software components).
    pub hardware_id: String,
    /// Values reported with the status.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// `OK`.
    pub const OK: u8 = 0;
    /// `WARN`.
    pub const WARN: u8 = 1;
    /// `ERROR`.
    pub const ERROR: u8 = 2;
    /// `STALE`.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp of the report.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}
