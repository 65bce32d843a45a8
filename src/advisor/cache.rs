//! The warm-start cache: solved bump fields, and the nearest ones as seeds for a new field.

use crate::model::{BumpShape, OperatingPoint, Road};
use std::collections::VecDeque;

/// One solved bump field kept for warm starts.
#[derive(Clone, Debug, PartialEq)]
pub struct CacheEntry {
    /// The field solved.
    pub road: Road,
    /// Its solution: the best point first, then the rest of the final population.
    pub points: Vec<OperatingPoint>,
}

/// Solved bump fields, oldest first, at most `capacity` of them.
#[derive(Clone, Debug, Default)]
pub struct WarmStartCache {
    entries: VecDeque<CacheEntry>,
    capacity: usize,
}

/// How far apart two fields of the same shape are for warm starts: the sum of |ln ratio| of
/// height, width and period (dimensionless; ratios, so that a 10 % change weighs the same at
/// any size, and the period so that a zero spacing is no singularity).
pub fn field_distance(a: &Road, b: &Road) -> f64 {
    let lr = |x: f64, y: f64| (x / y).ln().abs();
    lr(a.height_m, b.height_m) + lr(a.width_m, b.width_m) + lr(a.period_m(), b.period_m())
}

impl WarmStartCache {
    /// An empty cache holding at most `capacity` entries.
    pub fn new(capacity: usize) -> Self {
        Self {
            entries: VecDeque::new(),
            capacity,
        }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Changes the capacity, dropping the oldest entries beyond it.
    pub fn set_capacity(&mut self, capacity: usize) {
        self.capacity = capacity;
        while self.entries.len() > capacity {
            self.entries.pop_front();
        }
    }

    /// Adds a solution; an entry for the same field (same shape, same h, w, d, count) is
    /// replaced; the oldest entry goes when full.
    pub fn insert(&mut self, entry: CacheEntry) {
        if self.capacity == 0 || entry.points.is_empty() {
            return;
        }
        self.entries.retain(|e| {
            !(e.road.shape == entry.road.shape
                && e.road.count == entry.road.count
                && field_distance(&e.road, &entry.road) < 1e-9)
        });
        while self.entries.len() >= self.capacity {
            self.entries.pop_front();
        }
        self.entries.push_back(entry);
    }

    /// Up to `n` seeds for `road`: the points of the same-shape entries, nearest field first.
    pub fn seeds(&self, road: &Road, n: usize) -> Vec<OperatingPoint> {
        let mut near: Vec<(f64, &CacheEntry)> = self
            .entries
            .iter()
            .filter(|e| e.road.shape == road.shape)
            .map(|e| (field_distance(&e.road, road), e))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        near.iter()
            .flat_map(|(_, e)| e.points.iter().copied())
            .take(n)
            .collect()
    }

    /// The conservative point for `shape`: among the best points solved for that shape, the
    /// one with the lowest speed.
    pub fn lowest_optimum(&self, shape: BumpShape) -> Option<OperatingPoint> {
        self.entries
            .iter()
            .filter(|e| e.road.shape == shape)
            .filter_map(|e| e.points.first().copied())
            .min_by(|a, b| a.speed_mps.total_cmp(&b.speed_mps))
    }
}
