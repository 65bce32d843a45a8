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

/// Seconds per value of `$step` (a square root of every lane), timed on `iterations` rounds of
/// `CHAINS` dependent chains x ← step(x + 1) of `$lanes`-lane vectors, each chain's result
/// checked: √(x + 1) converges to the golden ratio, so the values stay normal, and distinct
/// starts with every result read mean no chain can be merged or dropped.
macro_rules! per_value_s {
    ($iterations:expr, $lanes:literal, $set1:ident, $add:ident, $storeu:ident, $step:path) => {{
        let one = $set1(1.0);
        let mut x: [_; CHAINS] = std::array::from_fn(|i| $set1(2.0 + i as f64));
        let start = now_s();
        for _ in 0..$iterations {
            for xi in &mut x {
                *xi = $step($add(*xi, one));
            }
        }
        let elapsed = now_s() - start;
        for xi in x {
            let mut lanes = [0.0; $lanes];
            $storeu(lanes.as_mut_ptr(), xi);
            assert!(lanes
                .iter()
                .all(|v| (v - 1.618_033_988_749_895).abs() < 1e-9));
        }
        elapsed / ($iterations * CHAINS * $lanes) as f64
    }};
}

/// Seconds per square root (one f64 value) of 4-lane `vsqrtpd`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn vsqrtpd_s_per_value(iterations: usize) -> f64 {
    use std::arch::x86_64::*;
    per_value_s!(
        iterations,
        4,
        _mm256_set1_pd,
        _mm256_add_pd,
        _mm256_storeu_pd,
        _mm256_sqrt_pd
    )
}

/// The same with 8-lane AVX-512 `vsqrtpd` (the batch path has no AVX-512 kernel: this row says
/// what its square roots would cost).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn vsqrtpd_512_s_per_value(iterations: usize) -> f64 {
    use std::arch::x86_64::*;
    per_value_s!(
        iterations,
        8,
        _mm512_set1_pd,
        _mm512_add_pd,
        _mm512_storeu_pd,
        _mm512_sqrt_pd
    )
}

/// The candidate for AVX-512 machines: a square root from `vrsqrt14pd` (14 bits), two
/// Goldschmidt steps and a final Newton step (8 lanes; for 0 and positive normal inputs away
/// from the ends of the exponent range, where `s·u±` would underflow or `x` overflow). With
/// `ROUNDED` it is then rounded exactly as `vsqrtpd` rounds, by testing its two neighbours:
/// exact, so a kernel could use it without changing a result. Without, it is the last step's
/// result as it comes. The rows say whether either would be faster.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn newton_sqrt_512<const ROUNDED: bool>(
    x: std::arch::x86_64::__m512d,
) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let half = _mm512_set1_pd(0.5);
    let y = _mm512_rsqrt14_pd(x);
    // g → √x and h → 1/(2√x), each step squaring the relative error (2^-14, 2^-28, 2^-56).
    let (mut g, mut h) = (_mm512_mul_pd(x, y), _mm512_mul_pd(half, y));
    for _ in 0..2 {
        let r = _mm512_fnmadd_pd(g, h, half);
        g = _mm512_fmadd_pd(g, r, g);
        h = _mm512_fmadd_pd(h, r, h);
    }
    let s = _mm512_fmadd_pd(_mm512_fnmadd_pd(g, g, x), h, g);
    let zero = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(x, _mm512_setzero_pd());
    if !ROUNDED {
        // Markstein's last step alone: it matched `f64::sqrt` on every input of
        // `check_newton_sqrt_512`, but nothing here proves it always does.
        return _mm512_mask_blend_pd(zero, s, x);
    }
    // s is within an ulp of √x. With r = x − s² (exact under FMA) and u⁺, u⁻ the gaps to s's
    // neighbours, s is the rounded √x iff −s·u⁻ < r ≤ s·u⁺ (r, s·u± are multiples of u±²,
    // and √x is never a midpoint); otherwise the neighbour on r's side is.
    let bits = _mm512_castpd_si512(s);
    let one = _mm512_set1_epi64(1);
    let up = _mm512_castsi512_pd(_mm512_add_epi64(bits, one));
    let down = _mm512_castsi512_pd(_mm512_sub_epi64(bits, one));
    let r = _mm512_fnmadd_pd(s, s, x);
    let above = _mm512_mul_pd(s, _mm512_sub_pd(up, s));
    let below = _mm512_mul_pd(s, _mm512_sub_pd(down, s));
    let s = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(r, above), s, up);
    let s = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_LE_OQ>(r, below), s, down);
    // √0 = 0 (the reciprocal square root of 0 is infinite).
    _mm512_mask_blend_pd(zero, s, x)
}

/// Checks [`newton_sqrt_512`] bit for bit against `f64::sqrt` on about 2^20 inputs:
/// spring-sized ones, squares and squared midpoints with their neighbours, and 0.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn check_newton_sqrt_512<const ROUNDED: bool>() {
    use std::arch::x86_64::*;
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut inputs = vec![0.0];
    while inputs.len() < 1 << 20 {
        // Any mantissa, exponents from 2^-60 to 2^60: far wider than a deflection in metres.
        let x = f64::from_bits(((1023 - 60 + next() % 120) << 52) | (next() >> 12));
        // x², and the square of the midpoint between x and its upper neighbour: the inputs
        // whose roots lie nearest a rounding boundary, where a step of rounding can go wrong.
        let midpoint = x + (f64::from_bits(x.to_bits() + 1) - x) * 0.5;
        for square in [x * x, midpoint * midpoint] {
            for d in [-1i64, 0, 1] {
                inputs.push(f64::from_bits(square.to_bits().wrapping_add_signed(d)));
            }
        }
        inputs.push(x);
    }
    for chunk in inputs.chunks_exact(8) {
        let mut lanes = [0.0; 8];
        _mm512_storeu_pd(
            lanes.as_mut_ptr(),
            newton_sqrt_512::<ROUNDED>(_mm512_loadu_pd(chunk.as_ptr())),
        );
        for (x, s) in chunk.iter().zip(lanes) {
            assert_eq!(s.to_bits(), x.sqrt().to_bits(), "√{x:e}");
        }
    }
}

/// Seconds per square root of [`newton_sqrt_512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn newton_sqrt_512_s_per_value<const ROUNDED: bool>(iterations: usize) -> f64 {
    use std::arch::x86_64::*;
    per_value_s!(
        iterations,
        8,
        _mm512_set1_pd,
        _mm512_add_pd,
        _mm512_storeu_pd,
        newton_sqrt_512::<ROUNDED>
    )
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
    // A row per square root: the median of `repeats` timings of `s_per_value`.
    let row = |name: &str, s_per_value: &dyn Fn() -> f64| {
        let s_per_value = median((0..repeats).map(|_| s_per_value()).collect());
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
        row(name, &|| sse2_s_per_value(iterations, packed));
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present (checked above).
        row("AVX2 `vsqrtpd` (4 lanes)", &|| unsafe {
            vsqrtpd_s_per_value(iterations)
        });
    }
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx512f") {
        // SAFETY (these three): AVX-512 F is present (checked above).
        row("AVX-512 `vsqrtpd` (8 lanes)", &|| unsafe {
            vsqrtpd_512_s_per_value(iterations)
        });
        unsafe { check_newton_sqrt_512::<true>() };
        row(
            "AVX-512 `vrsqrt14pd` + Newton, rounded exactly (8 lanes)",
            &|| unsafe { newton_sqrt_512_s_per_value::<true>(iterations) },
        );
        unsafe { check_newton_sqrt_512::<false>() };
        row(
            "the same without the neighbour test (not proven exact)",
            &|| unsafe { newton_sqrt_512_s_per_value::<false>(iterations) },
        );
    }
}
