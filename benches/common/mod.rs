//! What the benches share: the clock they time by and the median of repeats.
// Each bench uses part of this module.
#![allow(dead_code)]

use std::time::Instant;

/// Seconds of CPU time this thread has used. The machine is shared (2 cores, other builds
/// running): wall time would count the time spent waiting for a core, so each run is timed
/// by the thread's own CPU clock (Linux `CLOCK_THREAD_CPUTIME_ID`; wall time elsewhere).
pub fn now_s() -> f64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            tv_sec: i64,
            tv_nsec: i64,
        }
        extern "C" {
            fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
        }
        const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
        let mut ts = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call only writes to it.
        if unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// The median of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The repeats a bench runs: `BENCH_REPEATS` from the environment, else `default`.
pub fn repeats(default: usize) -> usize {
    std::env::var("BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}
