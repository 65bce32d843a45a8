//! The optional Autoware velocity-limit output: the `autoware_internal_planning_msgs` types it
//! sends, and a thin publisher of what the pure [`VelocityLimiter`] decides.
//!
//! The message definitions are those of autowarefoundation/autoware_internal_msgs,
//! `autoware_internal_planning_msgs/msg/{VelocityLimit,VelocityLimitConstraints,
//! VelocityLimitClearCommand}.msg`; field order and types match them, so serde's CDR is the
//! wire format. Note that `VelocityLimitConstraints` orders its fields max_acceleration,
//! min_acceleration, max_jerk, min_jerk. Autoware's own senders publish on
//! `/planning/scenario_planning/max_velocity_candidates` and
//! `/planning/scenario_planning/clear_velocity_limit` with `QoS{1}.transient_local()`
//! (reliable, transient local, keep last 1), which [`LIMIT_QOS`] copies.

use super::{qos_profile, topic_name, Log, NodeError};
use crate::advisor::{FieldApproach, LimitCommand, VelocityLimiter};
use crate::msgs::{Durability, SpeedAdvisory, Time, TopicQos};
use crate::params::NodeConfig;
use ros2_client::log::LogLevel;
use ros2_client::{MessageTypeName, Node, Publisher};
use serde::{Deserialize, Serialize};

use super::ros_args::RosArgs;

/// The `sender` of every limit and clear command.
pub const SENDER: &str = "speed_advisor";

/// The ROS package of the types.
pub const PACKAGE: &str = "autoware_internal_planning_msgs";

/// `autoware_internal_planning_msgs/msg/VelocityLimitConstraints`: how the planner may
/// reach the limit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VelocityLimitConstraints {
    /// Maximum signed acceleration (m/s^2).
    pub max_acceleration: f32,
    /// Minimum signed acceleration (m/s^2).
    pub min_acceleration: f32,
    /// Maximum signed jerk (m/s^3).
    pub max_jerk: f32,
    /// Minimum signed jerk (m/s^3).
    pub min_jerk: f32,
}

/// `autoware_internal_planning_msgs/msg/VelocityLimit`: an external speed limit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VelocityLimit {
    /// When sent.
    pub stamp: Time,
    /// The limit (m/s).
    pub max_velocity: f32,
    /// Whether the planner applies `constraints`.
    pub use_constraints: bool,
    /// Acceleration and jerk constraints.
    pub constraints: VelocityLimitConstraints,
    /// Who sends it (the planner keeps one limit per sender).
    pub sender: String,
}

/// `autoware_internal_planning_msgs/msg/VelocityLimitClearCommand`: withdraws a sender's limit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VelocityLimitClearCommand {
    /// When sent.
    pub stamp: Time,
    /// True: clear the limit.
    pub command: bool,
    /// Whose limit.
    pub sender: String,
}

/// QoS of both outputs, as Autoware's senders have it: reliable, transient local, keep last 1.
pub const LIMIT_QOS: TopicQos = TopicQos {
    durability: Durability::TransientLocal,
    depth: 1,
};

/// The limit message of a speed (m/s) under the configuration's constraints.
pub fn velocity_limit_of(max_velocity_mps: f64, node: &NodeConfig, stamp: Time) -> VelocityLimit {
    VelocityLimit {
        stamp,
        max_velocity: max_velocity_mps as f32,
        use_constraints: node.velocity_limit_use_constraints,
        constraints: VelocityLimitConstraints {
            max_acceleration: node.velocity_limit_max_acceleration_mps2 as f32,
            min_acceleration: node.velocity_limit_min_acceleration_mps2 as f32,
            max_jerk: node.velocity_limit_max_jerk_mps3 as f32,
            min_jerk: node.velocity_limit_min_jerk_mps3 as f32,
        },
        sender: SENDER.to_string(),
    }
}

/// The output's publishers, when it is on.
struct Publishers {
    limit: Publisher<VelocityLimit>,
    clear: Publisher<VelocityLimitClearCommand>,
}

/// The velocity-limit output: off (no DDS entities) when `node.velocity_limit_topic` is empty.
pub struct VelocityLimitOutput {
    publishers: Option<Publishers>,
    limiter: VelocityLimiter,
}

impl VelocityLimitOutput {
    /// Creates the publishers if `node.velocity_limit_topic` is set (names resolved and
    /// remapped as the other topics).
    pub fn new(
        node: &mut Node,
        config: &NodeConfig,
        args: &RosArgs,
        namespace: &str,
    ) -> Result<Self, NodeError> {
        let off = Self {
            publishers: None,
            limiter: VelocityLimiter::new(),
        };
        if config.velocity_limit_topic.is_empty() {
            return Ok(off);
        }
        if config.velocity_limit_clear_topic.is_empty() {
            return Err(NodeError::Unsupported(
                "node.velocity_limit_clear_topic is empty while node.velocity_limit_topic is set: the limit could never be cleared".into(),
            ));
        }
        let dds = |e: ros2_client::CreateError| NodeError::Dds(format!("{e:?}"));
        let qos = qos_profile(LIMIT_QOS);
        let limit_name = topic_name(&config.velocity_limit_topic, args, namespace)?;
        let clear_name = topic_name(&config.velocity_limit_clear_topic, args, namespace)?;
        let limit_topic = node
            .create_topic(
                &limit_name,
                MessageTypeName::new(PACKAGE, "VelocityLimit"),
                &qos,
            )
            .map_err(dds)?;
        let clear_topic = node
            .create_topic(
                &clear_name,
                MessageTypeName::new(PACKAGE, "VelocityLimitClearCommand"),
                &qos,
            )
            .map_err(dds)?;
        Ok(Self {
            publishers: Some(Publishers {
                limit: node.create_publisher(&limit_topic, None).map_err(dds)?,
                clear: node.create_publisher(&clear_topic, None).map_err(dds)?,
            }),
            ..off
        })
    }

    /// Takes a published advisory (ignored when the output is off); an infeasible one's
    /// limit is at most `config`'s FALLBACK speed ([`VelocityLimiter::on_advisory`]).
    pub fn on_advisory(&mut self, advisory: &SpeedAdvisory, config: &NodeConfig) {
        if self.publishers.is_some() {
            self.limiter
                .on_advisory(advisory, config.fallback_speed_mps);
        }
    }

    /// Publishes what the limiter decides for the fields' `approaches` now, stamped `stamp`
    /// (ROS time).
    pub(super) async fn update(
        &mut self,
        approaches: &[FieldApproach],
        config: &NodeConfig,
        stamp: Time,
        log: &Log,
    ) {
        let Some(publishers) = &self.publishers else {
            return;
        };
        let command = self.limiter.update(
            approaches,
            config.comfortable_deceleration_mps2,
            config.velocity_limit_margin_m,
        );
        let sent = match command {
            None => return,
            Some(LimitCommand::Set { max_velocity_mps }) => publishers
                .limit
                .async_publish(velocity_limit_of(max_velocity_mps, config, stamp))
                .await
                .map_err(|e| format!("{e:?}")),
            Some(LimitCommand::Clear) => publishers
                .clear
                .async_publish(VelocityLimitClearCommand {
                    stamp,
                    command: true,
                    sender: SENDER.to_string(),
                })
                .await
                .map_err(|e| format!("{e:?}")),
        };
        if let Err(e) = sent {
            log.log(
                LogLevel::Warn,
                &format!("cannot publish a velocity limit: {e}"),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_carries_the_speed_as_float32_and_the_constraints() {
        let node = NodeConfig {
            velocity_limit_use_constraints: true,
            velocity_limit_min_acceleration_mps2: -1.5,
            ..NodeConfig::default()
        };
        let m = velocity_limit_of(1.0 / 3.0, &node, Time::default());
        assert_eq!(m.max_velocity, (1.0f64 / 3.0) as f32);
        assert!(m.use_constraints);
        assert_eq!(m.constraints.min_acceleration, -1.5);
        assert_eq!(
            m.constraints.max_jerk,
            node.velocity_limit_max_jerk_mps3 as f32
        );
        assert_eq!(m.sender, "speed_advisor");
    }
}
