//! The node's two times: ROS time for message stamps, and the advisor's elapsed seconds.
//!
//! ROS time is the node's clock as rclcpp has it: the system clock, or with the built-in
//! parameter `use_sim_time` true, the latest time on `/clock` (`rosgraph_msgs/msg/Clock`, as a
//! simulator or `ros2 bag play --clock` publishes it; zero until the first one arrives).
//!
//! The advisor dead-reckons the car and times its budgets on one clock that only moves
//! forward ([`Elapsed`]): the monotonic clock, or with `use_sim_time` the simulated one, so
//! that a paused or faster-played bag moves the car as it moves the rest of the stack. A
//! simulated clock that jumps back (a looped bag), has not started, or a switch of
//! `use_sim_time` at run time passes no time; the advisor's time goes on from where it was.

use crate::msgs::Time;
use ros2_client::NodeClock;
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

/// Which clock a reading comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The monotonic clock (ns since the node started).
    Steady,
    /// The simulated clock of `/clock` (ns since the epoch).
    Simulated,
}

/// A clock that only moves forward, driven by readings of clocks that may pause, jump back or
/// be switched: time passes only between two consecutive readings of the same running clock,
/// forward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Elapsed {
    /// The previous reading: its clock and time (ns); None before the first, or after a
    /// reading of a simulated clock that had not started.
    last: Option<(Source, i64)>,
    /// Time passed (ns).
    elapsed_ns: i64,
}

impl Elapsed {
    /// Takes a reading of `source` (ns; None: the simulated clock has not started) and returns
    /// the time passed since the first reading (s).
    pub fn advance(&mut self, source: Source, reading_ns: Option<i64>) -> f64 {
        match (self.last, reading_ns) {
            (Some((last_source, last_ns)), Some(now_ns))
                if last_source == source && now_ns >= last_ns =>
            {
                self.elapsed_ns = self.elapsed_ns.saturating_add(now_ns - last_ns);
            }
            // A first reading, a switch of clock or a jump back: a new baseline.
            _ => {}
        }
        self.last = reading_ns.map(|ns| (source, ns));
        self.elapsed_s()
    }

    /// The time passed (s).
    pub fn elapsed_s(&self) -> f64 {
        self.elapsed_ns as f64 * 1e-9
    }
}

/// The node's clock, shared by the DDS side and the workers.
pub struct Clock {
    /// Origin of the steady readings.
    origin: Instant,
    /// The ROS node's clock, once the node exists (before: the system clock, steady time).
    ros: OnceLock<NodeClock>,
    elapsed: Mutex<Elapsed>,
}

impl Default for Clock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock {
    /// A clock on the system and monotonic clocks until [`Clock::attach`].
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
            ros: OnceLock::new(),
            elapsed: Mutex::new(Elapsed::default()),
        }
    }

    /// Follows `node`'s clock (and its `use_sim_time`) from now on; a second call is ignored.
    pub fn attach(&self, node: NodeClock) {
        let _ = self.ros.set(node);
    }

    /// Whether ROS time is the simulated clock now (the node's `use_sim_time`; false before
    /// [`Clock::attach`]).
    pub fn is_simulated(&self) -> bool {
        self.ros.get().is_some_and(NodeClock::is_simulated)
    }

    /// ROS time now, as a message stamp.
    pub fn stamp(&self) -> Time {
        match self.ros.get() {
            Some(clock) => Time::from_nanos(clock.now().to_nanos()),
            None => Time::from_unix_ns(unix_ns()),
        }
    }

    /// The advisor's time now (s since the node started, on the running clock).
    pub fn now_s(&self) -> f64 {
        // Read under the lock, so that readings from two threads are taken in order.
        let mut elapsed = self.elapsed.lock().unwrap_or_else(|p| p.into_inner());
        match self.ros.get() {
            Some(clock) if clock.is_simulated() => {
                let ns = clock.now().to_nanos();
                elapsed.advance(Source::Simulated, (ns != 0).then_some(ns))
            }
            _ => {
                let ns = i64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(i64::MAX);
                elapsed.advance(Source::Steady, Some(ns))
            }
        }
    }
}

/// The system clock (ns since the Unix epoch): the run log's log times, and ROS time before
/// the node exists.
pub fn unix_ns() -> u64 {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    u64::try_from(since.as_nanos()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn time_passes_between_forward_readings_of_one_clock() {
        let mut e = Elapsed::default();
        assert_eq!(e.advance(Source::Steady, Some(5 * S)), 0.0);
        assert_eq!(e.advance(Source::Steady, Some(7 * S)), 2.0);
        assert_eq!(e.advance(Source::Steady, Some(7 * S)), 2.0);
        assert_eq!(e.advance(Source::Steady, Some(8 * S)), 3.0);
    }

    #[test]
    fn a_paused_simulation_passes_no_time_and_a_fast_one_more() {
        let mut e = Elapsed::default();
        e.advance(Source::Simulated, Some(1000 * S));
        for _ in 0..5 {
            assert_eq!(e.advance(Source::Simulated, Some(1000 * S)), 0.0);
        }
        // Played at twice the rate: whatever /clock says has passed.
        assert_eq!(e.advance(Source::Simulated, Some(1004 * S)), 4.0);
    }

    #[test]
    fn a_jump_back_passes_no_time_and_time_goes_on_from_there() {
        let mut e = Elapsed::default();
        e.advance(Source::Simulated, Some(1000 * S));
        e.advance(Source::Simulated, Some(1010 * S));
        // A looped bag starts again at 1000 s.
        assert_eq!(e.advance(Source::Simulated, Some(1000 * S)), 10.0);
        assert_eq!(e.advance(Source::Simulated, Some(1001 * S)), 11.0);
    }

    #[test]
    fn a_simulated_clock_that_has_not_started_passes_no_time() {
        let mut e = Elapsed::default();
        e.advance(Source::Steady, Some(S));
        e.advance(Source::Steady, Some(3 * S));
        // use_sim_time switched on, no /clock yet: time stands still ...
        assert_eq!(e.advance(Source::Simulated, None), 2.0);
        assert_eq!(e.advance(Source::Simulated, None), 2.0);
        // ... and the first /clock time is a baseline, not a jump from zero.
        assert_eq!(e.advance(Source::Simulated, Some(1_700_000_000 * S)), 2.0);
        assert_eq!(
            e.advance(Source::Simulated, Some(1_700_000_000 * S + S / 2)),
            2.5
        );
    }

    #[test]
    fn a_switch_of_clock_is_a_new_baseline() {
        let mut e = Elapsed::default();
        e.advance(Source::Simulated, Some(1000 * S));
        e.advance(Source::Simulated, Some(1001 * S));
        // Back to the steady clock, whose readings are far smaller: no jump either way.
        assert_eq!(e.advance(Source::Steady, Some(50 * S)), 1.0);
        assert_eq!(e.advance(Source::Steady, Some(51 * S)), 2.0);
        assert_eq!(e.advance(Source::Simulated, Some(1001 * S)), 2.0);
        // Steady again after a simulated stretch: the steady time meanwhile does not count.
        assert_eq!(e.advance(Source::Steady, Some(60 * S)), 2.0);
    }

    #[test]
    fn before_attaching_the_clock_is_steady_and_stamps_are_system_time() {
        let c = Clock::new();
        let a = c.now_s();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let b = c.now_s();
        assert!(b - a >= 0.019, "{a} {b}");
        let stamp = c.stamp().as_secs_f64();
        let system = unix_ns() as f64 * 1e-9;
        assert!((system - stamp).abs() < 1.0, "{stamp} {system}");
    }
}
