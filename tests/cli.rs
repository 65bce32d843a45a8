//! The command line as a user runs it: `evaluate`, `optimize`, `paper` and `params`.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_speed-advisor"))
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = bin().args(args).output().expect("runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn optimize_json_is_the_evaluate_object_plus_run_facts() {
    let args = [
        "optimize",
        "--shape",
        "half-sine",
        "--count",
        "3",
        "--generations",
        "3",
        "--population",
        "8",
        "--seed",
        "5",
        "--json",
    ];
    let v = run_json(&args);
    for key in [
        "road",
        "speed_mps",
        "damping_front_ns_per_m",
        "damping_rear_ns_per_m",
        "window_s",
        "rms",
        "wheel_lift",
        "objective",
        "affinity",
        "generations",
        "evaluations",
        "elapsed_s",
        "seed",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["generations"], 3);
    assert_eq!(v["seed"], 5);
    assert_eq!(v["road"]["shape"], "half_sine");
    // The reported optimum re-evaluates to the same objective.
    let speed = v["speed_mps"].as_f64().unwrap().to_string();
    let front = v["damping_front_ns_per_m"].as_f64().unwrap().to_string();
    let rear = v["damping_rear_ns_per_m"].as_f64().unwrap().to_string();
    let e = run_json(&[
        "evaluate",
        "--shape",
        "half_sine",
        "--count",
        "3",
        "--speed",
        &speed,
        "--damping-front",
        &front,
        "--damping-rear",
        &rear,
        "--json",
    ]);
    // (The optimiser's batch path and evaluate's one-point path agree to rounding.)
    let (a, b) = (
        e["objective"].as_f64().unwrap(),
        v["objective"].as_f64().unwrap(),
    );
    assert!(
        (a - b).abs() <= 1e-12 * b,
        "re-evaluated F {a} vs reported {b}"
    );
    // Same seed, same answer.
    assert_eq!(run_json(&args)["objective"], v["objective"]);
}

#[test]
fn optimize_writes_trace_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("trace.csv");
    let plot = dir.path().join("convergence.svg");
    let out = bin()
        .args([
            "optimize",
            "--count",
            "2",
            "--generations",
            "4",
            "--population",
            "6",
            "--trace",
        ])
        .arg(&trace)
        .arg("--plot")
        .arg(&plot)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(&trace).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 5,
        "header, initial population and 4 generations"
    );
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
}

#[test]
fn paper_writes_its_table_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "paper",
            "--generations",
            "1",
            "--horizon",
            "3",
            "--response-s",
            "2",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    for row in [
        "v (km/h)",
        "C_f2",
        "C_r2",
        "rms x_b",
        "front deflection",
        "rear deflection",
        "front tyre load",
        "rear tyre load",
        "acceleration",
        "objective F",
        "improvement",
    ] {
        assert!(table.contains(row), "table has no row {row}");
    }
    for shape in ["trapezoid", "half_sine", "rectangular"] {
        for file in ["convergence.png", "response.png", "trace.csv"] {
            let path = dir.path().join(format!("{shape}_{file}"));
            assert!(
                std::fs::metadata(&path)
                    .map(|m| m.len() > 0)
                    .unwrap_or(false),
                "{} missing",
                path.display()
            );
        }
    }
}

#[test]
fn params_prints_the_bundled_default_file() {
    let out = bin().arg("params").output().unwrap();
    assert!(out.status.success());
    let bundled =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("params/default.yaml"))
            .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        bundled,
        "regenerate with `speed-advisor params > params/default.yaml`"
    );
}

#[test]
fn bad_arguments_get_one_line_naming_them() {
    for (args, name) in [
        (
            vec![
                "evaluate",
                "--height",
                "-0.1",
                "--speed",
                "5",
                "--damping-front",
                "500",
                "--damping-rear",
                "500",
            ],
            "--height",
        ),
        (
            vec![
                "evaluate",
                "--speed",
                "0",
                "--damping-front",
                "500",
                "--damping-rear",
                "500",
            ],
            "--speed",
        ),
        (
            vec![
                "evaluate",
                "--shape",
                "triangle",
                "--speed",
                "5",
                "--damping-front",
                "500",
                "--damping-rear",
                "500",
            ],
            "--shape",
        ),
        (vec!["optimize", "--width", "nan"], "--width"),
        (vec!["optimize", "--speed-min", "0"], "speed"),
    ] {
        let out = bin().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: '{err}' does not name {name}");
    }
}

#[test]
fn readme_documents_every_parameter() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    for spec in speed_advisor::params::PARAMETERS {
        assert!(
            readme.contains(&format!("`{}`", spec.name)),
            "README.md does not document parameter {} (paste `speed-advisor params --markdown`)",
            spec.name
        );
    }
}

#[test]
fn run_refuses_an_enclave_and_an_unknown_log_level_before_any_dds() {
    // Both refused before a DDS participant exists: no traffic, one line, exit 1.
    let out = bin()
        .args(["run", "--ros-args", "-e", "/tmp/enclave"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("DDS security is not supported"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let out = bin()
        .args(["run", "--ros-args", "--log-level", "loud"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--log-level 'loud'"), "{err}");
}
