//! Playing recorded SpeedBump messages onto DDS at their recorded rate, as `ros2 bag play`
//! does, to drive a live node (`speed-advisor replay FILE --publish`).
//!
//! Same DDS names, QoS and domain as the node ([`super::volatile_qos`], [`super::topic_name`],
//! [`super::context_from_env`]), so a node started with the same ROS arguments hears it.

use super::ros_args::RosArgs;
use super::{context_from_env, topic_name, volatile_qos, NodeError};
use crate::msgs::SpeedBump;
use ros2_client::{MessageTypeName, NodeName, NodeOptions};
use std::time::Duration;

/// The player's default node name.
pub const PLAYER_NODE_NAME: &str = "speed_advisor_replay";

/// How to play.
#[derive(Clone, Debug, PartialEq)]
pub struct PlayOptions {
    /// Playback speed: 1 = recorded rate, 2 = twice as fast (> 0).
    pub rate: f64,
    /// How long to wait for a subscriber to match before playing (s, ≥ 0); playing starts
    /// anyway when it passes.
    pub wait_for_subscriber_s: f64,
    /// How long to stay on the graph after the last message, so reliable delivery completes
    /// (s, ≥ 0).
    pub linger_s: f64,
}

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            wait_for_subscriber_s: 10.0,
            linger_s: 1.0,
        }
    }
}

/// What was played.
#[derive(Clone, Debug, PartialEq)]
pub struct PlayReport {
    /// The DDS-level topic name's ROS form, e.g. `/speed_bump`.
    pub topic: String,
    /// The domain id used.
    pub domain_id: u16,
    /// Whether a subscriber matched before playing started.
    pub matched: bool,
    /// Messages published.
    pub published: usize,
}

/// Publishes `bumps` (log time in ns, message) on `input_topic` (the node's
/// `node.input_topic`, remapped and resolved by `args` as the node does), spaced as their log
/// times divided by `options.rate`. Must be called inside a multi-threaded tokio runtime.
pub async fn play(
    bumps: &[(u64, SpeedBump)],
    input_topic: &str,
    args: &RosArgs,
    options: &PlayOptions,
) -> Result<PlayReport, NodeError> {
    let bad = |what: &str, v: f64| NodeError::Dds(format!("invalid play option {what}: {v}"));
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(bad("rate (must be > 0)", options.rate));
    }
    for (what, v) in [
        ("wait_for_subscriber_s", options.wait_for_subscriber_s),
        ("linger_s", options.linger_s),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(what, v));
        }
    }
    let (context, domain_id) = context_from_env()?;
    let namespace = args.namespace.clone().unwrap_or_else(|| "/".to_string());
    let node_name = args.node_name(PLAYER_NODE_NAME).to_string();
    let name = NodeName::new(&namespace, &node_name).map_err(|e| NodeError::Name {
        name: format!("{namespace}/{node_name}"),
        reason: format!("{e:?}"),
    })?;
    let dds = |e: ros2_client::CreateError| NodeError::Dds(format!("{e:?}"));
    let mut node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
    let topic_name = topic_name(input_topic, args, &namespace)?;
    let topic = node
        .create_topic(
            &topic_name,
            MessageTypeName::new("speed_advisor_msgs", "SpeedBump"),
            &volatile_qos(),
        )
        .map_err(dds)?;
    let publisher = node
        .create_publisher::<SpeedBump>(&topic, None)
        .map_err(dds)?;
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(spinner.spin());

    let wait = Duration::from_secs_f64(options.wait_for_subscriber_s);
    let matched = tokio::time::timeout(wait, publisher.wait_for_subscription(&node))
        .await
        .is_ok();
    let t0 = tokio::time::Instant::now();
    let first_ns = bumps.first().map_or(0, |(t, _)| *t);
    let mut published = 0;
    for (log_ns, bump) in bumps {
        let offset_s = log_ns.saturating_sub(first_ns) as f64 * 1e-9 / options.rate;
        tokio::time::sleep_until(t0 + Duration::from_secs_f64(offset_s)).await;
        publisher
            .async_publish(bump.clone())
            .await
            .map_err(|e| NodeError::Dds(format!("cannot publish a SpeedBump: {e:?}")))?;
        published += 1;
    }
    tokio::time::sleep(Duration::from_secs_f64(options.linger_s)).await;
    drop(publisher);
    node.stop_spinner();
    let _ = tokio::time::timeout(Duration::from_secs(2), spin_task).await;
    drop(node);
    drop(context);
    Ok(PlayReport {
        topic: topic_name.to_string(),
        domain_id,
        matched,
        published,
    })
}
