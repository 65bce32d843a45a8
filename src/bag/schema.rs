//! The `ros2msg` schema texts and the topics of a run log.
//!
//! rosbag2 stores each topic type's full definition: the root `.msg` text, then, depth first
//! and once each, every type it depends on as a newline, a line of 80 `=`, a line
//! `MSG: package/Type` and that type's `.msg` text. Readers (`mcap_ros2`, Foxglove,
//! `ros2 bag play` with type-description checks) parse messages from this text alone, so it
//! must be complete.

use crate::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump, TopicQos, ADVISORY_QOS, VOLATILE_QOS};

/// Topic of every SpeedBump received.
pub const TOPIC_SPEED_BUMP: &str = "/speed_bump";
/// Topic of every SpeedAdvisory published.
pub const TOPIC_SPEED_ADVISORY: &str = "/speed_advisory";
/// Topic of the diagnostics (`diagnostic_msgs/msg/DiagnosticArray`).
pub const TOPIC_DIAGNOSTICS: &str = "/diagnostics";
/// Topic of the optimiser trace, one message per generation.
pub const TOPIC_TRACE: &str = "/speed_advisor/trace";

/// The type name of the diagnostics topic.
pub const DIAGNOSTIC_ARRAY: &str = "diagnostic_msgs/msg/DiagnosticArray";

/// One of the node's four topics, which are also the four channels of its run logs: the one
/// table of each topic's default name, ROS type and QoS, so that the node's DDS endpoints,
/// the QoS a run log records as offered, and the player all agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// SpeedBump input.
    SpeedBump,
    /// SpeedAdvisory output.
    SpeedAdvisory,
    /// DiagnosticArray output.
    Diagnostics,
    /// OptimiserTrace output, one message per generation.
    Trace,
}

impl Channel {
    /// Every channel, in channel-id order.
    pub const ALL: [Channel; 4] = [
        Channel::SpeedBump,
        Channel::SpeedAdvisory,
        Channel::Diagnostics,
        Channel::Trace,
    ];

    /// The topic name before any remapping or parameter (see [`crate::bag::LogTopics`]).
    pub fn default_topic(self) -> &'static str {
        match self {
            Channel::SpeedBump => TOPIC_SPEED_BUMP,
            Channel::SpeedAdvisory => TOPIC_SPEED_ADVISORY,
            Channel::Diagnostics => TOPIC_DIAGNOSTICS,
            Channel::Trace => TOPIC_TRACE,
        }
    }

    /// The ROS type, `package/msg/Type`.
    pub fn type_name(self) -> &'static str {
        match self {
            Channel::SpeedBump => SpeedBump::TYPE_NAME,
            Channel::SpeedAdvisory => SpeedAdvisory::TYPE_NAME,
            Channel::Diagnostics => DIAGNOSTIC_ARRAY,
            Channel::Trace => OptimiserTrace::TYPE_NAME,
        }
    }

    /// The QoS the node writes the topic with, or for its input reads it with, so that a bag
    /// player offering what the run log records reaches the node.
    pub fn qos(self) -> TopicQos {
        match self {
            Channel::SpeedAdvisory => ADVISORY_QOS,
            Channel::SpeedBump | Channel::Diagnostics | Channel::Trace => VOLATILE_QOS,
        }
    }
}

const SPEED_BUMP_MSG: &str = include_str!("../../msg/SpeedBump.msg");
const SPEED_ADVISORY_MSG: &str = include_str!("../../msg/SpeedAdvisory.msg");
const OPTIMISER_TRACE_MSG: &str = include_str!("../../msg/OptimiserTrace.msg");

/// `std_msgs/msg/Header.msg` as ROS 2 ships it.
const HEADER_MSG: &str = "\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
";

/// `builtin_interfaces/msg/Time.msg` as ROS 2 ships it.
const TIME_MSG: &str = "\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.
# e.g.
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}
#                 -1.7 = -2 + 0.3
uint32 nanosec
";

/// `diagnostic_msgs/msg/DiagnosticArray.msg` as ROS 2 ships it.
const DIAGNOSTIC_ARRAY_MSG: &str = "\
# This message is used to send diagnostic information about the state of the robot.
std_msgs/Header header # for timestamp
DiagnosticStatus[] status # an array of components being reported on
";

/// `diagnostic_msgs/msg/DiagnosticStatus.msg` as ROS 2 ships it.
const DIAGNOSTIC_STATUS_MSG: &str = "\
# This message holds the status of an individual component of the robot.

# Possible levels of operations.
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3

# Level of operation enumerated above.
byte level
# A description of the test/component reporting.
string name
# A description of the status.
string message
# A hardware unique string.
string hardware_id
# An array of values associated with the status.
KeyValue[] values
";

/// `diagnostic_msgs/msg/KeyValue.msg` as ROS 2 ships it.
const KEY_VALUE_MSG: &str = "\
# What to label this value when viewing.
string key
# A value to track over time.
string value
";

/// The dependencies in rosbag2's order (depth first, each once) with their texts.
const HEADER_DEPS: &[(&str, &str)] = &[
    ("std_msgs/Header", HEADER_MSG),
    ("builtin_interfaces/Time", TIME_MSG),
];
const DIAGNOSTIC_DEPS: &[(&str, &str)] = &[
    ("std_msgs/Header", HEADER_MSG),
    ("builtin_interfaces/Time", TIME_MSG),
    ("diagnostic_msgs/DiagnosticStatus", DIAGNOSTIC_STATUS_MSG),
    ("diagnostic_msgs/KeyValue", KEY_VALUE_MSG),
];

/// The delimiter line rosbag2 puts before each dependency: 80 `=`.
pub const DELIMITER: &str =
    "================================================================================";

/// Joins a root definition and its dependencies as rosbag2 does.
fn full_text(root: &str, deps: &[(&str, &str)]) -> String {
    let mut out = root.to_string();
    for (name, text) in deps {
        out.push('\n');
        out.push_str(DELIMITER);
        out.push_str("\nMSG: ");
        out.push_str(name);
        out.push('\n');
        out.push_str(text);
    }
    out
}

/// The full `ros2msg` definition text of `type_name` (`package/msg/Type`), or None for a type
/// a run log does not carry.
pub fn definition(type_name: &str) -> Option<String> {
    let (root, deps) = match type_name {
        SpeedBump::TYPE_NAME => (SPEED_BUMP_MSG, HEADER_DEPS),
        SpeedAdvisory::TYPE_NAME => (SPEED_ADVISORY_MSG, HEADER_DEPS),
        OptimiserTrace::TYPE_NAME => (OPTIMISER_TRACE_MSG, HEADER_DEPS),
        DIAGNOSTIC_ARRAY => (DIAGNOSTIC_ARRAY_MSG, DIAGNOSTIC_DEPS),
        _ => return None,
    };
    Some(full_text(root, deps))
}
