//! The Rust message structs must match `msg/*.msg` field for field.

use speed_advisor::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump};
use std::path::Path;

/// Pairs of words: (type, name) of a field or (name, value) of a constant.
type Pairs = Vec<(String, String)>;

/// (type, name) of each field and (name, value) of each constant of a .msg file.
fn parse_msg(path: &Path) -> (Pairs, Pairs) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let ty = parts.next().unwrap().to_string();
        let rest: String = parts.collect::<Vec<_>>().join(" ");
        if let Some((name, value)) = rest.split_once('=') {
            constants.push((name.trim().to_string(), value.trim().to_string()));
        } else {
            fields.push((ty, rest));
        }
    }
    (fields, constants)
}

fn check(file: &str, rust: &[(&str, &str)]) -> Vec<(String, String)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg").join(file);
    let (fields, constants) = parse_msg(&path);
    let rust: Vec<(String, String)> = rust
        .iter()
        .map(|(t, n)| (t.to_string(), n.to_string()))
        .collect();
    assert_eq!(fields, rust, "{file} and its Rust struct differ");
    constants
}

#[test]
fn speed_bump_matches_msg() {
    let constants = check("SpeedBump.msg", SpeedBump::FIELDS);
    let want = [
        ("SHAPE_TRAPEZOID", SpeedBump::SHAPE_TRAPEZOID),
        ("SHAPE_HALF_SINE", SpeedBump::SHAPE_HALF_SINE),
        ("SHAPE_RECTANGULAR", SpeedBump::SHAPE_RECTANGULAR),
    ];
    let want: Vec<(String, String)> = want
        .iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect();
    assert_eq!(constants, want);
}

#[test]
fn speed_advisory_matches_msg() {
    let constants = check("SpeedAdvisory.msg", SpeedAdvisory::FIELDS);
    let want = [
        ("STATUS_OPTIMAL", SpeedAdvisory::STATUS_OPTIMAL),
        ("STATUS_PROVISIONAL", SpeedAdvisory::STATUS_PROVISIONAL),
        ("STATUS_FALLBACK", SpeedAdvisory::STATUS_FALLBACK),
        ("STATUS_REJECTED", SpeedAdvisory::STATUS_REJECTED),
        ("OBJECTIVE_COMFORT", SpeedAdvisory::OBJECTIVE_COMFORT),
        ("OBJECTIVE_PAPER", SpeedAdvisory::OBJECTIVE_PAPER),
        (
            "LIMITED_BY_NOT_COMPUTED",
            SpeedAdvisory::LIMITED_BY_NOT_COMPUTED,
        ),
        (
            "LIMITED_BY_SPEED_LIMIT",
            SpeedAdvisory::LIMITED_BY_SPEED_LIMIT,
        ),
        ("LIMITED_BY_COMFORT", SpeedAdvisory::LIMITED_BY_COMFORT),
        ("LIMITED_BY_TYRE_LOAD", SpeedAdvisory::LIMITED_BY_TYRE_LOAD),
        (
            "LIMITED_BY_DEFLECTION",
            SpeedAdvisory::LIMITED_BY_DEFLECTION,
        ),
        (
            "LIMITED_BY_INFEASIBLE",
            SpeedAdvisory::LIMITED_BY_INFEASIBLE,
        ),
        (
            "LIMITED_BY_PAPER_OBJECTIVE",
            SpeedAdvisory::LIMITED_BY_PAPER_OBJECTIVE,
        ),
    ];
    let want: Vec<(String, String)> = want
        .iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect();
    assert_eq!(constants, want);
}

#[test]
fn optimiser_trace_matches_msg() {
    assert!(check("OptimiserTrace.msg", OptimiserTrace::FIELDS).is_empty());
}

#[test]
fn serde_order_is_field_order() {
    // serde serialises in declaration order; FIELDS comes from the same declaration.
    let json = serde_json::to_string(&SpeedAdvisory::default()).unwrap();
    let mut last = 0;
    for (_, name) in SpeedAdvisory::FIELDS {
        let at = json
            .find(&format!("\"{name}\""))
            .unwrap_or_else(|| panic!("{name} not serialised"));
        assert!(at >= last, "{name} out of order");
        last = at;
    }
}

#[test]
fn time_from_nanos_splits_exactly_and_saturates() {
    use speed_advisor::msgs::Time;
    let t = Time::from_nanos(1_000_000_000_123);
    assert_eq!((t.sec, t.nanosec), (1000, 123));
    // Negative times as builtin_interfaces has them: -1.7 s is {sec: -2, nanosec: 3e8}.
    let t = Time::from_nanos(-1_700_000_000);
    assert_eq!((t.sec, t.nanosec), (-2, 300_000_000));
    let t = Time::from_nanos(i64::MAX);
    assert_eq!((t.sec, t.nanosec), (i32::MAX, 854_775_807));
}
