//! Playing recorded SpeedBump messages onto DDS at their recorded rate, as `ros2 bag play`
//! does, to drive a live node (`speed-advisor replay FILE --publish`).
//!
//! Same DDS names, QoS and domain as the node ([`super::channel_topic`], [`super::topic_name`],
//! [`super::context_from_env`]), so a node started with the same ROS arguments hears it. With
//! a clock rate it also publishes `/clock` as `ros2 bag play --clock` does, for a node with
//! `use_sim_time`: the recorded time, held at the first message's until playing starts, then
//! advancing at the playback rate.

use super::ros_args::RosArgs;
use super::{channel_topic, context_from_env, topic_name, NodeError};
use crate::bag::Channel;
use crate::msgs::SpeedBump;
use ros2_client::builtin_interfaces::Time;
use ros2_client::rosgraph_msgs::Clock;
use ros2_client::{MessageTypeName, NodeName, NodeOptions, Publisher, QosProfile};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::{Instant, MissedTickBehavior};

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
    /// Publish `/clock` this often (Hz, > 0), as `ros2 bag play --clock`; None: no clock.
    pub clock_hz: Option<f64>,
}

/// A [`PlayOptions`] field out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: must be {rule}, got {value}")]
pub struct InvalidPlayOption {
    /// The field's name, e.g. `clock_hz`.
    pub field: &'static str,
    /// Its range, e.g. `> 0`.
    pub rule: &'static str,
    /// The value given.
    pub value: f64,
}

impl PlayOptions {
    /// Checks every field against its range (NaN is out of every range).
    pub fn check(&self) -> Result<(), InvalidPlayOption> {
        let require = |field, value, rule, ok: bool| {
            ok.then_some(())
                .ok_or(InvalidPlayOption { field, rule, value })
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        require(
            "rate",
            self.rate,
            "a finite number > 0",
            positive(self.rate),
        )?;
        let wait_s = self.wait_for_subscriber_s;
        require(
            "wait_for_subscriber_s",
            wait_s,
            "a finite number >= 0 s",
            non_negative(wait_s),
        )?;
        require(
            "linger_s",
            self.linger_s,
            "a finite number >= 0 s",
            non_negative(self.linger_s),
        )?;
        if let Some(hz) = self.clock_hz {
            require(
                "clock_hz",
                hz,
                "in (0, 10000] Hz",
                positive(hz) && hz <= MAX_CLOCK_HZ,
            )?;
        }
        Ok(())
    }
}

/// The highest `/clock` rate accepted (Hz).
pub const MAX_CLOCK_HZ: f64 = 10_000.0;

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            wait_for_subscriber_s: 10.0,
            linger_s: 1.0,
            clock_hz: None,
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
    /// What went out on `/clock`, if a clock rate was given.
    pub clock: Option<ClockReport>,
}

/// What the player published on `/clock`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockReport {
    /// The resolved clock topic, e.g. `/clock`.
    pub topic: String,
    /// Clock messages published.
    pub ticks: usize,
    /// The first and the last time published (ns since the epoch of the recording).
    pub first_ns: u64,
    /// See `first_ns`.
    pub last_ns: u64,
    /// Whether a `/clock` subscriber had matched before the first SpeedBump went out.
    pub matched: bool,
}

/// Longest wait for the `/clock` subscribers once the detections' subscriber has matched.
const CLOCK_MATCH_WAIT: Duration = Duration::from_secs(2);
/// Clock ticks at the held time between the clock's match and the first message.
const CLOCK_LEAD_TICKS: u32 = 3;

/// What the `/clock` task publishes: the phases in order; dropping the sender stops it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ClockPhase {
    /// The first message's time, while the player waits.
    Held,
    /// The recorded time, advancing at the playback rate from this instant.
    Playing(Instant),
}

/// The `/clock` task: publishes every `period` (ticks missed while busy are skipped, not
/// caught up) the recorded time of `phase`, from `first_ns` at `rate`, until the phase's
/// sender is dropped. Returns how many it published and the last time (ns).
async fn publish_clock(
    publisher: Arc<Publisher<Clock>>,
    period: Duration,
    first_ns: u64,
    rate: f64,
    mut phase: watch::Receiver<ClockPhase>,
) -> Result<(usize, u64), NodeError> {
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let (mut ticks, mut last_ns) = (0, first_ns);
    loop {
        tokio::select! {
            _ = interval.tick() => {}
            changed = phase.changed() => match changed {
                Ok(()) => continue,
                Err(_) => return Ok((ticks, last_ns)),
            },
        }
        let played_ns = match *phase.borrow() {
            ClockPhase::Held => 0.0,
            ClockPhase::Playing(start) => start.elapsed().as_secs_f64() * 1e9 * rate,
        };
        last_ns = first_ns.saturating_add(played_ns as u64);
        publisher
            .publish(Clock {
                clock: Time::from_nanos(i64::try_from(last_ns).unwrap_or(i64::MAX)),
            })
            .map_err(|e| NodeError::Dds(format!("cannot publish /clock: {e:?}")))?;
        ticks += 1;
    }
}

/// The running `/clock` output.
struct ClockOut {
    publisher: Arc<Publisher<Clock>>,
    topic: String,
    period: Duration,
    phase: watch::Sender<ClockPhase>,
    task: JoinHandle<Result<(usize, u64), NodeError>>,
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
    options.check()?;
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
    let topic = channel_topic(&node, &topic_name, Channel::SpeedBump)?;
    let publisher = node
        .create_publisher::<SpeedBump>(&topic, None)
        .map_err(dds)?;
    let first_ns = bumps.first().map_or(0, |(t, _)| *t);
    let clock = match options.clock_hz {
        Some(hz) => {
            // rclcpp's ClockQoS, as the bag player's: best effort, volatile, keep last 1.
            let qos = QosProfile::subscription_default();
            let clock_topic = super::topic_name("/clock", args, &namespace)?;
            let topic = node
                .create_topic(
                    &clock_topic,
                    MessageTypeName::new("rosgraph_msgs", "Clock"),
                    &qos,
                )
                .map_err(dds)?;
            let publisher = Arc::new(node.create_publisher(&topic, Some(qos)).map_err(dds)?);
            let period = Duration::from_secs_f64(1.0 / hz);
            let (phase, phase_rx) = watch::channel(ClockPhase::Held);
            let task = tokio::spawn(publish_clock(
                Arc::clone(&publisher),
                period,
                first_ns,
                options.rate,
                phase_rx,
            ));
            Some(ClockOut {
                publisher,
                topic: clock_topic.to_string(),
                period,
                phase,
                task,
            })
        }
        None => None,
    };
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(spinner.spin());

    let wait = Duration::from_secs_f64(options.wait_for_subscriber_s);
    let matched = tokio::time::timeout(wait, publisher.wait_for_subscription(&node))
        .await
        .is_ok();
    let clock_matched = match &clock {
        Some(c) if matched => {
            // A sim-time node must know the time before its first detection: wait (bounded)
            // until /clock has as many subscribers as the detections (each sim-time node
            // reads both; another clock reader must not end the wait for a node not matched
            // yet), then give them the held time for a few more ticks.
            let until = Instant::now() + CLOCK_MATCH_WAIT;
            let wanted = publisher.get_subscription_count(&node).max(1);
            while Instant::now() < until && c.publisher.get_subscription_count(&node) < wanted {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            let clock_matched = c.publisher.get_subscription_count(&node) > 0;
            tokio::time::sleep(c.period * CLOCK_LEAD_TICKS).await;
            clock_matched
        }
        _ => false,
    };
    let t0 = Instant::now();
    if let Some(c) = &clock {
        // The task ends only by an error, which ending the play reports.
        let _ = c.phase.send(ClockPhase::Playing(t0));
    }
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
    let clock = match clock {
        Some(ClockOut {
            phase, task, topic, ..
        }) => {
            drop(phase);
            let (ticks, last_ns) = task
                .await
                .map_err(|e| NodeError::Dds(format!("the /clock task failed: {e}")))??;
            Some(ClockReport {
                topic,
                ticks,
                first_ns,
                last_ns,
                matched: clock_matched,
            })
        }
        None => None,
    };
    drop(publisher);
    // Dropping the node stops its spinner (stop_spinner() first would make the drop's own
    // stop signal fail on the closed channel, an ERROR record at every shutdown).
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(2), spin_task).await;
    drop(context);
    Ok(PlayReport {
        topic: topic_name.to_string(),
        domain_id,
        matched,
        published,
        clock,
    })
}
