//! The documentation against the repository: every command the README shows runs as written,
//! every field and constant of every message is in a field table, every relative link resolves.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// A fenced block of a Markdown file: its info string, its text and its first line number.
struct Fence {
    info: String,
    body: String,
    line: usize,
}

/// The ``` fences of a Markdown text, in order. An unclosed fence is an error.
fn fences(text: &str) -> Result<Vec<Fence>, String> {
    let mut out = Vec::new();
    let mut open: Option<Fence> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        match open.as_mut() {
            None => {
                if let Some(info) = trimmed.strip_prefix("```") {
                    open = Some(Fence {
                        info: info.trim().to_string(),
                        body: String::new(),
                        line: i + 1,
                    });
                }
            }
            Some(fence) => {
                if trimmed.starts_with("```") {
                    out.extend(open.take());
                } else {
                    fence.body.push_str(line);
                    fence.body.push('\n');
                }
            }
        }
    }
    match open {
        Some(f) => Err(format!("fence opened at line {} is never closed", f.line)),
        None => Ok(out),
    }
}

/// What the documentation tests do with a fence, by its info string.
#[derive(Debug, PartialEq)]
enum FenceKind {
    /// ```sh: offline commands, each run as written.
    Run,
    /// ```sh node: starts the node or needs DDS / ROS 2 tools; not run.
    Node,
    /// ```sh ci: the whole suite (scripts/test.sh); not run (it is what CI runs).
    Ci,
    /// ```text, ```mermaid, ```python, ```cpp: output, a synopsis, a diagram or a code sample
    /// for adopters; not a command.
    NotCommand,
}

fn fence_kind(info: &str) -> Option<FenceKind> {
    match info {
        "sh" => Some(FenceKind::Run),
        "sh node" => Some(FenceKind::Node),
        "sh ci" => Some(FenceKind::Ci),
        "text" | "mermaid" | "python" | "cpp" => Some(FenceKind::NotCommand),
        _ => None,
    }
}

/// The commands of a shell fence: one per line, `\` continuations joined, comments and blank
/// lines dropped.
fn commands(body: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    for line in body.lines() {
        let line = line.trim();
        if current.is_empty() && (line.is_empty() || line.starts_with('#')) {
            continue;
        }
        if let Some(head) = line.strip_suffix('\\') {
            current.push_str(head);
            current.push(' ');
        } else {
            current.push_str(line);
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// A documented command as the test runs it: `cargo run --release --` becomes the release
/// binary (found first on PATH as `speed-advisor`, as the README's other commands call it).
fn as_run(command: &str) -> Result<String, String> {
    let line = if let Some(rest) = command.strip_prefix("cargo run --release --") {
        format!("speed-advisor{rest}")
    } else {
        command.to_string()
    };
    if line.split_whitespace().nth(1) == Some("run") {
        // The node speaks DDS: outside a private network namespace it must not start.
        Err(format!(
            "`{command}` starts the node (DDS): mark its fence ```sh node"
        ))
    } else if line.starts_with("speed-advisor ") {
        Ok(line)
    } else {
        Err(format!(
            "`{command}` is in a ```sh fence but is not a `cargo run --release --` or \
             `speed-advisor` command: mark its fence ```sh node (node, DDS or ROS 2 tools) or \
             ```sh ci (the whole suite)"
        ))
    }
}

/// Runs one command with `sh -c` in the repository, the binary's directory first on PATH,
/// and kills it after `limit`. Returns the exit code (None: killed or by a signal) and stderr.
fn run_bounded(command: &str, limit: Duration) -> (Option<i32>, String) {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_speed-advisor"));
    let dir = bin.parent().expect("the binary has a directory");
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut dirs = vec![dir.to_path_buf()];
    dirs.extend(std::env::split_paths(&path));
    let scratch = tempfile::tempdir().expect("a scratch directory");
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(command)
        .current_dir(repo())
        .env("PATH", std::env::join_paths(dirs).expect("a PATH"))
        // A command that starts a node by mistake must not log into the user's home.
        .env("ROS_HOME", scratch.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut err = String::new();
            if let Some(mut s) = child.stderr.take() {
                use std::io::Read;
                let _ = s.read_to_string(&mut err);
            }
            return (status.code(), err);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return (None, format!("killed after {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn fences_are_parsed_and_classified() {
    let text = "a\n```sh\ncargo run --release -- evaluate \\\n  --speed 5\n# c\n\nspeed-advisor params\n```\n```text\nout\n```\n```sh node\nx\n```\n";
    let f = fences(text).unwrap();
    assert_eq!(f.len(), 3);
    assert_eq!(fence_kind(&f[0].info), Some(FenceKind::Run));
    assert_eq!(fence_kind(&f[1].info), Some(FenceKind::NotCommand));
    assert_eq!(fence_kind(&f[2].info), Some(FenceKind::Node));
    assert_eq!(fence_kind(""), None);
    assert_eq!(fence_kind("bash"), None);
    assert_eq!(
        commands(&f[0].body),
        vec![
            "cargo run --release -- evaluate  --speed 5",
            "speed-advisor params"
        ]
    );
    assert_eq!(
        as_run("cargo run --release -- replay x").unwrap(),
        "speed-advisor replay x"
    );
    assert!(as_run("cargo build --release").is_err());
    assert!(as_run("cargo run --release -- run --ros-args").is_err());
    assert!(as_run("speed-advisor run").is_err());
    assert!(fences("```sh\nx\n").is_err());
    // The runner reports a failing command and kills a hanging one.
    assert_eq!(run_bounded("exit 3", Duration::from_secs(10)).0, Some(3));
    assert_eq!(run_bounded("sleep 30", Duration::from_millis(200)).0, None);
}

/// Checks the fences of one Markdown file (`rel`, from the repository root): each is marked,
/// and each command of a runnable (```sh) fence exits 0 within 60 s. Returns the problems
/// found and how many commands ran.
fn check_fences(rel: &str) -> (Vec<String>, usize) {
    let fences = match fences(&read(rel)) {
        Ok(f) => f,
        Err(e) => return (vec![format!("{rel}: {e}")], 0),
    };
    let mut problems = Vec::new();
    let mut ran = 0;
    for fence in &fences {
        match fence_kind(&fence.info) {
            None => problems.push(format!(
                "{rel}:{}: fence ```{} is neither runnable (```sh) nor marked (```sh node, \
                 ```sh ci, ```text, ```mermaid, or a code sample: ```python, ```cpp)",
                fence.line, fence.info
            )),
            Some(FenceKind::Run) => {
                for command in commands(&fence.body) {
                    match as_run(&command) {
                        Err(e) => problems.push(format!("{rel}:{}: {e}", fence.line)),
                        Ok(line) => {
                            // Documented commands must be quick: seconds each.
                            let (code, err) = run_bounded(&line, Duration::from_secs(60));
                            ran += 1;
                            if code != Some(0) {
                                problems.push(format!(
                                    "{rel}:{}: `{command}` exited {code:?}: {}",
                                    fence.line,
                                    err.trim()
                                ));
                            }
                        }
                    }
                }
            }
            Some(FenceKind::Node | FenceKind::Ci | FenceKind::NotCommand) => {}
        }
    }
    (problems, ran)
}

#[test]
fn readme_commands_run_as_written() {
    let (problems, ran) = check_fences("README.md");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // The front door shows at least the replay and evaluate commands.
    assert!(ran >= 2, "only {ran} README commands ran");
    let fences = fences(&read("README.md")).unwrap_or_else(|e| panic!("README.md: {e}"));
    assert!(
        fences
            .iter()
            .any(|f| f.info == "sh ci" && f.body.contains("scripts/test.sh")),
        "README.md no longer shows `scripts/test.sh` in a ```sh ci fence"
    );
}

#[test]
fn docs_commands_run_as_written() {
    let mut problems = Vec::new();
    let mut ran = 0;
    for path in markdown_files() {
        let rel = path
            .strip_prefix(repo())
            .unwrap_or(&path)
            .to_string_lossy()
            .into_owned();
        if rel != "README.md" {
            let (p, n) = check_fences(&rel);
            problems.extend(p);
            ran += n;
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // docs/cli.md shows at least its evaluate example.
    assert!(ran >= 1, "no command of docs/ ran");
}

/// A field or constant of a `.msg` file.
#[derive(Debug, PartialEq)]
struct MsgItem {
    name: String,
    constant: bool,
}

/// The fields and constants of a ROS 2 `.msg` text: `type name` or `type NAME=value` lines,
/// comments dropped.
fn msg_items(text: &str) -> Result<Vec<MsgItem>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(_ty), Some(rest)) = (words.next(), words.next()) else {
            return Err(format!("line {}: `{line}` is not `type name`", i + 1));
        };
        let (name, constant) = match rest.split_once('=') {
            Some((name, _)) => (name, true),
            None => (rest, false),
        };
        out.push(MsgItem {
            name: name.to_string(),
            constant,
        });
    }
    Ok(out)
}

/// The table rows (lines starting with `|`) of a Markdown text, outside fences.
fn table_rows(text: &str) -> Vec<&str> {
    let mut in_fence = false;
    text.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                in_fence = !in_fence;
                return false;
            }
            !in_fence && l.trim_start().starts_with('|')
        })
        .collect()
}

/// Where each message's field table lives.
const MESSAGE_PAGES: &[(&str, &str)] = &[
    ("SpeedBump.msg", "README.md"),
    ("SpeedAdvisory.msg", "README.md"),
    ("OptimiserTrace.msg", "docs/ros2.md"),
];

#[test]
fn msg_parser_reads_fields_and_constants() {
    let items = msg_items("# c\nuint8 A_B=0\n\nstd_msgs/Header header  # h\nfloat64 x\n").unwrap();
    assert_eq!(
        items,
        vec![
            MsgItem {
                name: "A_B".into(),
                constant: true
            },
            MsgItem {
                name: "header".into(),
                constant: false
            },
            MsgItem {
                name: "x".into(),
                constant: false
            },
        ]
    );
    assert!(msg_items("float64\n").is_err());
}

#[test]
fn every_message_field_and_constant_is_in_a_field_table() {
    let mut missing = Vec::new();
    let mut files: Vec<String> = std::fs::read_dir(repo().join("msg"))
        .expect("msg/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".msg"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "msg/ has only {files:?}");
    for file in &files {
        let Some((_, page)) = MESSAGE_PAGES.iter().find(|(f, _)| f == file) else {
            missing.push(format!(
                "msg/{file}: add it to MESSAGE_PAGES in tests/docs.rs with the page of its field table"
            ));
            continue;
        };
        let text = read(page);
        let rows = table_rows(&text);
        let items =
            msg_items(&read(&format!("msg/{file}"))).unwrap_or_else(|e| panic!("msg/{file}: {e}"));
        assert!(!items.is_empty(), "msg/{file} has no fields");
        for item in items {
            let quoted = format!("`{}`", item.name);
            if !rows.iter().any(|r| r.contains(&quoted)) {
                let what = if item.constant { "constant" } else { "field" };
                missing.push(format!(
                    "{page}: no table row names {what} {quoted} of msg/{file}"
                ));
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

/// The `pub` fields of `pub struct NAME { ... }` in a Rust source text.
fn struct_fields(source: &str, name: &str) -> Vec<String> {
    let head = format!("pub struct {name} {{");
    let start = source.find(&head).unwrap_or_else(|| panic!("no `{head}`"));
    let body = &source[start + head.len()..];
    let body = &body[..body.find('}').expect("struct ends")];
    body.lines()
        .filter_map(|l| l.trim().strip_prefix("pub "))
        .filter_map(|l| l.split_once(':').map(|(n, _)| n.trim().to_string()))
        .collect()
}

#[test]
fn every_velocity_limit_field_is_in_the_readme() {
    // The Autoware output's types are defined in src/node/autoware.rs (no .msg here).
    let source = read("src/node/autoware.rs");
    let readme = read("README.md");
    let rows = table_rows(&readme);
    let mut missing = Vec::new();
    for (name, prefix) in [
        ("VelocityLimit", ""),
        ("VelocityLimitConstraints", "constraints."),
        ("VelocityLimitClearCommand", ""),
    ] {
        let fields = struct_fields(&source, name);
        assert!(!fields.is_empty(), "{name} has no fields");
        for field in fields {
            let quoted = format!("`{prefix}{field}`");
            if !rows.iter().any(|r| r.contains(&quoted)) {
                missing.push(format!("README.md: no table row names {name}'s {quoted}"));
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

/// The Markdown files whose links are checked: README.md and everything under docs/.
fn markdown_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    let mut out = vec![repo().join("README.md")];
    walk(&repo().join("docs"), &mut out);
    out.sort();
    out
}

/// The targets of the inline links and images `[text](target)` of a Markdown text, outside
/// fences and inline code, with their line numbers.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut in_fence = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence {
            continue;
        }
        // Drop inline code spans: `[a](b)` inside backticks is not a link.
        let mut plain = String::new();
        for (k, part) in line.split('`').enumerate() {
            if k % 2 == 0 {
                plain.push_str(part);
            }
            plain.push(' ');
        }
        let mut rest = plain.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            out.push((i + 1, target.to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn link_targets_are_found_outside_code() {
    let t = "see [a](docs/a.md) and ![p](p.png \"t\")\n`[x](no.md)`\n```\n[y](no.md)\n```\n[h](https://x.org) [s](#top)\n";
    let got: Vec<String> = link_targets(t).into_iter().map(|(_, t)| t).collect();
    assert_eq!(got, vec!["docs/a.md", "p.png", "https://x.org", "#top"]);
}

/// GitHub's anchors of the headings of a Markdown text (outside fences): lower case, spaces
/// to `-`, punctuation other than `-` and `_` dropped.
fn anchors(text: &str) -> Vec<String> {
    let mut in_fence = false;
    let mut out = Vec::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        let Some(title) = line.strip_prefix('#') else {
            continue;
        };
        if in_fence {
            continue;
        }
        let title = title.trim_start_matches('#').trim();
        let slug: String = title
            .to_lowercase()
            .chars()
            .filter_map(|c| match c {
                ' ' => Some('-'),
                c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
                _ => None,
            })
            .collect();
        out.push(slug);
    }
    out
}

#[test]
fn anchors_are_github_slugs() {
    assert_eq!(
        anchors("# A b\n```\n# not\n```\n## `optimize`, tradeoff and paper\n"),
        vec!["a-b", "optimize-tradeoff-and-paper"]
    );
}

#[test]
fn every_relative_link_resolves() {
    let mut broken = Vec::new();
    let files = markdown_files();
    assert!(files.len() > 5, "only {files:?}");
    for file in &files {
        let text = std::fs::read_to_string(file).expect("readable");
        let dir = file.parent().expect("a directory");
        for (line, target) in link_targets(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let resolved = if path.is_empty() {
                file.clone()
            } else {
                dir.join(path)
            };
            // Inside the repository: a clone has nothing else.
            let inside = resolved
                .canonicalize()
                .map(|p| p.starts_with(repo().canonicalize().expect("repo")))
                .unwrap_or(false);
            if !resolved.exists() || !inside {
                broken.push(format!(
                    "{}:{line}: ({target}) does not resolve inside the repository",
                    file.strip_prefix(repo()).unwrap_or(file).display()
                ));
            }
            if let (Some(anchor), true) = (anchor, resolved.is_file()) {
                let target_text = std::fs::read_to_string(&resolved).unwrap_or_default();
                if !anchors(&target_text).iter().any(|a| a == anchor) {
                    broken.push(format!(
                        "{}:{line}: ({target}): no heading with anchor #{anchor}",
                        file.strip_prefix(repo()).unwrap_or(file).display()
                    ));
                }
            }
        }
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}
