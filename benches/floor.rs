//! What the square roots alone cost on this processor: the throughput floor of the exact
//! batch step. Each RK4 step of one antibody takes 24 exact square roots (Table 2's
//! x^(5/4) = x·√√x for both tyres and x^(3/2) = x·√x for both springs, in each of four
//! derivative evaluations; docs/model.md), so no exact kernel that computes them with the
//! processor's square-root instruction can run an antibody-step faster than 24 of them.
//! `cargo bench --bench floor` (one core, thread CPU time, median of `BENCH_REPEATS`).

mod common;

use common::{median, now_s};

/// Square roots per antibody-step of the batch kernel (see the module doc).
const SQRTS_PER_ANTIBODY_STEP: f64 = 24.0;
/// Independent dependency chains, enough to keep the square-root unit busy (its latency is
/// a few times its issue interval).
const CHAINS: usize = 12;

/// Seconds per square root (one f64 value), measured on `iterations` rounds of `CHAINS`
/// 4-lane `vsqrtpd` each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn vsqrtpd_s_per_value(iterations: usize) -> f64 {
    use std::arch::x86_64::*;
    let one = _mm256_set1_pd(1.0);
    // Distinct starts, and every chain's result read: none of them can be merged or dropped.
    let mut x: [__m256d; CHAINS] = std::array::from_fn(|i| _mm256_set1_pd(2.0 + i as f64));
    let start = now_s();
    for _ in 0..iterations {
        for xi in &mut x {
            // √(x + 1) converges to the golden ratio: the values stay normal.
            *xi = _mm256_sqrt_pd(_mm256_add_pd(*xi, one));
        }
    }
    let elapsed = now_s() - start;
    for xi in x {
        let mut lanes = [0.0; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), xi);
        assert!(lanes
            .iter()
            .all(|v| (v - 1.618_033_988_749_895).abs() < 1e-9));
    }
    elapsed / (iterations * CHAINS * 4) as f64
}

/// The same with scalar `sqrtsd` (one value per instruction, what the core path uses), and
/// with 2-lane SSE2 `sqrtpd`.
#[cfg(target_arch = "x86_64")]
fn sse2_s_per_value(iterations: usize, packed: bool) -> f64 {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of x86_64.
    unsafe {
        let one = _mm_set1_pd(1.0);
        let mut x: [__m128d; CHAINS] = std::array::from_fn(|i| _mm_set1_pd(2.0 + i as f64));
        let start = now_s();
        for _ in 0..iterations {
            for xi in &mut x {
                let y = _mm_add_pd(*xi, one);
                *xi = if packed {
                    _mm_sqrt_pd(y)
                } else {
                    _mm_sqrt_sd(y, y)
                };
            }
        }
        let elapsed = now_s() - start;
        for xi in x {
            let mut lanes = [0.0; 2];
            _mm_storeu_pd(lanes.as_mut_ptr(), xi);
            assert!((lanes[0] - 1.618_033_988_749_895).abs() < 1e-9);
        }
        elapsed / (iterations * CHAINS * if packed { 2 } else { 1 }) as f64
    }
}

fn main() {
    let repeats: usize = std::env::var("BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let iterations = 2_000_000;
    println!(
        "| square root | ns per value | floor, ns per antibody-step (x24) | floor, s per 10^9 antibody-steps on 2 cores |"
    );
    println!("|---|---|---|---|");
    let row = |name: &str, s_per_value: f64| {
        let step_s = s_per_value * SQRTS_PER_ANTIBODY_STEP;
        println!(
            "| {name} | {:.2} | {:.1} | {:.1} |",
            s_per_value * 1e9,
            step_s * 1e9,
            step_s * 1e9 / 2.0
        );
    };
    #[cfg(target_arch = "x86_64")]
    for (name, packed) in [
        ("scalar `sqrtsd`", false),
        ("SSE2 `sqrtpd` (2 lanes)", true),
    ] {
        let s = median(
            (0..repeats)
                .map(|_| sse2_s_per_value(iterations, packed))
                .collect(),
        );
        row(name, s);
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present (checked above).
        let avx2 = median(
            (0..repeats)
                .map(|_| unsafe { vsqrtpd_s_per_value(iterations) })
                .collect(),
        );
        row("AVX2 `vsqrtpd` (4 lanes)", avx2);
    }
}
