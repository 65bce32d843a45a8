//! When and what to send a planner as an external speed limit (Autoware's `VelocityLimit`),
//! and when to clear it. Pure: the node feeds it the advisories it publishes and, on each
//! tick, where the car is relative to each tracked field ([`Advisor::approaches`]); it answers
//! with at most one [`LimitCommand`].
//!
//! A field's limit becomes active when the car, dead-reckoned from the latest detection, is
//! within the distance it needs to slow from its speed to the advised one at the comfortable
//! deceleration (plus a margin), and stays active until the rear axle has left the field (or
//! the track is dropped): a car that has slowed needs less distance, and letting the limit
//! lapse then would let the planner speed up again just before the bump. With several active
//! fields the lowest advised speed is the limit.
//!
//! A limit cannot say `feasible: false`. An advice known to break the comfort, tyre-load or
//! travel limits (its figures computed, `feasible` false) is the least-violating point of a
//! field where none meets them, which may be near the speed cap (a step-like bump); the limit
//! for it is at most the node's conservative speed (`node.fallback_speed_mps`) instead.
//!
//! [`Advisor::approaches`]: crate::advisor::Advisor::approaches

use crate::msgs::SpeedAdvisory;
use std::collections::BTreeMap;

/// Where the car is relative to one tracked field at the time asked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldApproach {
    /// The field's bump id.
    pub bump_id: u32,
    /// Front axle to the field, dead-reckoned from the latest detection (m, ≥ 0).
    pub distance_m: f64,
    /// The ego speed of the latest detection (m/s).
    pub ego_speed_mps: f64,
    /// The dead-reckoned rear axle has left the field.
    pub passed: bool,
}

/// What the limiter asks the node to publish.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LimitCommand {
    /// Publish this speed limit (m/s).
    Set {
        /// The limit (m/s).
        max_velocity_mps: f64,
    },
    /// Publish a clear command: no field limits the speed any more.
    Clear,
}

/// Distance needed to slow from `ego_speed_mps` to `target_speed_mps` at a constant
/// `deceleration_mps2` (m): (ego² − v²)/(2a), 0 when already at or below the target.
pub fn braking_distance_m(
    ego_speed_mps: f64,
    target_speed_mps: f64,
    deceleration_mps2: f64,
) -> f64 {
    let d = (ego_speed_mps * ego_speed_mps - target_speed_mps * target_speed_mps)
        / (2.0 * deceleration_mps2);
    if d.is_finite() {
        d.max(0.0)
    } else {
        // A zero or non-finite deceleration (refused by the parameters anyway): act at once.
        f64::INFINITY
    }
}

/// One advised field's state in the limiter.
#[derive(Clone, Copy, Debug, PartialEq)]
enum FieldLimit {
    /// Advice known, the car still farther than its braking distance.
    Waiting {
        /// The advised speed (m/s).
        speed_mps: f64,
    },
    /// The car is within the braking distance: the limit holds until the field is passed.
    Active {
        /// The advised speed (m/s).
        speed_mps: f64,
    },
}

/// What the planner has last been told.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Published {
    /// Nothing, or a clear command.
    Nothing,
    /// This limit (m/s).
    Limit(f64),
}

/// The decision state: advised speeds per field and what was last published. Every change
/// of state is made in [`VelocityLimiter::on_advisory`] and [`VelocityLimiter::update`].
#[derive(Clone, Debug)]
pub struct VelocityLimiter {
    fields: BTreeMap<u32, FieldLimit>,
    published: Published,
}

impl Default for VelocityLimiter {
    fn default() -> Self {
        Self::new()
    }
}

impl VelocityLimiter {
    /// A limiter that has published nothing.
    pub fn new() -> Self {
        Self {
            fields: BTreeMap::new(),
            published: Published::Nothing,
        }
    }

    /// Takes an advisory as published: OPTIMAL, PROVISIONAL and FALLBACK advice with a
    /// positive finite speed (m/s) sets the field's limit (an active limit stays active at
    /// the new speed); REJECTED and unusable speeds are ignored. The limit is the advised
    /// speed, or for an advice known to be infeasible at most `infeasible_speed_mps` (m/s).
    pub fn on_advisory(&mut self, advisory: &SpeedAdvisory, infeasible_speed_mps: f64) {
        let usable = matches!(
            advisory.status,
            SpeedAdvisory::STATUS_OPTIMAL
                | SpeedAdvisory::STATUS_PROVISIONAL
                | SpeedAdvisory::STATUS_FALLBACK
        ) && advisory.speed.is_finite()
            && advisory.speed > 0.0;
        if !usable {
            return;
        }
        let speed_mps = if advisory.metrics_computed && !advisory.feasible {
            advisory.speed.min(infeasible_speed_mps)
        } else {
            advisory.speed
        };
        let next = match self.fields.get(&advisory.bump_id) {
            Some(FieldLimit::Active { .. }) => FieldLimit::Active { speed_mps },
            _ => FieldLimit::Waiting { speed_mps },
        };
        self.fields.insert(advisory.bump_id, next);
    }

    /// At one instant, given every tracked field's approach: activates the fields the car
    /// is within braking distance (at `deceleration_mps2`, plus `margin_m`) of, forgets the
    /// passed and untracked ones, and says what to publish, if anything changed.
    pub fn update(
        &mut self,
        approaches: &[FieldApproach],
        deceleration_mps2: f64,
        margin_m: f64,
    ) -> Option<LimitCommand> {
        let by_id: BTreeMap<u32, &FieldApproach> =
            approaches.iter().map(|a| (a.bump_id, a)).collect();
        self.fields
            .retain(|id, _| by_id.get(id).is_some_and(|a| !a.passed));
        for (id, field) in self.fields.iter_mut() {
            if let (FieldLimit::Waiting { speed_mps }, Some(a)) = (*field, by_id.get(id)) {
                let needed_m = braking_distance_m(a.ego_speed_mps, speed_mps, deceleration_mps2);
                if a.distance_m <= needed_m + margin_m {
                    *field = FieldLimit::Active { speed_mps };
                }
            }
        }
        let lowest = self
            .fields
            .values()
            .filter_map(|f| match f {
                FieldLimit::Active { speed_mps } => Some(*speed_mps),
                FieldLimit::Waiting { .. } => None,
            })
            .min_by(f64::total_cmp);
        match (lowest, self.published) {
            (Some(v), Published::Limit(p)) if v == p => None,
            (Some(v), _) => {
                self.published = Published::Limit(v);
                Some(LimitCommand::Set {
                    max_velocity_mps: v,
                })
            }
            (None, Published::Limit(_)) => {
                self.published = Published::Nothing;
                Some(LimitCommand::Clear)
            }
            (None, Published::Nothing) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn advice(id: u32, status: u8, speed: f64) -> SpeedAdvisory {
        SpeedAdvisory {
            bump_id: id,
            status,
            speed,
            ..SpeedAdvisory::default()
        }
    }

    /// The infeasible speed for advice built by [`advice`], which has no figures: a limit of
    /// 0.1 m/s would show the rule applied where it must not be.
    const NO_FIGURES: f64 = 0.1;

    fn at(id: u32, distance_m: f64, ego_speed_mps: f64) -> FieldApproach {
        FieldApproach {
            bump_id: id,
            distance_m,
            ego_speed_mps,
            passed: false,
        }
    }

    #[test]
    fn braking_distance_is_the_constant_deceleration_one() {
        // 10 m/s to 4 m/s at 2 m/s²: (100 - 16) / 4 = 21 m.
        assert_eq!(braking_distance_m(10.0, 4.0, 2.0), 21.0);
        assert_eq!(braking_distance_m(3.0, 4.0, 2.0), 0.0);
        assert_eq!(braking_distance_m(10.0, 4.0, 0.0), f64::INFINITY);
    }

    #[test]
    fn publishes_when_within_braking_distance_and_clears_when_passed() {
        let mut l = VelocityLimiter::new();
        l.on_advisory(&advice(1, SpeedAdvisory::STATUS_OPTIMAL, 4.0), NO_FIGURES);
        // Braking distance 21 m, margin 2 m: 30 m and 23.5 m out, nothing yet.
        assert_eq!(l.update(&[at(1, 30.0, 10.0)], 2.0, 2.0), None);
        assert_eq!(l.update(&[at(1, 23.5, 10.0)], 2.0, 2.0), None);
        assert_eq!(
            l.update(&[at(1, 22.9, 10.0)], 2.0, 2.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 4.0
            })
        );
        // Unchanged: said once.
        assert_eq!(l.update(&[at(1, 20.0, 10.0)], 2.0, 2.0), None);
        // Slowed down far from the field: still limited (latched until passed).
        assert_eq!(l.update(&[at(1, 15.0, 4.0)], 2.0, 2.0), None);
        let passed = FieldApproach {
            passed: true,
            ..at(1, 0.0, 4.0)
        };
        assert_eq!(l.update(&[passed], 2.0, 2.0), Some(LimitCommand::Clear));
        assert_eq!(l.update(&[passed], 2.0, 2.0), None);
    }

    #[test]
    fn lowest_active_field_wins_and_a_waiting_one_does_not_count() {
        let mut l = VelocityLimiter::new();
        l.on_advisory(
            &advice(1, SpeedAdvisory::STATUS_PROVISIONAL, 5.0),
            NO_FIGURES,
        );
        l.on_advisory(&advice(2, SpeedAdvisory::STATUS_FALLBACK, 2.5), NO_FIGURES);
        l.on_advisory(&advice(3, SpeedAdvisory::STATUS_OPTIMAL, 1.5), NO_FIGURES);
        // 1 and 2 within reach, 3 far away.
        let near = [at(1, 5.0, 8.0), at(2, 10.0, 8.0), at(3, 500.0, 8.0)];
        assert_eq!(
            l.update(&near, 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 2.5
            })
        );
        // Field 2 passed: field 1's limit.
        let later = [
            at(1, 1.0, 8.0),
            FieldApproach {
                passed: true,
                ..at(2, 0.0, 8.0)
            },
            at(3, 490.0, 8.0),
        ];
        assert_eq!(
            l.update(&later, 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 5.0
            })
        );
        // New advice for an active field applies at once.
        l.on_advisory(&advice(1, SpeedAdvisory::STATUS_OPTIMAL, 4.5), NO_FIGURES);
        assert_eq!(
            l.update(&later, 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 4.5
            })
        );
    }

    #[test]
    fn rejected_and_unusable_advice_and_dropped_tracks() {
        let mut l = VelocityLimiter::new();
        l.on_advisory(&advice(1, SpeedAdvisory::STATUS_REJECTED, 3.0), NO_FIGURES);
        l.on_advisory(
            &advice(2, SpeedAdvisory::STATUS_OPTIMAL, f64::NAN),
            NO_FIGURES,
        );
        l.on_advisory(&advice(3, SpeedAdvisory::STATUS_OPTIMAL, 0.0), NO_FIGURES);
        let all = [at(1, 0.0, 5.0), at(2, 0.0, 5.0), at(3, 0.0, 5.0)];
        assert_eq!(l.update(&all, 2.0, 0.0), None);
        // An advised field whose track is dropped (expired) is forgotten: its limit clears.
        l.on_advisory(&advice(4, SpeedAdvisory::STATUS_OPTIMAL, 3.0), NO_FIGURES);
        assert_eq!(
            l.update(&[at(4, 0.0, 5.0)], 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 3.0
            })
        );
        assert_eq!(l.update(&[], 2.0, 0.0), Some(LimitCommand::Clear));
        // Advice without a tracked approach never publishes.
        l.on_advisory(&advice(5, SpeedAdvisory::STATUS_OPTIMAL, 3.0), NO_FIGURES);
        assert_eq!(l.update(&[], 2.0, 0.0), None);
    }

    #[test]
    fn an_infeasible_advice_is_limited_to_the_conservative_speed() {
        let computed = |id, speed, feasible| SpeedAdvisory {
            metrics_computed: true,
            feasible,
            ..advice(id, SpeedAdvisory::STATUS_OPTIMAL, speed)
        };
        let mut l = VelocityLimiter::new();
        // A step-like bump: no point meets the limits, the least-violating one is fast.
        l.on_advisory(&computed(1, 13.9, false), 2.78);
        assert_eq!(
            l.update(&[at(1, 5.0, 14.0)], 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 2.78
            })
        );
        // A slower infeasible advice keeps its own speed.
        l.on_advisory(&computed(1, 1.0, false), 2.78);
        assert_eq!(
            l.update(&[at(1, 4.0, 14.0)], 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 1.0
            })
        );
        // A feasible advice (the search found one after all) is the limit as advised.
        l.on_advisory(&computed(1, 9.4, true), 2.78);
        assert_eq!(
            l.update(&[at(1, 3.0, 14.0)], 2.0, 0.0),
            Some(LimitCommand::Set {
                max_velocity_mps: 9.4
            })
        );
    }
}
