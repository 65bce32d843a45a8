//! The command line as a user runs it: `evaluate`, `optimize`, `paper` and `params`.

use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_speed-advisor"))
}

/// Runs `command`, asserts that it succeeded (naming it and its stderr if not), and returns
/// its output.
fn succeeded(command: &mut Command) -> Output {
    let out = command.output().expect("runs");
    assert!(
        out.status.success(),
        "{command:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = succeeded(bin().args(args));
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
    succeeded(
        bin()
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
            .arg(&plot),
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
    succeeded(
        bin()
            .args([
                "paper",
                "--generations",
                "1",
                "--population",
                "6",
                "--seed",
                "7",
                "--horizon",
                "3",
                "--response-s",
                "2",
                "--out",
            ])
            .arg(dir.path()),
    );
    let table = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    // The search flags (shared with optimize and tradeoff) reach the runs.
    assert!(table.contains("Run: N 6, G 1, seed 7,"), "{table}");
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
        for file in [
            "convergence.png",
            "response.png",
            "comfort.png",
            "trace.csv",
        ] {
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
    let out = succeeded(bin().arg("params"));
    let bundled =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("params/default.yaml"))
            .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        bundled,
        "regenerate with `speed-advisor params > params/default.yaml`"
    );
}

/// What the node's, replay's and the offline commands' messages say of the parameter file
/// `file` whose only node key is `speed_adviser` (misspelt).
fn no_section_in(file: &Path) -> String {
    format!(
        "{}: no section for the node /speed_advisor (its node keys: speed_adviser)",
        file.display()
    )
}

#[test]
fn an_offline_params_file_must_have_a_section_for_the_node() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("p.yaml");
    let evaluate = |yaml: &str| {
        std::fs::write(&file, yaml).unwrap();
        bin()
            .args([
                "evaluate",
                "--shape",
                "trapezoid",
                "--count",
                "1",
                "--horizon",
                "3",
            ])
            .args([
                "--speed-kmh",
                "20",
                "--damping-front",
                "1000",
                "--damping-rear",
                "1000",
            ])
            .arg("--params-file")
            .arg(&file)
            .output()
            .unwrap()
    };
    // A misspelt node key would otherwise give the defaults, silently.
    let out = evaluate("speed_adviser:\n  ros__parameters:\n    simulation:\n      dt_s: 0.002\n");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("parameter file {}", no_section_in(&file))),
        "{stderr}"
    );
    // The node's name or the wildcard: read. (The offline commands are the node in the root
    // namespace, so `car:` / `speed_advisor:` is not theirs.)
    for yaml in [
        "speed_advisor:\n  ros__parameters:\n    simulation:\n      dt_s: 0.002\n",
        "/**:\n  ros__parameters:\n    simulation:\n      dt_s: 0.002\n",
    ] {
        let out = evaluate(yaml);
        assert!(
            out.status.success(),
            "{yaml}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn the_batch_kernel_changes_only_the_speed() {
    use speed_advisor::model::batch::{Kernel, KernelChoice};
    use speed_advisor::params::{Config, ParamValue};
    // The run's output without its elapsed time, for each kernel this processor can run.
    let run = |kernel: &str| {
        let mut json = run_json(&[
            "optimize",
            "--objective",
            "comfort",
            "--shape",
            "trapezoid",
            "--count",
            "6",
            "--generations",
            "12",
            "--json",
            "--kernel",
            kernel,
        ]);
        json.as_object_mut().unwrap().remove("elapsed_s");
        json
    };
    let auto = run("auto");
    for kernel in Kernel::ALL {
        let name = kernel.name();
        let mut config = Config::default();
        let set = config.set("simulation.kernel", &ParamValue::String(name.into()));
        if kernel.is_available() {
            assert_eq!(run(name), auto, "--kernel {name}");
            set.unwrap();
            assert_eq!(config.simulation.kernel, KernelChoice(Some(kernel)));
            assert_eq!(config.simulation.kernel.kernel(), kernel);
        } else {
            // A kernel this processor lacks: refused, by the parameter and by the flag.
            let err = set.unwrap_err().to_string();
            assert!(
                err.contains("simulation.kernel") && err.contains("cannot run"),
                "{err}"
            );
            let out = bin()
                .args(["optimize", "--count", "6", "--kernel", name])
                .output()
                .unwrap();
            assert!(!out.status.success(), "--kernel {name} succeeded");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                err.contains("--kernel") && err.contains("cannot run"),
                "{err}"
            );
        }
    }
    let unknown = ParamValue::String("sse9".into());
    let err = Config::default()
        .set("simulation.kernel", &unknown)
        .unwrap_err();
    assert!(err.to_string().contains("unknown batch kernel"), "{err}");
}

#[test]
fn output_into_a_closed_pipe_is_not_an_error() {
    // `speed-advisor … | head`: the reader may go before the output is written. That is the
    // reader's choice; the command still exits 0, without a panic (println! panics).
    let point = "evaluate --speed 8 --damping-front 900 --damping-rear 900";
    for line in [
        "params".to_string(),
        "params --markdown".to_string(),
        point.to_string(),
        format!("{point} --json"),
    ] {
        let args: Vec<&str> = line.split(' ').collect();
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let out = bin()
            .args(&args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: {:?}: {stderr}", out.status);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn bad_arguments_get_one_line_naming_them() {
    let replay =
        |extra: &[&'static str]| [&["replay", "bags/exit_ramp_half_sine.mcap"][..], extra].concat();
    let evaluate = |extra: &[&'static str]| {
        [
            &["evaluate"][..],
            extra,
            &["--damping-front", "500", "--damping-rear", "500"],
        ]
        .concat()
    };
    for (args, name) in [
        (evaluate(&["--height", "-0.1", "--speed", "5"]), "--height"),
        (evaluate(&["--speed", "0"]), "--speed"),
        (
            evaluate(&["--shape", "triangle", "--speed", "5"]),
            "--shape",
        ),
        (vec!["optimize", "--width", "nan"], "--width"),
        (vec!["optimize", "--speed-min", "0"], "speed"),
        (vec!["paper", "--objective", "comfort"], "--objective"),
        // An --out that cannot be made: a run that took the value would fail at once.
        (
            vec!["paper", "--format", "jpg", "--out", "/proc/none"],
            "--format",
        ),
        (vec!["optimize", "--kernel", "sse9"], "--kernel"),
        (evaluate(&["--speed", "5", "--kernel", "avx2"]), "--kernel"),
        // Refused before any DDS traffic.
        (replay(&["--publish", "--clock", "0"]), "--clock"),
        (replay(&["--publish", "--clock", "nan"]), "--clock"),
        (replay(&["--publish", "--rate", "0"]), "--rate"),
        (
            replay(&["--publish", "--wait-for-subscriber", "-1"]),
            "--wait-for-subscriber",
        ),
    ] {
        let out = bin().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(name), "{args:?}: '{err}' does not name {name}");
    }
}

#[test]
fn parameters_page_documents_every_parameter() {
    // docs/parameters.md holds the full table (the README links it and shows the first few):
    // it must be exactly what `params --markdown` prints, and name every parameter.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(root.join("docs/parameters.md")).unwrap();
    for spec in speed_advisor::params::PARAMETERS {
        assert!(
            page.contains(&format!("| `{}` |", spec.name)),
            "docs/parameters.md does not document parameter {} (paste `speed-advisor params --markdown`)",
            spec.name
        );
    }
    let out = succeeded(bin().args(["params", "--markdown"]));
    let table = String::from_utf8(out.stdout).unwrap();
    // The page's table is its one run of `|` lines: no row more, none less, none edited.
    let page_table: Vec<&str> = page
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(
        page_table,
        table.trim().lines().collect::<Vec<_>>(),
        "docs/parameters.md's table differs from `speed-advisor params --markdown`: paste it"
    );
    assert_eq!(
        page.lines().filter(|l| l.starts_with('|')).count(),
        page_table.len(),
        "docs/parameters.md has a second table: the test reads the first as the parameters'"
    );
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(
        readme.contains("(docs/parameters.md)"),
        "README.md no longer links docs/parameters.md"
    );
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

/// A quick `tradeoff` sweep: a short counted field and a tiny optimiser.
fn tradeoff_args(limits: &str, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "tradeoff",
        "--shape",
        "half-sine",
        "--height",
        "0.05",
        "--width",
        "1.0",
        "--count",
        "2",
        "--population",
        "6",
        "--generations",
        "3",
        "--limits",
        limits,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

#[test]
fn tradeoff_json_rows_are_ordered_and_the_dampers_never_lose_speed() {
    let args = tradeoff_args("0.5,1,1.5,2,3,4", &["--json"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let v = run_json(&args);
    let rows = v.as_array().expect("an array of rows");
    assert_eq!(rows.len(), 6);
    // v_hi of J: the default speed bound (60 km/h); ε of J.
    let v_hi = 60.0 / 3.6;
    let eps = speed_advisor::objective::COMFORT_EPSILON;
    let f = |x: &serde_json::Value| x.as_f64().expect("a number");
    let mut feasible_rows = 0;
    for (i, row) in rows.iter().enumerate() {
        let limit = f(&row["mtvv_limit_mps2"]);
        for kind in ["optimised", "passive"] {
            let a = &row[kind];
            for key in [
                "speed_mps",
                "damping_front_ns_per_m",
                "damping_rear_ns_per_m",
                "worst_mtvv_mps2",
                "worst_vdv_mps1_75",
                "violation",
                "objective",
            ] {
                assert!(f(&a[key]).is_finite(), "row {i} {kind} {key}");
            }
            let feasible = a["feasible"].as_bool().unwrap();
            assert_eq!(feasible, f(&a["violation"]) == 0.0);
            assert_eq!(a["limited_by"] == "infeasible", !feasible, "row {i} {kind}");
            if feasible {
                assert!(f(&a["worst_mtvv_mps2"]) <= limit, "row {i} {kind}");
            }
        }
        assert_eq!(f(&row["passive"]["damping_front_ns_per_m"]), 1200.0);
        assert_eq!(f(&row["passive"]["damping_rear_ns_per_m"]), 1200.0);
        let (o, p) = (&row["optimised"], &row["passive"]);
        // The passive optimum seeds the optimised run of the same J: it can only do better.
        assert!(f(&o["objective"]) <= f(&p["objective"]), "row {i}");
        if p["feasible"] == true {
            assert_eq!(o["feasible"], true, "row {i}");
            // J = v_hi/v + ε·MTVV/M with ε·MTVV/M in [0, ε]: a lower J is a speed at most
            // that much lower in v_hi/v.
            assert!(
                v_hi / f(&o["speed_mps"]) <= v_hi / f(&p["speed_mps"]) + eps + 1e-12,
                "row {i}: optimised slower than passive"
            );
            let gain = f(&row["gain_mps"]);
            assert!((gain - (f(&o["speed_mps"]) - f(&p["speed_mps"]))).abs() < 1e-9);
        } else {
            assert!(row["gain_mps"].is_null());
        }
        if o["feasible"] == true {
            feasible_rows += 1;
        }
        // Warm start: the previous limit's best is feasible under this larger limit and
        // seeds this run, so feasibility persists and v_hi/v rises by at most ε.
        if i > 0 {
            for kind in ["optimised", "passive"] {
                let (before, now) = (&rows[i - 1][kind], &row[kind]);
                assert!(f(&rows[i - 1]["mtvv_limit_mps2"]) < limit);
                if before["feasible"] == true {
                    assert_eq!(now["feasible"], true, "row {i} {kind}");
                    assert!(
                        v_hi / f(&now["speed_mps"]) <= v_hi / f(&before["speed_mps"]) + eps + 1e-12,
                        "row {i} {kind}: slower at a larger limit"
                    );
                }
            }
        }
    }
    // The sweep crosses from infeasible limits to feasible ones, so that both branches of
    // the checks above run.
    assert_eq!(rows[0]["optimised"]["feasible"], false, "{rows:?}");
    assert!(feasible_rows >= 3, "{rows:?}");
}

#[test]
fn tradeoff_prints_a_table_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("tradeoff.svg");
    let mut args = tradeoff_args("3,1", &["--plot"]);
    args.push(plot.to_string_lossy().into_owned());
    let out = succeeded(bin().args(&args));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("MTVV limit"), "{text}");
    assert!(text.contains("passive 1200"), "{text}");
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("1.000") || l.trim_start().starts_with("3.000"))
        .collect();
    assert_eq!(rows.len(), 2, "{text}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.contains("<svg"));
    for band in [
        "not uncomfortable",
        "very uncomfortable",
        "extremely uncomfortable",
    ] {
        assert!(svg.contains(band), "the plot has no band {band}");
    }
}

#[test]
fn tradeoff_bad_arguments_get_one_line_naming_them() {
    for (extra, name) in [
        (vec!["--limits", "-2"], "--limits"),
        (vec!["--limits", "x"], "--limits"),
        (vec!["--passive-damping", "5000"], "--passive-damping"),
        (vec!["--passive-damping", "nan"], "--passive-damping"),
        (vec!["--objective", "paper"], "--objective"),
        (vec!["--height", "-1"], "--height"),
        (vec!["--population", "1"], "population"),
    ] {
        let args = tradeoff_args("1,2", &extra);
        let out = bin().args(&args).output().unwrap();
        assert!(!out.status.success(), "{extra:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        assert!(
            err.contains(name),
            "{extra:?}: '{err}' does not name {name}"
        );
    }
}

/// The "paper F" row of a before/after table: the cells after the row name.
fn paper_f_cells(table: &str, row: &str) -> Vec<String> {
    let line = table
        .lines()
        .find(|l| l.starts_with(&format!("| {row} |")))
        .unwrap_or_else(|| panic!("no row {row} in {table}"));
    line.split('|')
        .skip(2)
        .map(|c| c.trim().to_string())
        .filter(|c| !c.is_empty())
        .collect()
}

#[test]
fn paper_comfort_figures_from_traces_reproduce_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let paper = |extra: &[&str]| {
        succeeded(
            bin()
                .args([
                    "paper",
                    "--generations",
                    "2",
                    "--horizon",
                    "3",
                    "--response-s",
                    "2",
                ])
                .args(extra)
                .arg("--out")
                .arg(dir.path()),
        )
    };
    paper(&[]);
    let table = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    let comfort = std::fs::read_to_string(dir.path().join("comfort.md")).unwrap();
    for row in [
        "worst-seat MTVV",
        "worst-seat VDV",
        "least tyre load ratio",
        "feasible",
    ] {
        assert!(comfort.contains(row), "comfort.md has no row {row}");
    }
    // The comfort view evaluates the same points as Table 3.
    assert_eq!(
        paper_f_cells(&table, "objective F"),
        paper_f_cells(&comfort, "paper F")
    );
    // Rebuilt from the traces alone, without optimising: the same points, the table kept.
    for shape in ["trapezoid", "half_sine", "rectangular"] {
        std::fs::remove_file(dir.path().join(format!("{shape}_comfort.png"))).unwrap();
    }
    std::fs::remove_file(dir.path().join("comfort.md")).unwrap();
    paper(&["--comfort-from-traces"]);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("comfort.md")).unwrap(),
        comfort
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("table.md")).unwrap(),
        table
    );
    for shape in ["trapezoid", "half_sine", "rectangular"] {
        assert!(dir.path().join(format!("{shape}_comfort.png")).exists());
    }
    // No traces: one clear line.
    let empty = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["paper", "--comfort-from-traces", "--out"])
        .arg(empty.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--comfort-from-traces"), "{err}");
}

#[test]
fn a_missing_argument_error_names_every_missing_argument() {
    // clap lists the missing arguments below its first line: all of them must be printed.
    let out = bin()
        .args(["evaluate", "--shape", "trapezoid"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for flag in ["--speed", "--damping-front", "--damping-rear"] {
        assert!(err.contains(flag), "{flag} missing from: {err}");
    }
    assert!(!err.contains("Usage:"), "{err}");
}

#[test]
fn evaluate_reports_the_comfort_objective_and_paper_mode_keeps_eq_19() {
    let run = |extra: &[&str]| {
        let mut args = vec![
            "evaluate",
            "--shape",
            "half-sine",
            "--height",
            "0.07",
            "--width",
            "3",
            "--spacing",
            "5",
            "--count",
            "2",
            "--speed",
            "4",
            "--damping-front",
            "800",
            "--damping-rear",
            "800",
            "--json",
        ];
        args.extend_from_slice(extra);
        let out = succeeded(bin().args(&args));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let comfort = run(&["--speed-min", "2", "--speed-max", "16"]);
    assert_eq!(comfort["objective_mode"], "comfort");
    assert_eq!(comfort["feasible"], true);
    let mtvv = comfort["comfort"]["worst_mtvv_mps2"].as_f64().unwrap();
    // Feasible: J = v_hi/v + 0.01 MTVV/M with v_hi 16, v 4, M 3.
    let j = comfort["objective"].as_f64().unwrap();
    assert!(
        (j - (16.0 / 4.0 + 0.01 * mtvv / 3.0)).abs() < 1e-12,
        "J {j}"
    );
    assert_eq!(comfort["comfort"]["seats"].as_array().unwrap().len(), 2);
    let paper = run(&["--objective", "paper"]);
    assert_eq!(paper["objective_mode"], "paper");
    assert_eq!(paper["objective"], paper["paper_objective"]);
    assert_eq!(paper["paper_objective"], comfort["paper_objective"]);
    // A bad mode is one clear line.
    let out = bin()
        .args([
            "evaluate",
            "--objective",
            "fast",
            "--speed",
            "4",
            "--damping-front",
            "800",
            "--damping-rear",
            "800",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown objective mode"));
}

#[test]
fn speed_kmh_is_the_km_h_twin_of_each_speed_flag() {
    let road = ["--shape", "half-sine", "--count", "2", "--dt", "0.002"];
    let dampers = ["--damping-front", "1000", "--damping-rear", "1200"];
    let with = |speeds: &[&str]| {
        let mut args = vec!["evaluate"];
        args.extend(road);
        args.extend(dampers);
        args.extend(speeds);
        args.push("--json");
        run_json(&args)
    };
    let mps = with(&["--speed", "10", "--speed-min", "2.5", "--speed-max", "15"]);
    let kmh = with(&[
        "--speed-kmh",
        "36",
        "--speed-min-kmh",
        "9",
        "--speed-max-kmh",
        "54",
    ]);
    assert_eq!(mps, kmh);
    assert_eq!(kmh["speed_mps"], 10.0);
    // The speed range reaches J: another v_hi gives another objective, so the twins are used.
    let other = with(&["--speed-kmh", "36", "--speed-max-kmh", "60"]);
    assert_ne!(other["objective"], kmh["objective"]);

    let optimize = |speeds: &[&str]| {
        let mut args = vec![
            "optimize",
            "--generations",
            "2",
            "--population",
            "6",
            "--seed",
            "3",
        ];
        args.extend(road);
        args.extend(speeds);
        args.push("--json");
        let mut v = run_json(&args);
        v.as_object_mut().unwrap().remove("elapsed_s");
        v
    };
    assert_eq!(
        optimize(&["--speed-min", "2.5", "--speed-max", "5"]),
        optimize(&["--speed-min-kmh", "9", "--speed-max-kmh", "18"])
    );
}

#[test]
fn a_speed_in_both_units_or_a_bad_km_h_speed_is_a_clear_error() {
    let dampers = ["--damping-front", "1000", "--damping-rear", "1200"];
    for (speeds, names) in [
        (
            vec!["evaluate", "--speed", "10", "--speed-kmh", "36"],
            ["--speed ", "--speed-kmh"],
        ),
        (
            vec![
                "evaluate",
                "--speed-kmh",
                "36",
                "--speed-min",
                "2",
                "--speed-min-kmh",
                "7",
            ],
            ["--speed-min ", "--speed-min-kmh"],
        ),
        (
            vec!["optimize", "--speed-max", "10", "--speed-max-kmh", "36"],
            ["--speed-max ", "--speed-max-kmh"],
        ),
        (
            vec!["evaluate", "--speed-kmh", "-36"],
            ["--speed-kmh: ", "km/h, got -36"],
        ),
        (vec!["evaluate"], ["--speed ", "--speed-kmh"]),
    ] {
        let mut args = speeds.clone();
        if args[0] == "evaluate" {
            args.extend(dampers);
        }
        let out = bin().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(out.stdout.is_empty(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        for name in names {
            assert!(err.contains(name), "{args:?}: '{err}' does not name {name}");
        }
    }
}

#[test]
fn bag_info_params_prints_the_recorded_parameters_as_a_parameter_file() {
    use speed_advisor::params::{Config, ParamSet, NODE_NAME};
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/exit_ramp_half_sine.mcap");
    let out = succeeded(bin().args(["bag", "info", "--params"]).arg(&bag));
    let text = String::from_utf8(out.stdout).unwrap();
    // The form `params` prints: the same lines, values aside.
    let names = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| l.split(':').next().unwrap_or_default().to_string())
            .collect()
    };
    assert_eq!(names(&text), names(&Config::default().to_yaml()));
    // A parameter file giving exactly the configuration replay takes from the bag.
    let mut from_output = Config::default();
    from_output
        .apply(&ParamSet::from_yaml_str(&text, NODE_NAME).unwrap())
        .unwrap();
    let contents = speed_advisor::bag::read_log(&bag).unwrap();
    let (recorded, _) =
        speed_advisor::replay::recorded_config(&contents, &Config::default()).unwrap();
    assert_eq!(from_output, recorded);
    // And every recorded value as recorded (not a default).
    let recorded_values = contents
        .parameters()
        .expect("the bag records its parameters");
    assert!(!recorded_values.is_empty());
    for (name, value) in recorded_values {
        assert_eq!(
            from_output.get(name).map(|v| v.to_string()).as_ref(),
            Some(value),
            "{name}"
        );
    }

    // A file without recorded parameters is a clear error.
    let tmp = tempfile::tempdir().unwrap();
    let not_a_log = tmp.path().join("empty.mcap");
    std::fs::write(&not_a_log, b"not an mcap file").unwrap();
    let out = bin()
        .args(["bag", "info", "--params"])
        .arg(&not_a_log)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty.mcap"));
}

#[test]
fn replay_warns_of_a_params_file_without_a_section_for_the_node() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/exit_ramp_half_sine.mcap");
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("p.yaml");
    std::fs::write(
        &file,
        "speed_adviser:\n  ros__parameters:\n    optimiser:\n      seed: 7\n",
    )
    .unwrap();
    for args in [
        vec!["--params-file".into(), file.clone().into_os_string()],
        vec![
            "--ros-args".into(),
            "--params-file".into(),
            file.clone().into_os_string(),
        ],
    ] {
        let out = succeeded(bin().arg("replay").arg(&bag).args(&args));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&no_section_in(&file)), "{args:?}: {stderr}");
    }
}

#[test]
fn replay_params_file_says_which_recorded_parameters_it_overrides() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("bags/exit_ramp_half_sine.mcap");
    let tmp = tempfile::tempdir().unwrap();
    let replay_with = |yaml: &str| {
        let file = tmp.path().join("p.yaml");
        std::fs::write(&file, yaml).unwrap();
        let out = succeeded(
            bin()
                .arg("replay")
                .arg(&bag)
                .arg("--params-file")
                .arg(&file),
        );
        let lines: Vec<String> = String::from_utf8_lossy(&out.stderr)
            .lines()
            .filter(|l| l.starts_with("--params-file"))
            .map(str::to_string)
            .collect();
        (lines, out.stdout)
    };
    // The recorded parameters themselves: nothing overridden, the same advice.
    let recorded = bin()
        .args(["bag", "info", "--params"])
        .arg(&bag)
        .output()
        .unwrap();
    let (lines, same) = replay_with(&String::from_utf8(recorded.stdout).unwrap());
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].ends_with("overrides none of the recorded parameters"),
        "{lines:?}"
    );
    let plain = bin().arg("replay").arg(&bag).output().unwrap();
    assert_eq!(same, plain.stdout);

    // Two changed values and one equal to the recorded one: two lines, name, old, new.
    let contents = speed_advisor::bag::read_log(&bag).unwrap();
    let rec = contents.parameters().unwrap();
    let seed = &rec["optimiser.seed"];
    let generations = &rec["optimiser.generations"];
    let (lines, _) = replay_with(&format!(
        "speed_advisor:\n  ros__parameters:\n    optimiser:\n      seed: {}\n      generations: {generations}\n    comfort:\n      mtvv_limit_mps2: 2.5\n",
        seed.parse::<u64>().unwrap() + 1
    ));
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(
        lines.iter().any(|l| l.ends_with(&format!(
            "overrides optimiser.seed: recorded {seed}, now {}",
            seed.parse::<u64>().unwrap() + 1
        ))),
        "{lines:?}"
    );
    assert!(
        lines.iter().any(|l| l.ends_with(&format!(
            "overrides comfort.mtvv_limit_mps2: recorded {}, now 2.5",
            rec["comfort.mtvv_limit_mps2"]
        ))),
        "{lines:?}"
    );
}

/// A run log whose first message is a diagnostics one, 0.5 s before the first SpeedBump:
/// one bump field detected at 0.5, 0.6 and 0.7 s (fast optimiser settings).
fn log_starting_with_diagnostics(dir: &Path) -> std::path::PathBuf {
    use speed_advisor::bag::diagnostics::DiagnosticArray;
    use speed_advisor::bag::{parameters_of, RunLog, RunLogOptions};
    use speed_advisor::msgs::SpeedBump;
    let mut config = speed_advisor::params::Config::default();
    config.optimiser.population = 6;
    config.optimiser.generations = 3;
    config.optimiser.clones = 2;
    config.simulation.dt_s = 0.005;
    let options = RunLogOptions {
        dir: dir.to_path_buf(),
        ..RunLogOptions::default()
    };
    let t0 = 1_700_000_000_000_000_000u64;
    let mut log = RunLog::create(&options, &parameters_of(&config), t0).unwrap();
    log.write_diagnostics(&DiagnosticArray::default(), t0)
        .unwrap();
    for k in 0..3u64 {
        let bump = SpeedBump {
            id: 4,
            shape: SpeedBump::SHAPE_HALF_SINE,
            height: 0.05,
            width: 0.6,
            spacing: 0.5,
            count: 1,
            distance: 80.0 - 2.0 * k as f64,
            ego_speed: 15.0,
            confidence: 0.9,
            ..SpeedBump::default()
        };
        log.write_bump(&bump, t0 + 500_000_000 + k * 100_000_000)
            .unwrap();
    }
    let files = log.finish().unwrap();
    files[0].clone()
}

#[test]
fn replay_times_are_the_issue_times_in_the_bag_from_its_first_message() {
    let tmp = tempfile::tempdir().unwrap();
    let bag = log_starting_with_diagnostics(tmp.path());
    let rows = |job_time: &str| -> Vec<serde_json::Value> {
        let out = succeeded(
            bin()
                .arg("replay")
                .arg(&bag)
                .args(["--json", "--job-time", job_time]),
        );
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let time = |v: &serde_json::Value| v["time_s"].as_f64().unwrap();
    // --job-time 0: every advice of the first detection at its receive time, 0.5 s into the
    // bag (not 0: the bag starts with the diagnostics message).
    let instant = rows("0");
    assert!(instant.len() >= 2, "{instant:?}");
    assert!(instant.iter().any(|r| r["status"] == "OPTIMAL"));
    for r in &instant {
        assert!((time(r) - 0.5).abs() < 1e-9, "{r}");
    }
    // --job-time 0.1: the first advice after the first job (0.6 s), the final one after all
    // of them (start + 3 generations: 0.5 + 4 × 0.1 s), in issue order.
    let slow = rows("0.1");
    assert!((time(&slow[0]) - 0.6).abs() < 1e-9, "{slow:?}");
    let last = slow.last().unwrap();
    assert_eq!(last["status"], "OPTIMAL");
    assert!((time(last) - 0.9).abs() < 1e-9, "{slow:?}");
    assert!(slow.windows(2).all(|w| time(&w[0]) <= time(&w[1])));

    // The table's legend says what the time is.
    let out = bin().arg("replay").arg(&bag).output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(
            "legend: time_s: when the advice was issued, s since the bag's first message"
        ),
        "{text}"
    );
    assert!(text.contains("  0.500      4"), "{text}");
}

#[test]
fn comfort_page_tables_are_what_their_commands_print() {
    // docs/comfort.md shows each sweep as an indented command writing docs/comfort/NAME.png,
    // with NAME.txt its standard output: rerun each (the picture into a temporary folder) and
    // compare, so the page's numbers are what anyone gets from its commands.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(root.join("docs/comfort.md")).unwrap();
    let mut commands = Vec::new();
    let mut current: Option<String> = None;
    for line in page.lines() {
        let line_body = line.trim();
        match current.as_mut() {
            Some(command) => command.push_str(line_body.trim_end_matches('\\')),
            None if line.starts_with("    speed-advisor tradeoff ") => {
                current = Some(line_body.trim_end_matches('\\').to_string())
            }
            None => continue,
        }
        if !line_body.ends_with('\\') {
            commands.extend(current.take());
        }
    }
    assert!(commands.len() >= 4, "{commands:?}");
    let dir = tempfile::tempdir().unwrap();
    for command in &commands {
        let mut args: Vec<String> = command
            .split_whitespace()
            .skip(1)
            .map(String::from)
            .collect();
        let plot = args
            .iter()
            .position(|a| a == "--plot")
            .unwrap_or_else(|| panic!("`{command}` draws no picture"));
        let picture = Path::new(&args[plot + 1]).to_path_buf();
        let name = picture.file_stem().unwrap().to_string_lossy().into_owned();
        args[plot + 1] = dir
            .path()
            .join(picture.file_name().unwrap())
            .display()
            .to_string();
        let out = succeeded(bin().args(&args));
        let table = std::fs::read_to_string(root.join(format!("docs/comfort/{name}.txt")))
            .unwrap_or_else(|e| panic!("docs/comfort/{name}.txt: {e}"));
        assert_eq!(
            String::from_utf8(out.stdout).unwrap(),
            table,
            "docs/comfort/{name}.txt is not what `{command}` prints: rerun it (> the .txt) and \
             update the page's text"
        );
        assert!(dir.path().join(picture.file_name().unwrap()).exists());
    }
}
