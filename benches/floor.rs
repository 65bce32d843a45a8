//! What the square roots alone cost on this processor: the throughput floor of the exact
//! batch step. Each RK4 step of one antibody takes 24 exact square roots (Table 2's
//! x^(5/4) = x·√√x for both tyres and x^(3/2) = x·√x for both springs, in each of four
//! derivative evaluations; docs/model.md), so no exact kernel that computes them with the
//! processor's square-root instruction can run an antibody-step faster than 24 of them.
//! `cargo bench --bench floor` (one core, thread CPU time, median of `BENCH_REPEATS`).

mod common;

use common::{median, now_s, repeats};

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
/// result as it comes, which is also exact on 2^-900..2^902 by the argument in BENCHMARKS.md
/// (session 10: the last step's error is below 54·2^-106 relative, so only inputs with
/// |j| ≤ 54 in [`hardest_sqrt_inputs`] could round wrong, and the check tries every input with
/// |j| ≤ 1024 in every binade pair there); a sketch, not a machine-checked proof. The rows
/// say whether either would be faster. `SKEWED` spoils it near midpoints only, to show that
/// the check can fail.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn newton_sqrt_512<const ROUNDED: bool, const SKEWED: bool>(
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
    if SKEWED {
        // 1/(2√x) off by 2^-44: a result wrong only within about 2^-44 ulp of a midpoint.
        h = _mm512_mul_pd(h, _mm512_set1_pd(1.0 + 2f64.powi(-44)));
    }
    let s = _mm512_fmadd_pd(_mm512_fnmadd_pd(g, g, x), h, g);
    let zero = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(x, _mm512_setzero_pd());
    if !ROUNDED {
        // Markstein's last step alone; the bench counts the check's inputs on which it
        // differs from `f64::sqrt`.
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

/// The inputs [`newton_sqrt_512`] is checked on: about 2^20 spring-sized ones, squares and
/// squared midpoints with their neighbours, and 0; then the [`hardest_sqrt_inputs`] in every
/// binade pair from 2^-900 to 2^902.
fn sqrt_check_inputs() -> (Vec<f64>, Vec<f64>) {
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
        // x², and the square of the midpoint between x and its upper neighbour (its root lies
        // within about a quarter of an ulp of that midpoint).
        let midpoint = x + (f64::from_bits(x.to_bits() + 1) - x) * 0.5;
        for square in [x * x, midpoint * midpoint] {
            for d in [-1i64, 0, 1] {
                inputs.push(f64::from_bits(square.to_bits().wrapping_add_signed(d)));
            }
        }
        inputs.push(x);
    }
    // Scaling by 4^k is exact and scales a root by 2^k: as near a midpoint as before.
    let hardest = hardest_sqrt_inputs(HARDEST_J)
        .into_iter()
        .flat_map(|x| (-HARDEST_SCALE..=HARDEST_SCALE).map(move |k| x * 4f64.powi(k)))
        .collect();
    (inputs, hardest)
}

/// The hardest inputs are checked scaled by 4^k for |k| ≤ this.
const HARDEST_SCALE: i32 = 450;

/// |j| of the [`hardest_sqrt_inputs`] checked.
const HARDEST_J: i64 = 1024;

/// The doubles whose square roots lie nearest a rounding boundary: for each even j with
/// |j| ≤ `max_j`, every x in [1, 4) with x = m² + (j − 1/4)·2^-104 for a midpoint
/// m = (M + 1/2)·2^-52 between two doubles in [1, 2). Their roots lie |j − 1/4|·2^-52/(√x + m)
/// ulp from m (2^-54 to 2^-53 times |j − 1/4|), and every double in [1, 4) has such an even j:
/// these are all whose roots lie that near a midpoint. x is a double when
/// M(M + 1) ≡ −j modulo 2^52 (x < 2) or 2^53 (x ≥ 2); M is found bit by bit (Hensel's
/// lemma: the derivative 2M + 1 is odd), two residues per j.
fn hardest_sqrt_inputs(max_j: i64) -> Vec<f64> {
    let mut inputs = Vec::new();
    // x = N·2^-52 on [1, 2), N·2^-51 on [2, 4), with 2^52 ≤ N < 2^53.
    for (k, scale) in [(52u32, 2f64.powi(-52)), (53, 2f64.powi(-51))] {
        let modulus = 1u128 << k;
        for j in (-max_j..=max_j).filter(|j| j % 2 == 0) {
            let c = (-i128::from(j)).rem_euclid(modulus as i128) as u128;
            for mut m in [0u128, 1] {
                // m(m + 1) ≡ c modulo 2^i, lifted to modulo 2^(i+1).
                for i in 1..k {
                    if !(m * m + m + modulus - c).is_multiple_of(2 << i) {
                        m += 1 << i;
                    }
                }
                let big_m = if k == 52 { m + (1 << 52) } else { m };
                if !(1u128 << 52..1 << 53).contains(&big_m) {
                    continue;
                }
                let numerator = (big_m * (big_m + 1)) as i128 + i128::from(j);
                assert_eq!(numerator % modulus as i128, 0, "M(M+1) + j, j = {j}");
                let n = (numerator >> k) as u64;
                if !(1u64 << 52..1 << 53).contains(&n) {
                    continue;
                }
                let x = n as f64 * scale;
                // Its root is one of the midpoint's two neighbours.
                let root = x.sqrt() / 2f64.powi(-52);
                assert!(root == big_m as f64 || root == (big_m + 1) as f64, "√{x:e}");
                inputs.push(x);
            }
        }
    }
    inputs
}

/// The `inputs` on which [`newton_sqrt_512`] differs from `f64::sqrt`, bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn newton_sqrt_512_mismatches<const ROUNDED: bool, const SKEWED: bool>(
    inputs: &[f64],
) -> Vec<f64> {
    use std::arch::x86_64::*;
    let mut wrong = Vec::new();
    for chunk in inputs.chunks(8) {
        let mut lanes = [0.0; 8];
        lanes[..chunk.len()].copy_from_slice(chunk);
        _mm512_storeu_pd(
            lanes.as_mut_ptr(),
            newton_sqrt_512::<ROUNDED, SKEWED>(_mm512_loadu_pd(lanes.as_ptr())),
        );
        for (x, s) in chunk.iter().zip(lanes) {
            if s.to_bits() != x.sqrt().to_bits() {
                wrong.push(*x);
            }
        }
    }
    wrong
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
        newton_sqrt_512::<ROUNDED, false>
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
    let repeats = repeats(9);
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
        let (general, hardest) = sqrt_check_inputs();
        let wrong = |f: unsafe fn(&[f64]) -> Vec<f64>| {
            // SAFETY: AVX-512 F is present (checked above).
            [&general, &hardest].map(|inputs| unsafe { f(inputs) })
        };
        let rounded_wrong = wrong(newton_sqrt_512_mismatches::<true, false>);
        assert!(
            rounded_wrong.iter().all(Vec::is_empty),
            "rounded Newton square root wrong at {rounded_wrong:?}"
        );
        row(
            "AVX-512 `vrsqrt14pd` + Newton, rounded exactly (8 lanes)",
            &|| unsafe { newton_sqrt_512_s_per_value::<true>(iterations) },
        );
        let unrounded_wrong = wrong(newton_sqrt_512_mismatches::<false, false>);
        row("the same without the neighbour test", &|| unsafe {
            newton_sqrt_512_s_per_value::<false>(iterations)
        });
        let skewed_wrong = wrong(newton_sqrt_512_mismatches::<false, true>);
        assert!(
            !skewed_wrong[1].is_empty(),
            "the hardest inputs must catch a square root that is wrong only near midpoints"
        );
        let [general_n, hardest_n] = [general.len(), hardest.len()];
        // Each of the hardest in [1, 4) is checked once per binade pair.
        let scales = (2 * HARDEST_SCALE + 1) as usize;
        let counts = |w: &[Vec<f64>; 2]| {
            format!(
                "{} of the {general_n} general inputs and {} of the {hardest_n} hardest",
                w[0].len(),
                w[1].len()
            )
        };
        println!(
            "\nChecked bit for bit against `f64::sqrt`: {general_n} general inputs, and the {} \
             hardest in [1, 4) (|j| ≤ {HARDEST_J}) in each of {scales} binade pairs. Differ: rounded \
             exactly, {}; without the neighbour test, {}; the same with 1/(2√x) off by 2^-44 \
             (the check's own test), {}.",
            hardest_n / scales,
            counts(&rounded_wrong),
            counts(&unrounded_wrong),
            counts(&skewed_wrong),
        );
    }
}
