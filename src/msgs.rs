//! The ROS 2 interface types of `msg/` (package `speed_advisor_msgs`) as Rust structs.
//!
//! Field order and types match the `.msg` files exactly, so that serde's CDR encoding is the
//! ROS 2 wire format; `tests/msgs.rs` parses `msg/*.msg` and fails if they drift apart.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time `seconds` (s) after the epoch.
    pub fn from_secs_f64(seconds: f64) -> Self {
        let sec = seconds.floor();
        let nanosec = ((seconds - sec) * 1e9).round().min(999_999_999.0) as u32;
        Self {
            sec: sec as i32,
            nanosec,
        }
    }

    /// The time `nanos` (ns) after the epoch, exactly; seconds beyond `i32` saturate (2038).
    pub fn from_nanos(nanos: i64) -> Self {
        const NS_PER_S: i64 = 1_000_000_000;
        let sec = nanos.div_euclid(NS_PER_S);
        Self {
            sec: i32::try_from(sec).unwrap_or(if sec < 0 { i32::MIN } else { i32::MAX }),
            // In [0, 1e9): fits.
            nanosec: nanos.rem_euclid(NS_PER_S) as u32,
        }
    }

    /// The time `ns` (ns) after the epoch, as a log time or [`crate::node::clock::unix_ns`]
    /// gives it; beyond `i64` (year 2262) it saturates.
    pub fn from_unix_ns(ns: u64) -> Self {
        Self::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX))
    }

    /// Nanoseconds since the epoch, exactly.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// Declares a message struct and the list of its fields as (ROS type, name), in order.
macro_rules! message {
    ($(#[$meta:meta])* $name:ident, $ros_name:literal { $( $(#[$fmeta:meta])* $field:ident : $ty:ty = $ros_ty:literal, )* }) => {
        $(#[$meta])*
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// The ROS 2 type name, `package/msg/Type`.
            pub const TYPE_NAME: &'static str = $ros_name;
            /// The fields as (ROS type, name), in wire order.
            pub const FIELDS: &'static [(&'static str, &'static str)] = &[ $( ($ros_ty, stringify!($field)), )* ];
        }
    };
}

message! {
    /// A detected speed-bump field (`speed_advisor_msgs/msg/SpeedBump`); sizes in m.
    SpeedBump, "speed_advisor_msgs/msg/SpeedBump" {
        /// Stamp of the detection.
        header: Header = "std_msgs/Header",
        /// Perception's track id, kept across detections of the same field.
        id: u32 = "uint32",
        /// One of the `SHAPE_*` constants.
        shape: u8 = "uint8",
        /// Bump height h (m).
        height: f64 = "float64",
        /// Bump width w (m).
        width: f64 = "float64",
        /// Gap d between bumps (m).
        spacing: f64 = "float64",
        /// Trapezoid ramp r (m); 0 = width/3.
        ramp: f64 = "float64",
        /// Number of bumps; 0 = unbounded.
        count: u32 = "uint32",
        /// Front axle to first bump (m).
        distance: f64 = "float64",
        /// Current vehicle speed (m/s).
        ego_speed: f64 = "float64",
        /// Detection confidence in [0, 1].
        confidence: f32 = "float32",
    }
}

impl SpeedBump {
    /// `SHAPE_TRAPEZOID`.
    pub const SHAPE_TRAPEZOID: u8 = 0;
    /// `SHAPE_HALF_SINE`.
    pub const SHAPE_HALF_SINE: u8 = 1;
    /// `SHAPE_RECTANGULAR`.
    pub const SHAPE_RECTANGULAR: u8 = 2;
}

message! {
    /// Advice for one bump field (`speed_advisor_msgs/msg/SpeedAdvisory`), SI units.
    SpeedAdvisory, "speed_advisor_msgs/msg/SpeedAdvisory" {
        /// Stamp: when the node issued the advice; frame: the detection's.
        header: Header = "std_msgs/Header",
        /// The SpeedBump id it answers.
        bump_id: u32 = "uint32",
        /// One of the `STATUS_*` constants.
        status: u8 = "uint8",
        /// Advised speed (m/s).
        speed: f64 = "float64",
        /// Advised front rebound damping (N s/m).
        damping_front: f64 = "float64",
        /// Advised rear rebound damping (N s/m).
        damping_rear: f64 = "float64",
        /// `OBJECTIVE_*`: the objective minimised.
        objective_mode: u8 = "uint8",
        /// The objective in force (J or F; lower is better; 0 when not computed).
        objective: f64 = "float64",
        /// The paper's F at the advice, in both modes (1 at the reference point).
        paper_objective: f64 = "float64",
        /// 1 − paper F.
        improvement: f64 = "float64",
        /// rms body displacement (m).
        rms_body_displacement_m: f64 = "float64",
        /// rms front suspension deflection (m).
        rms_deflection_front_m: f64 = "float64",
        /// rms rear suspension deflection (m).
        rms_deflection_rear_m: f64 = "float64",
        /// rms front dynamic tyre load (N).
        rms_tyre_load_front_n: f64 = "float64",
        /// rms rear dynamic tyre load (N).
        rms_tyre_load_rear_n: f64 = "float64",
        /// rms body acceleration (m/s²).
        rms_body_acceleration_mps2: f64 = "float64",
        /// Whether a tyre leaves the road.
        wheel_lift: bool = "bool",
        /// Whether the objective, metric, comfort and safety fields were simulated.
        metrics_computed: bool = "bool",
        /// Worst-seat ISO 2631-1 MTVV (m/s²).
        worst_mtvv_mps2: f64 = "float64",
        /// Worst-seat VDV (m/s^1.75).
        worst_vdv_mps1_75: f64 = "float64",
        /// Least tyre load ratio, either axle (-).
        min_tyre_load_ratio: f64 = "float64",
        /// Largest |suspension deflection|, either axle (m).
        max_deflection_m: f64 = "float64",
        /// Whether every comfort and safety limit holds.
        feasible: bool = "bool",
        /// `LIMITED_BY_*`: what stops a faster crossing.
        limited_by: u8 = "uint8",
        /// Front axle to first bump when advised (m).
        distance_to_bump: f64 = "float64",
        /// Deceleration needed to reach `speed` before the bump (m/s²).
        required_deceleration: f64 = "float64",
        /// Optimiser generations behind the advice.
        generations: u32 = "uint32",
        /// Objective evaluations behind the advice.
        evaluations: u32 = "uint32",
        /// Wall time spent (s).
        compute_time: f64 = "float64",
        /// Whether the optimisation was warm-started.
        warm_started: bool = "bool",
        /// Why rejected or fallback, or why refinement stopped (a final PROVISIONAL); empty
        /// otherwise.
        reason: String = "string",
    }
}

impl SpeedAdvisory {
    /// `STATUS_OPTIMAL`: converged.
    pub const STATUS_OPTIMAL: u8 = 0;
    /// `STATUS_PROVISIONAL`: best so far, refinement continues.
    pub const STATUS_PROVISIONAL: u8 = 1;
    /// `STATUS_FALLBACK`: conservative advice, no optimisation result in time.
    pub const STATUS_FALLBACK: u8 = 2;
    /// `STATUS_REJECTED`: invalid input, no advice.
    pub const STATUS_REJECTED: u8 = 3;
    /// `OBJECTIVE_COMFORT`: J, the fastest crossing within the limits.
    pub const OBJECTIVE_COMFORT: u8 = 0;
    /// `OBJECTIVE_PAPER`: the paper's F.
    pub const OBJECTIVE_PAPER: u8 = 1;
    /// `LIMITED_BY_NOT_COMPUTED`: FALLBACK or REJECTED advice.
    pub const LIMITED_BY_NOT_COMPUTED: u8 = 0;
    /// `LIMITED_BY_SPEED_LIMIT`: at the speed cap, or within 2 % below it and within every
    /// limit at the cap.
    pub const LIMITED_BY_SPEED_LIMIT: u8 = 1;
    /// `LIMITED_BY_COMFORT`: the MTVV limit.
    pub const LIMITED_BY_COMFORT: u8 = 2;
    /// `LIMITED_BY_TYRE_LOAD`: the tyre load ratio limit.
    pub const LIMITED_BY_TYRE_LOAD: u8 = 3;
    /// `LIMITED_BY_DEFLECTION`: the deflection limit.
    pub const LIMITED_BY_DEFLECTION: u8 = 4;
    /// `LIMITED_BY_INFEASIBLE`: no point meets the limits.
    pub const LIMITED_BY_INFEASIBLE: u8 = 5;
    /// `LIMITED_BY_PAPER_OBJECTIVE`: paper mode, F's optimum.
    pub const LIMITED_BY_PAPER_OBJECTIVE: u8 = 6;
}

message! {
    /// One optimiser generation (`speed_advisor_msgs/msg/OptimiserTrace`).
    OptimiserTrace, "speed_advisor_msgs/msg/OptimiserTrace" {
        /// Stamp: when the node published it; frame: the detection's.
        header: Header = "std_msgs/Header",
        /// Bump field being optimised.
        bump_id: u32 = "uint32",
        /// Generation number (0 = the initial population).
        generation: u32 = "uint32",
        /// Best affinity 1/objective so far (1/J in comfort mode, 1/F in paper mode).
        best_affinity: f64 = "float64",
        /// Its speed (m/s).
        best_speed: f64 = "float64",
        /// Its front damping (N s/m).
        best_damping_front: f64 = "float64",
        /// Its rear damping (N s/m).
        best_damping_rear: f64 = "float64",
        /// Mean affinity of this generation's population.
        mean_affinity: f64 = "float64",
        /// Objective evaluations so far.
        evaluations: u32 = "uint32",
    }
}

/// Whether a reader that joins late gets what was written before it (DDS durability).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Only samples written after the reader matched.
    Volatile,
    /// The writer keeps its last `depth` samples for readers that join later.
    TransientLocal,
}

/// The QoS a topic of this interface is written and read with: always reliable, history keep
/// last `depth`. One definition for the node's DDS endpoints (`node`) and for the QoS that
/// its run logs record as offered (`bag`), so that `ros2 bag play` offers the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicQos {
    /// Durability.
    pub durability: Durability,
    /// History depth (samples kept).
    pub depth: usize,
}

/// SpeedBump input, diagnostics and trace: reliable, volatile, keep last 10, the ROS
/// default, so that default publishers and subscribers match.
pub const VOLATILE_QOS: TopicQos = TopicQos {
    durability: Durability::Volatile,
    depth: 10,
};

/// SpeedAdvisory output: reliable, transient local (a late reader still gets the last
/// advice), keep last 10.
pub const ADVISORY_QOS: TopicQos = TopicQos {
    durability: Durability::TransientLocal,
    depth: 10,
};
