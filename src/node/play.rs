//! Playing recorded SpeedBump messages onto DDS at their recorded rate, as `ros2 bag play`
//! does, to drive a live node (`speed-advisor replay FILE --publish`).
//!
//! Same DDS names, QoS and domain as the node ([`super::volatile_qos`], [`super::topic_name`],
//! [`super::context_from_env`]), so a node started with the same ROS arguments hears it. With
//! a clock rate it also publishes `/clock` as `ros2 bag play --clock` does, for a node with
//! `use_sim_time`: the recorded time, held at the first message's until playing starts, then
//! advancing at the playback rate.

use super::ros_args::RosArgs;
use super::{context_from_env, topic_name, volatile_qos, NodeError};
use crate::msgs::SpeedBump;
use ros2_client::builtin_interfaces::Time;
use ros2_client::rosgraph_msgs::Clock;
use ros2_client::{MessageTypeName, NodeName, NodeOptions, Publisher, QosProfile};
use std::time::Duration;
use tokio::time::Instant;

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
const CLOCK_LEAD_TICKS: usize = 3;

/// The `/clock` output: the recorded time `first_ns` until playing starts at `start`, then
/// advancing at `rate`, published every `period`.
struct ClockOut {
    publisher: Publisher<Clock>,
    topic: String,
    ticks: usize,
    last_ns: u64,
    matched: bool,
    period: Duration,
    next: Instant,
    first_ns: u64,
    rate: f64,
    start: Option<Instant>,
}

impl ClockOut {
    /// The recorded time at `now` (ns).
    fn time_ns(&self, now: Instant) -> u64 {
        let played_ns = self.start.map_or(0.0, |start| {
            now.saturating_duration_since(start).as_secs_f64() * 1e9 * self.rate
        });
        self.first_ns.saturating_add(played_ns as u64)
    }

    /// Publishes the time if a tick is due at `now`; the next tick one period on (ticks
    /// missed while busy are skipped, not caught up).
    fn tick(&mut self, now: Instant) -> Result<(), NodeError> {
        if now < self.next {
            return Ok(());
        }
        let time_ns = self.time_ns(now);
        let nanos = i64::try_from(time_ns).unwrap_or(i64::MAX);
        self.publisher
            .publish(Clock {
                clock: Time::from_nanos(nanos),
            })
            .map_err(|e| NodeError::Dds(format!("cannot publish /clock: {e:?}")))?;
        self.next = (self.next + self.period).max(now);
        self.ticks += 1;
        self.last_ns = time_ns;
        Ok(())
    }
}

/// Sleeps until `until`, publishing the clock's ticks meanwhile (if there is one).
async fn sleep_ticking(until: Instant, clock: &mut Option<ClockOut>) -> Result<(), NodeError> {
    loop {
        let now = Instant::now();
        if let Some(c) = clock.as_mut() {
            c.tick(now)?;
        }
        if now >= until {
            return Ok(());
        }
        let wake = clock.as_ref().map_or(until, |c| c.next.min(until));
        tokio::time::sleep_until(wake).await;
    }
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
    let first_ns = bumps.first().map_or(0, |(t, _)| *t);
    let mut clock = match options.clock_hz {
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
            Some(ClockOut {
                publisher: node.create_publisher(&topic, Some(qos)).map_err(dds)?,
                topic: clock_topic.to_string(),
                ticks: 0,
                last_ns: first_ns,
                matched: false,
                period: Duration::from_secs_f64(1.0 / hz),
                next: Instant::now(),
                first_ns,
                rate: options.rate,
                start: None,
            })
        }
        None => None,
    };
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(spinner.spin());

    let deadline = Instant::now() + Duration::from_secs_f64(options.wait_for_subscriber_s);
    let matched = {
        let subscribed = publisher.wait_for_subscription(&node);
        tokio::pin!(subscribed);
        loop {
            // The clock holds at the first message's time while the player waits.
            let wake = clock.as_ref().map_or(deadline, |c| c.next.min(deadline));
            tokio::select! {
                _ = &mut subscribed => break true,
                _ = tokio::time::sleep_until(wake) => {
                    if Instant::now() >= deadline {
                        break false;
                    }
                    sleep_ticking(Instant::now(), &mut clock).await?;
                }
            }
        }
    };
    if matched && clock.is_some() {
        // A sim-time node must know the time before its first detection: wait (bounded)
        // until /clock has as many subscribers as the detections (each sim-time node reads
        // both; another clock reader must not end the wait for a node not matched yet), then
        // give them the held time for a few more ticks.
        let until = Instant::now() + CLOCK_MATCH_WAIT;
        let wanted = publisher.get_subscription_count(&node).max(1);
        while Instant::now() < until
            && clock
                .as_ref()
                .is_some_and(|c| c.publisher.get_subscription_count(&node) < wanted)
        {
            sleep_ticking(Instant::now() + Duration::from_millis(5), &mut clock).await?;
        }
        if let Some(c) = clock.as_mut() {
            c.matched = c.publisher.get_subscription_count(&node) > 0;
        }
        for _ in 0..CLOCK_LEAD_TICKS {
            let next = clock.as_ref().map_or_else(Instant::now, |c| c.next);
            sleep_ticking(next, &mut clock).await?;
        }
    }
    let t0 = Instant::now();
    if let Some(c) = clock.as_mut() {
        c.start = Some(t0);
    }
    let mut published = 0;
    for (log_ns, bump) in bumps {
        let offset_s = log_ns.saturating_sub(first_ns) as f64 * 1e-9 / options.rate;
        sleep_ticking(t0 + Duration::from_secs_f64(offset_s), &mut clock).await?;
        publisher
            .async_publish(bump.clone())
            .await
            .map_err(|e| NodeError::Dds(format!("cannot publish a SpeedBump: {e:?}")))?;
        published += 1;
    }
    sleep_ticking(
        Instant::now() + Duration::from_secs_f64(options.linger_s),
        &mut clock,
    )
    .await?;
    let clock = clock.map(|c| ClockReport {
        topic: c.topic,
        ticks: c.ticks,
        first_ns,
        last_ns: c.last_ns,
        matched: c.matched,
    });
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
