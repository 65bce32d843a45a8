//! The plain searches the immune algorithm is measured against: an exhaustive grid and
//! uniform random search, both over the same [`Bounds`].

use super::bounds::{point, Bounds};
use crate::model::OperatingPoint;
use crate::objective::{Evaluation, Objective};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The points of a regular grid with `per_axis` values on each axis, bounds included.
pub fn grid_points(bounds: &Bounds, per_axis: usize) -> Vec<OperatingPoint> {
    let axis = |i: usize| -> Vec<f64> {
        let r = bounds.ranges()[i];
        if per_axis < 2 {
            return vec![0.5 * (r.min + r.max)];
        }
        (0..per_axis)
            .map(|k| r.min + r.width() * k as f64 / (per_axis - 1) as f64)
            .collect()
    };
    let (v, f, r) = (axis(0), axis(1), axis(2));
    let mut out = Vec::with_capacity(v.len() * f.len() * r.len());
    for &a in &v {
        for &b in &f {
            for &c in &r {
                out.push(point([a, b, c]));
            }
        }
    }
    out
}

/// `count` points drawn uniformly inside the bounds from `seed`.
pub fn random_points(bounds: &Bounds, count: usize, seed: u64) -> Vec<OperatingPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let r = bounds.ranges();
    (0..count)
        .map(|_| point([0, 1, 2].map(|i| r[i].min + rng.gen::<f64>() * r[i].width())))
        .collect()
}

/// The best evaluation among `points` (evaluated in parallel), or None if none is valid.
pub fn best_of_points(objective: &Objective, points: &[OperatingPoint]) -> Option<Evaluation> {
    points
        .par_iter()
        .filter_map(|p| objective.evaluate(p).ok())
        .reduce_with(|a, b| {
            if b.affinity > a.affinity || (b.affinity == a.affinity && lexically_before(&b, &a)) {
                b
            } else {
                a
            }
        })
}

/// A fixed tie-break so that the parallel reduction is deterministic.
fn lexically_before(a: &Evaluation, b: &Evaluation) -> bool {
    let (p, q) = (a.point, b.point);
    (
        p.speed_mps,
        p.damping_front_ns_per_m,
        p.damping_rear_ns_per_m,
    ) < (
        q.speed_mps,
        q.damping_front_ns_per_m,
        q.damping_rear_ns_per_m,
    )
}
