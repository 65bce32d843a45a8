//! ROS 2 command-line arguments (`--ros-args ... [--]`), parsed the way rcl parses them:
//! ros2-client leaves this to the application.
//!
//! Supported: `-p`/`--param [node:]name:=value` (value by YAML rules), `--params-file FILE`,
//! `-r`/`--remap [node:]from:=to` (topics, `__node`, `__ns`), `--log-level [name:=]LEVEL`,
//! `-e`/`--enclave`, and the rosout/stdout logging switches. Several `--ros-args` sections may
//! appear; `--` ends one. Anything else inside a section is an error naming it.

use crate::params::{Config, ParamError, ParamFile, ParamSet, ParamValue};
use std::path::PathBuf;
use thiserror::Error;

/// What is wrong with the ROS arguments.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RosArgsError {
    /// An argument that rcl does not know.
    #[error("unknown ROS argument '{0}'")]
    Unknown(String),
    /// A flag without its value.
    #[error("ROS argument '{0}' needs a value")]
    MissingValue(String),
    /// A rule not of the form `name:=value`.
    #[error("ROS argument '{flag} {rule}' must be of the form name:=value")]
    BadRule {
        /// The flag.
        flag: String,
        /// The rule given.
        rule: String,
    },
    /// A rule's node prefix that is not a bare node name, which rcl refuses too (it would
    /// otherwise be taken for another node's rule and skipped in silence).
    #[error(
        "ROS argument '{flag} {rule}': the node prefix '{prefix}' must be a node's bare name \
         (letters, digits and '_', no namespace), as in 'speed_advisor:name:=value'"
    )]
    NodePrefix {
        /// The flag.
        flag: String,
        /// The rule given.
        rule: String,
        /// The prefix before the first ':'.
        prefix: String,
    },
    /// A parameter or parameter file problem (names the parameter).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Arguments outside a `--ros-args` section, which this program does not take.
    #[error("unexpected argument '{0}' (ROS arguments go after --ros-args)")]
    Unexpected(String),
}

/// One source of parameter values, in command-line order (later ones win).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSource {
    /// `--params-file FILE`.
    File(PathBuf),
    /// `-p name:=value`.
    Value(String, ParamValue),
}

/// A name remapping `from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Name as the node uses it.
    pub from: String,
    /// Name it becomes.
    pub to: String,
}

/// The parsed ROS arguments.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// Parameter sources in order.
    pub params: Vec<ParamSource>,
    /// Topic remappings, in order (the first match wins, as in rcl).
    pub remaps: Vec<Remap>,
    /// `__node:=NAME`.
    pub node_name: Option<String>,
    /// `__ns:=/NS`.
    pub namespace: Option<String>,
    /// `--log-level [name:=]LEVEL`, in order: (logger name, level as given); no name: the
    /// default level.
    pub log_levels: Vec<(Option<String>, String)>,
    /// rosout logging on (default) or off (`--disable-rosout-logs`).
    pub rosout: bool,
    /// Records printed on stderr (default) or not (`--disable-stdout-logs`).
    pub stdout: bool,
    /// `-e`/`--enclave PATH`: refused by the node (no DDS security).
    pub enclave: Option<String>,
}

/// Splits `[node:]name:=value`; a node prefix is returned apart.
fn split_rule(flag: &str, rule: &str) -> Result<(Option<String>, String, String), RosArgsError> {
    let bad = || RosArgsError::BadRule {
        flag: flag.to_string(),
        rule: rule.to_string(),
    };
    let (lhs, value) = rule.split_once(":=").ok_or_else(bad)?;
    // A node prefix is `node:` before the name; names themselves hold no ':'.
    let (node, name) = match lhs.split_once(':') {
        Some((node, name)) => (Some(node.to_string()), name.to_string()),
        None => (None, lhs.to_string()),
    };
    if name.is_empty() {
        return Err(bad());
    }
    if let Some(prefix) = &node {
        // The node name's own rule, the one the node's name is checked by at start.
        if ros2_client::NodeName::new("/", prefix).is_err() {
            return Err(RosArgsError::NodePrefix {
                flag: flag.to_string(),
                rule: rule.to_string(),
                prefix: prefix.clone(),
            });
        }
    }
    Ok((node, name, value.to_string()))
}

impl RosArgs {
    /// Parses the program's arguments after the subcommand. Rules aimed at another node
    /// (`other:name:=value`) are skipped; `node_name` is the name they are matched against
    /// (after any `__node` remap).
    pub fn parse<S: AsRef<str>>(args: &[S], node_name: &str) -> Result<RosArgs, RosArgsError> {
        let mut out = RosArgs {
            rosout: true,
            stdout: true,
            ..RosArgs::default()
        };
        // Node-targeted rules are kept with their target and filtered once the final node
        // name (which `__node` may change) is known.
        let mut targeted_params: Vec<(Option<String>, String, String)> = Vec::new();
        let mut targeted_remaps: Vec<(Option<String>, Remap)> = Vec::new();
        let mut order: Vec<Option<PathBuf>> = Vec::new(); // None = next targeted param
        let mut in_ros = false;
        let mut i = 0;
        let args: Vec<&str> = args.iter().map(|a| a.as_ref()).collect();
        let value_of = |i: &mut usize, flag: &str| -> Result<String, RosArgsError> {
            *i += 1;
            args.get(*i)
                .map(|s| s.to_string())
                .ok_or_else(|| RosArgsError::MissingValue(flag.to_string()))
        };
        while i < args.len() {
            let a = args[i];
            if a == "--ros-args" {
                in_ros = true;
            } else if !in_ros {
                return Err(RosArgsError::Unexpected(a.to_string()));
            } else if a == "--" {
                in_ros = false;
            } else {
                match a {
                    "-p" | "--param" => {
                        let rule = value_of(&mut i, a)?;
                        targeted_params.push(split_rule(a, &rule)?);
                        order.push(None);
                    }
                    "--params-file" => order.push(Some(PathBuf::from(value_of(&mut i, a)?))),
                    "-r" | "--remap" => {
                        let rule = value_of(&mut i, a)?;
                        let (node, from, to) = split_rule(a, &rule)?;
                        targeted_remaps.push((node, Remap { from, to }));
                    }
                    "--log-level" => {
                        let v = value_of(&mut i, a)?;
                        // `name:=LEVEL` sets a logger's level; a bare LEVEL sets the default.
                        out.log_levels.push(match v.rsplit_once(":=") {
                            Some((name, level)) => (Some(name.to_string()), level.to_string()),
                            None => (None, v),
                        });
                    }
                    "-e" | "--enclave" => out.enclave = Some(value_of(&mut i, a)?),
                    "--disable-rosout-logs" => out.rosout = false,
                    "--enable-rosout-logs" => out.rosout = true,
                    "--disable-stdout-logs" => out.stdout = false,
                    "--enable-stdout-logs" => out.stdout = true,
                    // rcl's external library is its file logger (spdlog); there is none here.
                    "--disable-external-lib-logs" | "--enable-external-lib-logs" => {}
                    other => return Err(RosArgsError::Unknown(other.to_string())),
                }
            }
            i += 1;
        }
        // Special remaps first: they decide which node name the targeted rules must match.
        for (node, remap) in &targeted_remaps {
            if node.is_none() || node.as_deref() == Some(node_name) {
                match remap.from.as_str() {
                    "__node" | "__name" => out.node_name = Some(remap.to.clone()),
                    "__ns" => out.namespace = Some(remap.to.clone()),
                    _ => {}
                }
            }
        }
        let me = out
            .node_name
            .clone()
            .unwrap_or_else(|| node_name.to_string());
        let mine = |node: &Option<String>| {
            node.is_none()
                || node.as_deref() == Some(node_name)
                || node.as_deref() == Some(me.as_str())
        };
        out.remaps = targeted_remaps
            .into_iter()
            .filter(|(node, r)| mine(node) && !r.from.starts_with("__"))
            .map(|(_, r)| r)
            .collect();
        let mut targeted = targeted_params.into_iter();
        for slot in order {
            match slot {
                Some(path) => out.params.push(ParamSource::File(path)),
                None => {
                    if let Some((node, name, value)) = targeted.next() {
                        if mine(&node) {
                            out.params
                                .push(ParamSource::Value(name, ParamValue::parse(&value)?));
                        }
                    }
                }
            }
        }
        Ok(out)
    }

    /// The node name to use: `__node` if given, else `default`.
    pub fn node_name<'a>(&'a self, default: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(default)
    }

    /// `config` with every parameter source applied in order. A parameter file is read for
    /// the node `node_name` in the namespace `__ns` gives (root if none): see
    /// [`ParamSet::from_yaml_str`]. Any unknown or invalid parameter is an error naming it;
    /// nothing is applied then.
    pub fn apply(&self, config: &Config, node_name: &str) -> Result<Config, ParamError> {
        // All at once, so that a pair of related values (a bound's min and max) is checked
        // as a whole; an error still names the parameter at fault.
        let mut next = config.clone();
        next.apply(&self.param_set(node_name)?)?;
        Ok(next)
    }

    /// ROS 2's built-in `use_sim_time` from the same sources as [`RosArgs::apply`] (false if
    /// none gives it).
    pub fn use_sim_time(&self, node_name: &str) -> Result<bool, ParamError> {
        Ok(self.param_set(node_name)?.use_sim_time()?.unwrap_or(false))
    }

    /// One line per `--params-file` that names no section for the node `node_name` (so
    /// gives it nothing): see [`ParamFile::missing_section`]. Files that cannot be read are
    /// left to [`RosArgs::apply`]'s error.
    pub fn param_files_without_section(&self, node_name: &str) -> Vec<String> {
        let fqn = self.fqn(node_name);
        self.params
            .iter()
            .filter_map(|source| match source {
                ParamSource::File(path) => {
                    let missing = ParamFile::read(path).ok()?.missing_section(&fqn)?;
                    Some(format!(
                        "parameter file {}: {missing}; none of its values apply",
                        path.display()
                    ))
                }
                ParamSource::Value(..) => None,
            })
            .collect()
    }

    /// The node's fully qualified name, in the namespace `__ns` gives (root if none).
    fn fqn(&self, node_name: &str) -> String {
        resolve_name(node_name, self.namespace.as_deref().unwrap_or("/"))
    }

    /// Every parameter source's values, later ones over earlier ones.
    fn param_set(&self, node_name: &str) -> Result<ParamSet, ParamError> {
        let fqn = self.fqn(node_name);
        let mut set = ParamSet::default();
        for source in &self.params {
            match source {
                ParamSource::File(path) => {
                    set.values.extend(ParamSet::from_file(path, &fqn)?.values)
                }
                ParamSource::Value(name, value) => {
                    set.values.insert(name.clone(), value.clone());
                }
            }
        }
        Ok(set)
    }

    /// The topic name after remapping: the first rule whose `from` names the same topic
    /// (relative names resolved in `namespace`) gives its `to`.
    pub fn remap_topic(&self, topic: &str, namespace: &str) -> String {
        let resolve = |n: &str| resolve_name(n, namespace);
        let wanted = resolve(topic);
        self.remaps
            .iter()
            .find(|r| resolve(&r.from) == wanted)
            .map(|r| r.to.clone())
            .unwrap_or_else(|| topic.to_string())
    }
}

/// The fully qualified form of a ROS name: absolute names stay, relative ones are put in
/// `namespace`.
pub fn resolve_name(name: &str, namespace: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{}/{name}", namespace.trim_end_matches('/'))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<RosArgs, RosArgsError> {
        RosArgs::parse(args, "speed_advisor")
    }

    /// A parameters file holding `yaml`, in a directory removed with the guard.
    fn params_file(yaml: &str) -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("p.yaml");
        std::fs::write(&file, yaml).unwrap();
        let path = file.to_str().unwrap().to_string();
        (dir, path)
    }

    #[test]
    fn params_remaps_and_sections() {
        let a = parse(&[
            "--ros-args",
            "-p",
            "node.road_speed_limit_mps:=8.5",
            "--param",
            "node.warm_start_seeds:=4",
            "-r",
            "speed_bump:=/perception/bumps",
            "--",
            "--ros-args",
            "-r",
            "__ns:=/car",
            "--log-level",
            "debug",
        ])
        .unwrap();
        assert_eq!(
            a.params,
            vec![
                ParamSource::Value("node.road_speed_limit_mps".into(), ParamValue::Double(8.5)),
                ParamSource::Value("node.warm_start_seeds".into(), ParamValue::Integer(4)),
            ]
        );
        assert_eq!(a.namespace.as_deref(), Some("/car"));
        assert_eq!(a.log_levels, vec![(None, "debug".to_string())]);
        assert!(a.rosout && a.stdout);
        let quiet = parse(&[
            "--ros-args",
            "--disable-stdout-logs",
            "--disable-rosout-logs",
        ])
        .unwrap();
        assert!(!quiet.rosout && !quiet.stdout);
        let on = parse(&[
            "--ros-args",
            "--disable-stdout-logs",
            "--enable-stdout-logs",
            "--enable-external-lib-logs",
        ])
        .unwrap();
        assert!(on.stdout);
        assert_eq!(a.remap_topic("speed_bump", "/"), "/perception/bumps");
        assert_eq!(a.remap_topic("/speed_bump", "/"), "/perception/bumps");
        assert_eq!(a.remap_topic("speed_advisory", "/"), "speed_advisory");
        assert_eq!(resolve_name("speed_advisory", "/"), "/speed_advisory");
        assert_eq!(
            resolve_name("speed_advisory", "/car"),
            "/car/speed_advisory"
        );
        assert_eq!(resolve_name("/diagnostics", "/car"), "/diagnostics");
        let c = a.apply(&Config::default(), "speed_advisor").unwrap();
        assert_eq!(c.node.road_speed_limit_mps, 8.5);
        assert_eq!(c.node.warm_start_seeds, 4);
    }

    #[test]
    fn rules_for_other_nodes_are_skipped() {
        let a = parse(&[
            "--ros-args",
            "-p",
            "other:node.max_count:=3",
            "-p",
            "speed_advisor:node.max_count:=7",
            "-r",
            "other:speed_bump:=x",
        ])
        .unwrap();
        assert_eq!(
            a.params,
            vec![ParamSource::Value(
                "node.max_count".into(),
                ParamValue::Integer(7)
            )]
        );
        assert!(a.remaps.is_empty());
        let a = parse(&[
            "--ros-args",
            "-r",
            "__node:=advisor2",
            "-p",
            "advisor2:node.max_count:=9",
        ])
        .unwrap();
        assert_eq!(a.node_name("speed_advisor"), "advisor2");
        assert_eq!(a.params.len(), 1);
    }

    #[test]
    fn errors_are_clear() {
        assert_eq!(
            parse(&["--ros-args", "--bogus"]).unwrap_err(),
            RosArgsError::Unknown("--bogus".into())
        );
        assert_eq!(
            parse(&["--ros-args", "-p"]).unwrap_err(),
            RosArgsError::MissingValue("-p".into())
        );
        assert!(matches!(
            parse(&["--ros-args", "-p", "novalue"]).unwrap_err(),
            RosArgsError::BadRule { .. }
        ));
        // A namespaced prefix is refused, as rcl refuses it, not skipped as another node's.
        for (flag, rule, prefix) in [
            (
                "-p",
                "/car/speed_advisor:node.max_count:=3",
                "/car/speed_advisor",
            ),
            ("-r", "car/speed_advisor:speed_bump:=x", "car/speed_advisor"),
            ("-p", "9lives:node.max_count:=3", "9lives"),
            ("-p", ":node.max_count:=3", ""),
        ] {
            assert_eq!(
                parse(&["--ros-args", flag, rule]).unwrap_err(),
                RosArgsError::NodePrefix {
                    flag: flag.into(),
                    rule: rule.into(),
                    prefix: prefix.into()
                }
            );
        }
        assert_eq!(
            parse(&["stray"]).unwrap_err(),
            RosArgsError::Unexpected("stray".into())
        );
        let a = parse(&["--ros-args", "-p", "node.no_such:=1"]).unwrap();
        let e = a.apply(&Config::default(), "speed_advisor").unwrap_err();
        assert!(e.to_string().contains("node.no_such"), "{e}");
        let a = parse(&["--ros-args", "-p", "node.road_speed_limit_mps:=fast"]).unwrap();
        let e = a.apply(&Config::default(), "speed_advisor").unwrap_err();
        assert!(
            e.to_string().contains("node.road_speed_limit_mps") && e.to_string().contains("double"),
            "{e}"
        );
    }

    #[test]
    fn a_params_file_section_for_the_namespaced_node_is_read() {
        let (_dir, path) = params_file(
            "/car/speed_advisor:\n  ros__parameters:\n    node:\n      max_count: 11\n\
             /bus/speed_advisor:\n  ros__parameters:\n    node:\n      max_count: 13\n",
        );
        let f = path.as_str();
        let count = |args: &[&str]| {
            parse(args)
                .unwrap()
                .apply(&Config::default(), "speed_advisor")
                .unwrap()
                .node
                .max_count
        };
        assert_eq!(
            count(&["--ros-args", "-r", "__ns:=/car", "--params-file", f]),
            11
        );
        assert_eq!(
            count(&["--ros-args", "-r", "__ns:=/bus", "--params-file", f]),
            13
        );
        // In the root namespace neither section names the node.
        assert_eq!(
            count(&["--ros-args", "--params-file", f]),
            Config::default().node.max_count
        );
    }

    #[test]
    fn a_params_file_without_a_section_for_the_node_is_named() {
        let (_dir, path) = params_file(
            "car:\n  speed_advisor:\n    ros__parameters:\n      node:\n        max_count: 11\n",
        );
        let f = path.as_str();
        let in_car = parse(&[
            "--ros-args",
            "-r",
            "__ns:=/car",
            "--params-file",
            f,
            "-p",
            "x:=1",
        ])
        .unwrap();
        assert!(in_car
            .param_files_without_section("speed_advisor")
            .is_empty());
        let renamed = parse(&["--ros-args", "-r", "__ns:=/car", "--params-file", f]).unwrap();
        assert_eq!(
            renamed.param_files_without_section("advisor"),
            [format!(
                "parameter file {f}: no section for the node /car/advisor (its node keys: \
                 car/speed_advisor); none of its values apply"
            )]
        );
        let root = parse(&["--ros-args", "--params-file", f, "--params-file", f]).unwrap();
        assert_eq!(root.param_files_without_section("speed_advisor").len(), 2);
        assert_eq!(
            root.apply(&Config::default(), "speed_advisor")
                .unwrap()
                .node
                .max_count,
            Config::default().node.max_count
        );
    }

    #[test]
    fn use_sim_time_is_read_as_rcl_reads_it_and_left_out_of_the_config() {
        // As launch_ros writes a launch's use_sim_time for every node.
        let (_dir, path) = params_file(
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    node:\n      max_count: 11\n",
        );
        let f = path.as_str();
        let sim = |args: &[&str]| parse(args).unwrap().use_sim_time("speed_advisor");
        assert!(!sim(&[]).unwrap());
        assert!(sim(&["--ros-args", "-p", "use_sim_time:=true"]).unwrap());
        assert!(sim(&["--ros-args", "--params-file", f]).unwrap());
        assert!(!sim(&[
            "--ros-args",
            "--params-file",
            f,
            "-p",
            "use_sim_time:=false"
        ])
        .unwrap());
        // The file's own parameters still apply around it.
        let a = parse(&["--ros-args", "--params-file", f]).unwrap();
        let c = a.apply(&Config::default(), "speed_advisor").unwrap();
        assert_eq!(c.node.max_count, 11);
        // Not a bool: refused by both, naming it (rclcpp refuses it too).
        let a = parse(&["--ros-args", "-p", "use_sim_time:=1"]).unwrap();
        for e in [
            a.use_sim_time("speed_advisor").unwrap_err(),
            a.apply(&Config::default(), "speed_advisor").unwrap_err(),
        ] {
            assert_eq!(
                e.to_string(),
                "parameter 'use_sim_time' must be bool, got integer 1"
            );
        }
    }

    #[test]
    fn later_sources_win_and_files_are_read() {
        let (_dir, path) = params_file("speed_advisor:\n  ros__parameters:\n    node:\n      max_count: 11\n      max_height_m: 0.2\n");
        let f = path.as_str();
        let a = parse(&["--ros-args", "--params-file", f, "-p", "node.max_count:=12"]).unwrap();
        let c = a.apply(&Config::default(), "speed_advisor").unwrap();
        assert_eq!((c.node.max_count, c.node.max_height_m), (12, 0.2));
        let a = parse(&["--ros-args", "-p", "node.max_count:=12", "--params-file", f]).unwrap();
        assert_eq!(
            a.apply(&Config::default(), "speed_advisor")
                .unwrap()
                .node
                .max_count,
            11
        );
    }
}
