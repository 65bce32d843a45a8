//! ROS 2 parameters: the typed [`Config`] of the whole product, its parameter names (with
//! units), and the reading of ROS 2 parameter files (`node: ros__parameters: ...`).
//!
//! Every parameter is one row of the `parameters!` table below: name, field, type, rule and
//! description. The same table serves the params file, `--ros-args -p`, the ROS parameter
//! services and docs/parameters.md's table (`speed-advisor params --markdown`).

use crate::model::batch::KernelChoice;
use crate::model::{SeatPositions, SimulationConfig, Vehicle, VehicleParams};
use crate::objective::{ObjectiveConfig, ObjectiveMode};
use crate::optimiser::{Bounds, ImmuneConfig};
use std::collections::BTreeMap;
use std::fmt;
use thiserror::Error;
use yaml_rust2::{Yaml, YamlLoader};

/// The node name under which the parameter files keep this product's parameters.
pub const NODE_NAME: &str = "speed_advisor";

/// A parameter value, with the types of ROS 2 parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// `bool`.
    Bool(bool),
    /// `integer` (i64).
    Integer(i64),
    /// `double`.
    Double(f64),
    /// `string`.
    String(String),
    /// `double_array`.
    DoubleArray(Vec<f64>),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Bool(v) => write!(f, "{v}"),
            ParamValue::Integer(v) => write!(f, "{v}"),
            ParamValue::Double(v) => write!(f, "{v:?}"),
            ParamValue::String(v) => write!(f, "{v:?}"),
            ParamValue::DoubleArray(v) => write!(f, "{v:?}"),
        }
    }
}

impl ParamValue {
    /// The ROS 2 type name of the value.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::DoubleArray(_) => "double_array",
        }
    }

    /// The value as a person reads it: a double (also in an array) that 6 significant digits
    /// do not give exactly is rounded to 4 by [`round_for_reading`] (`2.778`, not
    /// `2.7777777777777777`); everything else as [`fmt::Display`] prints it (`1180.0`,
    /// `633.615`).
    pub fn rounded(&self) -> String {
        let double = |x: f64| {
            if significant(x, 6).parse::<f64>().is_ok_and(|r| r == x) {
                format!("{x:?}")
            } else {
                round_for_reading(x)
            }
        };
        match self {
            ParamValue::Double(v) => double(*v),
            ParamValue::DoubleArray(v) => {
                let items: Vec<String> = v.iter().map(|x| double(*x)).collect();
                format!("[{}]", items.join(", "))
            }
            other => other.to_string(),
        }
    }

    /// Parses a value written on the command line (`-p name:=value`), by YAML rules as ROS 2
    /// does: `1` is an integer, `1.0` a double, `true` a bool, `[1.0, 2.0]` an array.
    pub fn parse(text: &str) -> Result<ParamValue, ParamError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| ParamError::Syntax {
            what: format!("value {text:?}: {e}"),
        })?;
        match docs.first() {
            Some(y) => from_yaml(y).map_err(|what| ParamError::Syntax {
                what: format!("value {text:?}: {what}"),
            }),
            None => Ok(ParamValue::String(String::new())),
        }
    }
}

/// `x` rounded to 4 significant digits, trailing zeros dropped (`2.7777777777777777` →
/// `2.778`, `0.7193999999999999` → `0.7194`, `1180` → `1180`); non-finite values as Rust
/// prints them.
pub fn round_for_reading(x: f64) -> String {
    significant(x, 4)
}

/// `x` rounded to `digits` significant digits, trailing zeros dropped.
fn significant(x: f64, digits: i32) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    let decimals = (digits - 1 - magnitude).max(0) as usize;
    let text = format!("{x:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// `10 km/h` for a speed parameter (a name ending in `_mps`, a double), rounded for reading;
/// `None` for any other parameter.
pub fn speed_kmh_note(name: &str, value: &ParamValue) -> Option<String> {
    match value {
        ParamValue::Double(v) if name.ends_with("_mps") => Some(format!(
            "{} km/h",
            round_for_reading(crate::units::mps_to_kmh(*v))
        )),
        _ => None,
    }
}

/// What can go wrong with a parameter.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// No parameter of that name.
    #[error("unknown parameter '{name}'")]
    Unknown {
        /// The name given.
        name: String,
    },
    /// A value of the wrong type.
    #[error("parameter '{name}' must be {expected}, got {got} {value}")]
    WrongType {
        /// Parameter name.
        name: String,
        /// Expected ROS 2 type.
        expected: &'static str,
        /// Type given.
        got: &'static str,
        /// The value given.
        value: String,
    },
    /// A value outside its range, or inconsistent with other parameters.
    #[error("parameter '{name}' {reason}")]
    OutOfRange {
        /// Parameter name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The parameter file or value is not valid YAML of the ROS 2 layout.
    #[error("invalid parameters: {what}")]
    Syntax {
        /// What is wrong.
        what: String,
    },
    /// The parameter file names no section for the node, so would configure nothing.
    #[error("parameter file {path}: {what}")]
    NoSection {
        /// File path.
        path: String,
        /// What the file has instead ([`ParamFile::missing_section`]).
        what: String,
    },
    /// The file could not be read.
    #[error("cannot read parameter file {path}: {reason}")]
    Io {
        /// File path.
        path: String,
        /// OS error.
        reason: String,
    },
}

fn from_yaml(y: &Yaml) -> Result<ParamValue, String> {
    Ok(match y {
        Yaml::Boolean(b) => ParamValue::Bool(*b),
        Yaml::Integer(i) => ParamValue::Integer(*i),
        Yaml::Real(_) => ParamValue::Double(y.as_f64().ok_or("unreadable number")?),
        Yaml::String(s) => ParamValue::String(s.clone()),
        Yaml::Array(items) => {
            let mut out = Vec::with_capacity(items.len());
            for item in items {
                match item {
                    Yaml::Integer(i) => out.push(*i as f64),
                    Yaml::Real(_) => out.push(item.as_f64().ok_or("unreadable number")?),
                    _ => return Err("only arrays of numbers are supported".into()),
                }
            }
            ParamValue::DoubleArray(out)
        }
        Yaml::Null => return Err("empty value".into()),
        _ => return Err("unsupported value".into()),
    })
}

/// A Rust type that a parameter can have.
pub trait ParamType: Sized {
    /// The ROS 2 type name.
    const TYPE_NAME: &'static str;
    /// Converts from a parameter value (integers are accepted for doubles).
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError>;
    /// Converts to a parameter value.
    fn to_value(&self) -> ParamValue;
    /// The numbers a range rule applies to.
    fn numbers(&self) -> Vec<f64>;
}

fn wrong_type(name: &str, expected: &'static str, value: &ParamValue) -> ParamError {
    ParamError::WrongType {
        name: name.to_string(),
        expected,
        got: value.type_name(),
        value: value.to_string(),
    }
}

impl ParamType for f64 {
    const TYPE_NAME: &'static str = "double";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        match value {
            ParamValue::Double(v) => Ok(*v),
            ParamValue::Integer(v) => Ok(*v as f64),
            _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
        }
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::Double(*self)
    }
    fn numbers(&self) -> Vec<f64> {
        vec![*self]
    }
}

macro_rules! integer_param {
    ($($t:ty),*) => {$(
        impl ParamType for $t {
            const TYPE_NAME: &'static str = "integer";
            fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
                match value {
                    ParamValue::Integer(v) => <$t>::try_from(*v).map_err(|_| ParamError::OutOfRange {
                        name: name.to_string(),
                        reason: format!("must fit in {}, got {v}", stringify!($t)),
                    }),
                    _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
                }
            }
            fn to_value(&self) -> ParamValue {
                ParamValue::Integer(*self as i64)
            }
            fn numbers(&self) -> Vec<f64> {
                vec![*self as f64]
            }
        }
    )*};
}
integer_param!(u32, u64, usize);

impl ParamType for bool {
    const TYPE_NAME: &'static str = "bool";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        match value {
            ParamValue::Bool(v) => Ok(*v),
            _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
        }
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl ParamType for String {
    const TYPE_NAME: &'static str = "string";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        match value {
            ParamValue::String(v) => Ok(v.clone()),
            _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
        }
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.clone())
    }
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl<const N: usize> ParamType for [f64; N] {
    const TYPE_NAME: &'static str = "double_array";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        match value {
            ParamValue::DoubleArray(v) => {
                v.as_slice().try_into().map_err(|_| ParamError::OutOfRange {
                    name: name.to_string(),
                    reason: format!("must have {N} elements, got {}", v.len()),
                })
            }
            _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
        }
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.to_vec())
    }
    fn numbers(&self) -> Vec<f64> {
        self.to_vec()
    }
}

/// The value of a string parameter that names one of `T`'s values, or why it names none.
fn named<T>(name: &str, value: &ParamValue) -> Result<T, ParamError>
where
    T: ParamType + std::str::FromStr,
    T::Err: std::fmt::Display,
{
    match value {
        ParamValue::String(v) => v.parse().map_err(|e: T::Err| ParamError::OutOfRange {
            name: name.to_string(),
            reason: e.to_string(),
        }),
        _ => Err(wrong_type(name, T::TYPE_NAME, value)),
    }
}

impl ParamType for ObjectiveMode {
    const TYPE_NAME: &'static str = "string";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        named(name, value)
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.name().to_string())
    }
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl ParamType for KernelChoice {
    const TYPE_NAME: &'static str = "string";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        named(name, value)
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.to_string())
    }
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl ParamType for SeatPositions {
    const TYPE_NAME: &'static str = "double_array";
    fn from_value(name: &str, value: &ParamValue) -> Result<Self, ParamError> {
        match value {
            ParamValue::DoubleArray(v) => {
                SeatPositions::new(v).map_err(|e| ParamError::OutOfRange {
                    name: name.to_string(),
                    reason: e.to_string(),
                })
            }
            _ => Err(wrong_type(name, Self::TYPE_NAME, value)),
        }
    }
    fn to_value(&self) -> ParamValue {
        ParamValue::DoubleArray(self.as_slice().to_vec())
    }
    fn numbers(&self) -> Vec<f64> {
        self.as_slice().to_vec()
    }
}

/// The range rule of a parameter, applied to each of its numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite and in [min, max].
    Between(f64, f64),
    /// No numeric rule (bools, strings).
    Any,
}

impl Rule {
    fn check(self, name: &str, numbers: &[f64]) -> Result<(), ParamError> {
        for &v in numbers {
            let ok = v.is_finite()
                && match self {
                    Rule::Positive => v > 0.0,
                    Rule::NonNegative => v >= 0.0,
                    Rule::Between(lo, hi) => (lo..=hi).contains(&v),
                    Rule::Any => true,
                };
            if !ok {
                return Err(ParamError::OutOfRange {
                    name: name.to_string(),
                    reason: format!("must be {self}, got {v}"),
                });
            }
        }
        Ok(())
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rule::Positive => f.write_str("> 0"),
            Rule::NonNegative => f.write_str(">= 0"),
            Rule::Between(lo, hi) => write!(f, "in [{lo}, {hi}]"),
            Rule::Any => f.write_str("any"),
        }
    }
}

/// The description of one parameter.
#[derive(Clone, Copy, Debug)]
pub struct ParamSpec {
    /// Full dotted name, e.g. `vehicle.body_mass_kg`.
    pub name: &'static str,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// Range rule.
    pub rule: Rule,
    /// What it is, with its unit.
    pub description: &'static str,
}

impl ParamSpec {
    /// Whether the node reads it only at start-up ([`STARTUP_ONLY`]).
    pub fn startup_only(&self) -> bool {
        STARTUP_ONLY.contains(&self.name)
    }
}

/// Parameters the node reads only at start-up (the entities they configure exist from then
/// on): a change at run time is refused, and they are described as read-only.
pub const STARTUP_ONLY: &[&str] = &[
    "node.input_topic",
    "node.output_topic",
    "node.diagnostics_topic",
    "node.log_directory",
    "node.log_max_file_size_bytes",
    "node.log_max_file_duration_s",
    "node.log_retention_bytes",
    "node.velocity_limit_topic",
    "node.velocity_limit_clear_topic",
    "node.refinement_nice",
];

/// The typed configuration of the whole product: what the parameters set.
/// Largest accepted product of `simulation.dt_s` and [`Config::stiffest_rate_per_s`]
/// (dimensionless). Classical RK4 is stable for |λ·dt| up to about 2.8 on both the real and
/// the imaginary axis; 1 leaves a margin for the springs' stiffening beyond the reference
/// deflection and keeps the step well resolved (the defaults give 0.15).
pub const MAX_RATE_DT: f64 = 1.0;

/// Compression at which the springs' tangent stiffness enters the RK4 step check (m): beyond
/// any static compression (3–7 cm) plus a typical bump's excursion.
pub const STIFFNESS_REFERENCE_DEFLECTION_M: f64 = 0.1;

#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Vehicle physics.
    pub vehicle: VehicleParams,
    /// Integration and evaluation window.
    pub simulation: SimulationConfig,
    /// Objective weights and reference point.
    pub objective: ObjectiveConfig,
    /// Bounds of the search over (speed, front damping, rear damping).
    pub bounds: Bounds,
    /// Immune algorithm settings.
    pub optimiser: ImmuneConfig,
    /// The ROS 2 node's own settings (`node.*`).
    pub node: NodeConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            simulation: SimulationConfig::default(),
            objective: ObjectiveConfig::default(),
            // The paper's box with a 5 km/h floor (Autoware's least speed-bump slow-down
            // speed): the comfort objective does not favour a crawl. params/paper.yaml
            // restores the paper objective with its 10 km/h floor, params/paper-bounds.yaml
            // the paper's whole box.
            bounds: Bounds {
                speed_mps: crate::optimiser::Range::new(5.0 / 3.6, 60.0 / 3.6),
                ..Bounds::paper()
            },
            optimiser: ImmuneConfig::default(),
            node: NodeConfig::default(),
        }
    }
}

/// The ROS 2 node's own settings: topics, road limit, time budgets, warm-start cache, input
/// validation limits. Units are in the field names.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeConfig {
    /// Topic of the SpeedBump input (ROS name; relative names resolve in the node's namespace).
    pub input_topic: String,
    /// Topic of the SpeedAdvisory output.
    pub output_topic: String,
    /// Topic of the diagnostic_msgs/DiagnosticArray output.
    pub diagnostics_topic: String,
    /// Road speed limit (m/s): no advice above it.
    pub road_speed_limit_mps: f64,
    /// Time from a new bump's detection to its first advice (s); past it a FALLBACK is sent.
    pub first_advice_budget_s: f64,
    /// Time (the simulated one under `use_sim_time`) a search may refine one estimate of a
    /// bump field, from the detection that gave it or the last parameter change (s).
    pub optimisation_budget_s: f64,
    /// Least time between two PROVISIONAL advisories of one bump (s).
    pub provisional_period_s: f64,
    /// Solved bump fields kept for warm starts (entries).
    pub warm_start_cache_size: usize,
    /// Earlier solutions seeded into a new optimisation (points).
    pub warm_start_seeds: usize,
    /// Relative change of h, w, d or ramp between detections that re-targets a running
    /// optimisation (-); a new shape or count always does.
    pub retarget_tolerance: f64,
    /// Deceleration above which an advice is reported as uncomfortable (m/s^2).
    pub comfortable_deceleration_mps2: f64,
    /// Speed of the conservative FALLBACK advice when no earlier optimum is known (m/s).
    pub fallback_speed_mps: f64,
    /// Damping of the FALLBACK advice when no earlier optimum is known (N s/m).
    pub fallback_damping_ns_per_m: f64,
    /// Road unevenness amplitude A added to every detected field (m).
    pub unevenness_amplitude_m: f64,
    /// Road unevenness wavelength λ (m).
    pub unevenness_wavelength_m: f64,
    /// Highest plausible bump height (m); higher detections are rejected.
    pub max_height_m: f64,
    /// Longest plausible width, spacing or ramp (m).
    pub max_length_m: f64,
    /// Most bumps a field may have; more are rejected.
    pub max_count: u32,
    /// Longest plausible counted field, first bump's start to last bump's end (m).
    pub max_field_length_m: f64,
    /// Farthest plausible distance to a bump (m).
    pub max_distance_m: f64,
    /// Time after a bump id's last detection when its state is dropped (s).
    pub track_expiry_s: f64,
    /// Largest perception latency compensated (s): a detection's distance is dead-reckoned
    /// from its `header.stamp` when the stamp is at most this far from the ROS time of its
    /// arrival, else (no stamp, or a clock not in step) from its arrival. 0 = always from the
    /// arrival.
    pub max_detection_latency_s: f64,
    /// Most bump ids tracked at once (the oldest is dropped first).
    pub max_tracks: usize,
    /// Period of the /diagnostics messages (s).
    pub diagnostics_period_s: f64,
    /// How far below the node's own priority the refinement's threads run (nice steps,
    /// 0 = the same), so that the first advice and the rest of the stack go first.
    pub refinement_nice: u32,
    /// Directory of the run logs; empty = no run log. A leading `$ROS_HOME` is ROS_HOME
    /// (default `~/.ros`, as ROS 2 has it) and a leading `~` is HOME, expanded at start-up.
    pub log_directory: String,
    /// A run-log file is rotated before it passes this size (bytes; 0 = no limit).
    pub log_max_file_size_bytes: u64,
    /// A run-log file is rotated when it spans this long (s; 0 = no limit).
    pub log_max_file_duration_s: f64,
    /// Limit on the total size of the runs in the log directory; the oldest go first, the
    /// file being written never (bytes; 0 = no limit).
    pub log_retention_bytes: u64,
    /// Topic of the optional Autoware `VelocityLimit` output; empty = off.
    pub velocity_limit_topic: String,
    /// Topic of its `VelocityLimitClearCommand` output (used when the output is on).
    pub velocity_limit_clear_topic: String,
    /// Distance added to the braking distance before a field's limit is published (m).
    pub velocity_limit_margin_m: f64,
    /// `use_constraints` of the published limits: the planner applies the constraints below.
    pub velocity_limit_use_constraints: bool,
    /// `constraints.min_acceleration` of the published limits (m/s^2, ≤ 0).
    pub velocity_limit_min_acceleration_mps2: f64,
    /// `constraints.max_acceleration` (m/s^2, ≥ 0).
    pub velocity_limit_max_acceleration_mps2: f64,
    /// `constraints.min_jerk` (m/s^3, ≤ 0).
    pub velocity_limit_min_jerk_mps3: f64,
    /// `constraints.max_jerk` (m/s^3, ≥ 0).
    pub velocity_limit_max_jerk_mps3: f64,
}

/// The default `node.log_directory`: `$ROS_HOME/speed_advisor`, resolved at start-up.
pub const DEFAULT_LOG_DIRECTORY: &str = "$ROS_HOME/speed_advisor";

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            input_topic: "speed_bump".into(),
            output_topic: "speed_advisory".into(),
            diagnostics_topic: "/diagnostics".into(),
            road_speed_limit_mps: 50.0 / 3.6,
            first_advice_budget_s: 0.5,
            optimisation_budget_s: 20.0,
            provisional_period_s: 0.5,
            warm_start_cache_size: 64,
            warm_start_seeds: 10,
            retarget_tolerance: 0.05,
            comfortable_deceleration_mps2: 2.0,
            fallback_speed_mps: 10.0 / 3.6,
            fallback_damping_ns_per_m: 1000.0,
            unevenness_amplitude_m: crate::model::road::defaults::UNEVENNESS_AMPLITUDE_M,
            unevenness_wavelength_m: crate::model::road::defaults::UNEVENNESS_WAVELENGTH_M,
            max_height_m: 0.3,
            max_length_m: 50.0,
            max_count: 100,
            max_field_length_m: 200.0,
            max_distance_m: 2000.0,
            track_expiry_s: 60.0,
            max_detection_latency_s: 1.0,
            max_tracks: 64,
            diagnostics_period_s: 1.0,
            refinement_nice: 10,
            log_directory: DEFAULT_LOG_DIRECTORY.into(),
            log_max_file_size_bytes: 64 * 1024 * 1024,
            log_max_file_duration_s: 600.0,
            log_retention_bytes: 1024 * 1024 * 1024,
            velocity_limit_topic: String::new(),
            velocity_limit_clear_topic: "/planning/scenario_planning/clear_velocity_limit".into(),
            velocity_limit_margin_m: 5.0,
            velocity_limit_use_constraints: false,
            velocity_limit_min_acceleration_mps2: -1.0,
            velocity_limit_max_acceleration_mps2: 1.0,
            velocity_limit_min_jerk_mps3: -1.0,
            velocity_limit_max_jerk_mps3: 1.0,
        }
    }
}

macro_rules! parameters {
    ($( $name:literal => $($field:ident).+ : $ty:ty, $rule:expr, $doc:literal; )*) => {
        /// Every parameter, in the order of the default parameter file.
        pub const PARAMETERS: &[ParamSpec] = &[
            $( ParamSpec { name: $name, type_name: <$ty as ParamType>::TYPE_NAME, rule: $rule, description: $doc }, )*
        ];

        impl Config {
            /// The value of parameter `name`, or None if there is no such parameter.
            pub fn get(&self, name: &str) -> Option<ParamValue> {
                match name {
                    $( $name => Some(ParamType::to_value(&self.$($field).+)), )*
                    _ => None,
                }
            }

            /// Sets one field without the cross-parameter check of [`Config::set`].
            fn set_field(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
                match name {
                    $( $name => {
                        let v: $ty = ParamType::from_value(name, value)?;
                        $rule.check(name, &ParamType::numbers(&v))?;
                        self.$($field).+ = v;
                    } )*
                    _ => return Err(ParamError::Unknown { name: name.to_string() }),
                }
                Ok(())
            }
        }
    };
}

parameters! {
    "vehicle.cg_to_front_axle_m" => vehicle.cg_to_front_axle_m: f64, Rule::Positive, "CG to front axle l_f (m)";
    "vehicle.cg_to_rear_axle_m" => vehicle.cg_to_rear_axle_m: f64, Rule::Positive, "CG to rear axle l_r (m)";
    "vehicle.body_mass_kg" => vehicle.body_mass_kg: f64, Rule::Positive, "sprung mass m_b (kg)";
    "vehicle.body_pitch_inertia_kg_m2" => vehicle.body_pitch_inertia_kg_m2: f64, Rule::Positive, "body pitch inertia J (kg m^2)";
    "vehicle.front_unsprung_mass_kg" => vehicle.front_unsprung_mass_kg: f64, Rule::Positive, "front unsprung mass m_f (kg)";
    "vehicle.rear_unsprung_mass_kg" => vehicle.rear_unsprung_mass_kg: f64, Rule::Positive, "rear unsprung mass m_r (kg)";
    "vehicle.front_tyre_stiffness_n_per_m" => vehicle.front_tyre_stiffness_n_per_m: f64, Rule::Positive, "front tyre spring constant k_f1 (N/m)";
    "vehicle.rear_tyre_stiffness_n_per_m" => vehicle.rear_tyre_stiffness_n_per_m: f64, Rule::Positive, "rear tyre spring constant k_r1 (N/m)";
    "vehicle.front_tyre_exponent" => vehicle.front_tyre_exponent: f64, Rule::Between(0.5, 3.0), "front tyre spring exponent n_f1 (-)";
    "vehicle.rear_tyre_exponent" => vehicle.rear_tyre_exponent: f64, Rule::Between(0.5, 3.0), "rear tyre spring exponent n_r1 (-)";
    "vehicle.front_spring_stiffness_n_per_m" => vehicle.front_spring_stiffness_n_per_m: f64, Rule::Positive, "front suspension spring constant k_f2 (N/m)";
    "vehicle.rear_spring_stiffness_n_per_m" => vehicle.rear_spring_stiffness_n_per_m: f64, Rule::Positive, "rear suspension spring constant k_r2 (N/m)";
    "vehicle.front_spring_exponent" => vehicle.front_spring_exponent: f64, Rule::Between(0.5, 3.0), "front suspension spring exponent n_f2 (-)";
    "vehicle.rear_spring_exponent" => vehicle.rear_spring_exponent: f64, Rule::Between(0.5, 3.0), "rear suspension spring exponent n_r2 (-)";
    "vehicle.front_tyre_damping_ns_per_m" => vehicle.front_tyre_damping_ns_per_m: f64, Rule::NonNegative, "front tyre damping c_f1 (N s/m)";
    "vehicle.rear_tyre_damping_ns_per_m" => vehicle.rear_tyre_damping_ns_per_m: f64, Rule::NonNegative, "rear tyre damping c_r1 (N s/m)";
    "vehicle.compression_ratio" => vehicle.compression_ratio: f64, Rule::Between(0.01, 10.0), "damper compression/rebound ratio rho (-)";
    "vehicle.gravity_mps2" => vehicle.gravity_mps2: f64, Rule::Positive, "gravitational acceleration g (m/s^2)";
    "simulation.dt_s" => simulation.dt_s: f64, Rule::Between(1e-5, 0.01), "RK4 step (s)";
    "simulation.horizon_s" => simulation.horizon_s: f64, Rule::Between(0.01, 3600.0), "evaluation window for an unbounded bump field (s)";
    "simulation.settle_s" => simulation.settle_s: f64, Rule::Between(0.0, 60.0), "time after the rear wheel leaves a counted field's last bump (s)";
    "simulation.steady_state_tolerance" => simulation.steady_state_tolerance: f64, Rule::Between(0.0, 0.1), "opt-in shortcut of an unbounded periodic field: stop once each rms sum grows by the same amount, to this relative tolerance, over two blocks of whole road periods, and extrapolate (0 = off, the exact path; an approximation, see docs/model.md)";
    "simulation.kernel" => simulation.kernel: KernelChoice, Rule::Any, "batch kernel: auto (the widest this processor runs), baseline, avx2 or avx512; all give the same results bit for bit, so this sets only the speed (a kernel the processor cannot run is refused)";
    "objective.mode" => objective.mode: ObjectiveMode, Rule::Any, "objective the optimiser minimises: comfort (fastest crossing within the limits) or paper (Eq. 19)";
    "objective.weights" => objective.weights: [f64; 5], Rule::NonNegative, "weights of rms x_b, front/rear deflection, front/rear tyre load (-)";
    "objective.reference_speed_mps" => objective.reference.speed_mps: f64, Rule::Positive, "reference speed at which F = 1 (m/s)";
    "objective.reference_damping_front_ns_per_m" => objective.reference.damping_front_ns_per_m: f64, Rule::Positive, "reference front damping (N s/m)";
    "objective.reference_damping_rear_ns_per_m" => objective.reference.damping_rear_ns_per_m: f64, Rule::Positive, "reference rear damping (N s/m)";
    "comfort.seat_positions_m" => simulation.seats: SeatPositions, Rule::Any, "seat positions forward of the CG where ISO 2631-1 comfort is taken, 1 to 4 (m)";
    "comfort.mtvv_limit_mps2" => objective.limits.mtvv_limit_mps2: f64, Rule::Positive, "highest worst-seat MTVV (1 s running rms, Wk/We weighted) of a feasible crossing (m/s^2)";
    "safety.min_tyre_load_ratio" => objective.limits.min_tyre_load_ratio: f64, Rule::Between(1e-6, 1.0), "least tyre load over static load, either axle, of a feasible crossing (-)";
    "safety.max_deflection_m" => objective.limits.max_deflection_m: f64, Rule::Positive, "largest |suspension deflection|, either axle, of a feasible crossing (m)";
    "bounds.speed_min_mps" => bounds.speed_mps.min: f64, Rule::Positive, "lowest speed the optimiser may advise (m/s)";
    "bounds.speed_max_mps" => bounds.speed_mps.max: f64, Rule::Positive, "highest speed the optimiser may advise (m/s)";
    "bounds.damping_front_min_ns_per_m" => bounds.damping_front_ns_per_m.min: f64, Rule::Positive, "lowest front rebound damping (N s/m)";
    "bounds.damping_front_max_ns_per_m" => bounds.damping_front_ns_per_m.max: f64, Rule::Positive, "highest front rebound damping (N s/m)";
    "bounds.damping_rear_min_ns_per_m" => bounds.damping_rear_ns_per_m.min: f64, Rule::Positive, "lowest rear rebound damping (N s/m)";
    "bounds.damping_rear_max_ns_per_m" => bounds.damping_rear_ns_per_m.max: f64, Rule::Positive, "highest rear rebound damping (N s/m)";
    "optimiser.population" => optimiser.population: usize, Rule::Between(2.0, 10_000.0), "immune algorithm population N";
    "optimiser.generations" => optimiser.generations: usize, Rule::Between(0.0, 100_000.0), "generations G of a full run";
    "optimiser.clones" => optimiser.clones: usize, Rule::Between(1.0, 1000.0), "clones M per selected antibody (the first is the parent)";
    "optimiser.clone_fraction" => optimiser.clone_fraction: f64, Rule::Between(0.01, 1.0), "share of the population selected for cloning";
    "optimiser.mutation_probability" => optimiser.mutation_probability: f64, Rule::Between(0.0, 1.0), "probability p_m that a clone's coordinate mutates";
    "optimiser.similarity_threshold" => optimiser.similarity_threshold: f64, Rule::Between(0.0, 2.0), "normalised distance under which antibodies are similar (concentration)";
    "optimiser.alpha" => optimiser.alpha: f64, Rule::NonNegative, "weight of affinity in stimulation";
    "optimiser.beta" => optimiser.beta: f64, Rule::NonNegative, "weight of concentration in stimulation";
    "optimiser.seed" => optimiser.seed: u64, Rule::Any, "random seed (same seed, same result)";
    "optimiser.convergence_generations" => optimiser.convergence_generations: usize, Rule::Between(0.0, 100_000.0), "stop after this many generations without improvement (0 = off)";
    "optimiser.counted_convergence_generations" => optimiser.counted_convergence_generations: usize, Rule::Between(0.0, 100_000.0), "on a counted field (count > 0), when optimiser.convergence_generations is 0: stop after this many generations without improvement (0 = off)";
    "optimiser.abandon_losing_mutants" => optimiser.abandon_losing_mutants: bool, Rule::Any, "stop simulating a mutant once it provably loses to its parent (exact; same results, faster)";
    "node.input_topic" => node.input_topic: String, Rule::Any, "topic of the SpeedBump input";
    "node.output_topic" => node.output_topic: String, Rule::Any, "topic of the SpeedAdvisory output (reliable, transient local)";
    "node.diagnostics_topic" => node.diagnostics_topic: String, Rule::Any, "topic of the diagnostic_msgs/DiagnosticArray output";
    "node.road_speed_limit_mps" => node.road_speed_limit_mps: f64, Rule::Positive, "road speed limit: no advice above it (m/s)";
    "node.first_advice_budget_s" => node.first_advice_budget_s: f64, Rule::Between(0.001, 60.0), "time from a new bump's detection to its first advice; past it a FALLBACK is sent (s)";
    "node.optimisation_budget_s" => node.optimisation_budget_s: f64, Rule::Between(0.001, 3600.0), "time (the simulated one with use_sim_time) a search may refine one estimate of a bump field, from the detection that gave it or the last parameter change (s)";
    "node.provisional_period_s" => node.provisional_period_s: f64, Rule::NonNegative, "least time between two PROVISIONAL advisories of one bump (s)";
    "node.warm_start_cache_size" => node.warm_start_cache_size: usize, Rule::Between(0.0, 100_000.0), "solved bump fields kept for warm starts (entries)";
    "node.warm_start_seeds" => node.warm_start_seeds: usize, Rule::Between(0.0, 10_000.0), "earlier solutions seeded into a new optimisation (points)";
    "node.retarget_tolerance" => node.retarget_tolerance: f64, Rule::Between(0.0, 10.0), "relative change of h, w, d or ramp that re-targets a running optimisation; a new shape or count always does (-)";
    "node.comfortable_deceleration_mps2" => node.comfortable_deceleration_mps2: f64, Rule::Positive, "deceleration above which an advice is reported as uncomfortable (m/s^2)";
    "node.fallback_speed_mps" => node.fallback_speed_mps: f64, Rule::Positive, "FALLBACK speed when no earlier optimum is known; also the most the velocity limit gives an infeasible advice (m/s)";
    "node.fallback_damping_ns_per_m" => node.fallback_damping_ns_per_m: f64, Rule::Positive, "FALLBACK damping when no earlier optimum is known (N s/m)";
    "node.unevenness_amplitude_m" => node.unevenness_amplitude_m: f64, Rule::NonNegative, "road unevenness amplitude A added to every detected field (m)";
    "node.unevenness_wavelength_m" => node.unevenness_wavelength_m: f64, Rule::Positive, "road unevenness wavelength lambda (m)";
    "node.max_height_m" => node.max_height_m: f64, Rule::Positive, "highest plausible bump height; higher detections are rejected (m)";
    "node.max_length_m" => node.max_length_m: f64, Rule::Positive, "longest plausible bump width, spacing or ramp (m)";
    "node.max_count" => node.max_count: u32, Rule::Between(1.0, 1_000_000.0), "most bumps a detected field may have";
    "node.max_field_length_m" => node.max_field_length_m: f64, Rule::Positive, "longest plausible counted bump field, start of the first to end of the last bump (m)";
    "node.max_distance_m" => node.max_distance_m: f64, Rule::Positive, "farthest plausible distance to a bump field (m)";
    "node.track_expiry_s" => node.track_expiry_s: f64, Rule::Positive, "time after a bump id's last detection when its state is dropped (s)";
    "node.max_detection_latency_s" => node.max_detection_latency_s: f64, Rule::Between(0.0, 60.0), "largest perception latency compensated: a detection's distance counts from its header.stamp when that is at most this far from the ROS time of its arrival, else from its arrival (no stamp, or clocks not in step; counted in diagnostics); 0 = always from the arrival (s)";
    "node.max_tracks" => node.max_tracks: usize, Rule::Between(1.0, 100_000.0), "most bump ids tracked at once (the oldest is dropped first)";
    "node.diagnostics_period_s" => node.diagnostics_period_s: f64, Rule::Between(0.01, 3600.0), "period of the diagnostics messages (s; on the simulated clock under use_sim_time)";
    "node.refinement_nice" => node.refinement_nice: u32, Rule::Between(0.0, 19.0), "nice steps below the node's priority that the refinement's threads run at (Linux), so that the first advice and the rest of the stack go first; 0 = the same";
    "node.log_directory" => node.log_directory: String, Rule::Any, "directory of the run logs, one bag directory per run; a leading $ROS_HOME (default ~/.ros) or ~ is expanded at start-up; empty = none";
    "node.log_max_file_size_bytes" => node.log_max_file_size_bytes: u64, Rule::Between(0.0, 1e15), "a run-log file is rotated before it passes this size; 0 = no limit (bytes)";
    "node.log_max_file_duration_s" => node.log_max_file_duration_s: f64, Rule::Between(0.0, 1e9), "a run-log file is rotated when it spans this long; 0 = no limit (s)";
    "node.log_retention_bytes" => node.log_retention_bytes: u64, Rule::Between(0.0, 1e18), "limit on the total size of the runs in the log directory, oldest deleted first, never the file being written; 0 = no limit (bytes)";
    "node.velocity_limit_topic" => node.velocity_limit_topic: String, Rule::Any, "topic of the optional Autoware autoware_internal_planning_msgs/VelocityLimit output, e.g. /planning/scenario_planning/max_velocity_candidates; empty = off";
    "node.velocity_limit_clear_topic" => node.velocity_limit_clear_topic: String, Rule::Any, "topic of its VelocityLimitClearCommand output, sent when the car has passed the field";
    "node.velocity_limit_margin_m" => node.velocity_limit_margin_m: f64, Rule::Between(0.0, 1000.0), "distance added to the braking distance at node.comfortable_deceleration_mps2 before a limit is sent (m)";
    "node.velocity_limit_use_constraints" => node.velocity_limit_use_constraints: bool, Rule::Any, "use_constraints of the limits sent: the planner applies the acceleration and jerk constraints below";
    "node.velocity_limit_min_acceleration_mps2" => node.velocity_limit_min_acceleration_mps2: f64, Rule::Between(-20.0, 0.0), "constraints.min_acceleration of the limits sent (m/s^2)";
    "node.velocity_limit_max_acceleration_mps2" => node.velocity_limit_max_acceleration_mps2: f64, Rule::Between(0.0, 20.0), "constraints.max_acceleration of the limits sent (m/s^2)";
    "node.velocity_limit_min_jerk_mps3" => node.velocity_limit_min_jerk_mps3: f64, Rule::Between(-50.0, 0.0), "constraints.min_jerk of the limits sent (m/s^3)";
    "node.velocity_limit_max_jerk_mps3" => node.velocity_limit_max_jerk_mps3: f64, Rule::Between(0.0, 50.0), "constraints.max_jerk of the limits sent (m/s^3)";
}

impl Config {
    /// Sets parameter `name` to `value` if the result is valid as a whole; otherwise leaves
    /// the configuration unchanged and says why.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        let mut next = self.clone();
        next.set_field(name, value)?;
        next.validate().map_err(|reason| ParamError::OutOfRange {
            name: name.to_string(),
            reason,
        })?;
        *self = next;
        Ok(())
    }

    /// Applies a set of values in order; stops at the first error (nothing is applied then).
    /// ROS 2's built-in `use_sim_time` is checked (a bool) and left to the ROS layer
    /// ([`ParamSet::use_sim_time`]).
    pub fn apply(&mut self, values: &ParamSet) -> Result<(), ParamError> {
        values.use_sim_time()?;
        let own: Vec<(&String, &ParamValue)> = values
            .values
            .iter()
            .filter(|(name, _)| name.as_str() != USE_SIM_TIME)
            .collect();
        let mut next = self.clone();
        for (name, value) in &own {
            next.set_field(name, value)?;
        }
        if let Err(reason) = next.validate() {
            // Name the value at fault: the first one that is refused on its own, else (a pair
            // such as a bound's min above its max) all of them.
            let alone = own.iter().find(|(name, value)| {
                let mut one = self.clone();
                one.set(name, value).is_err()
            });
            let name = match alone {
                Some((name, _)) => name.to_string(),
                None => own
                    .iter()
                    .map(|(name, _)| name.as_str())
                    .collect::<Vec<_>>()
                    .join("', '"),
            };
            return Err(ParamError::OutOfRange { name, reason });
        }
        *self = next;
        Ok(())
    }

    /// Cross-parameter checks: what a single range rule cannot see.
    fn validate(&self) -> Result<(), String> {
        Vehicle::new(self.vehicle.clone())
            .map_err(|e| format!("makes the vehicle invalid: {e}"))?;
        self.simulation.kernel.check().map_err(|e| e.to_string())?;
        self.bounds
            .validate()
            .map_err(|e| format!("makes the bounds invalid: {e}"))?;
        self.optimiser
            .validate()
            .map_err(|e| format!("makes the optimiser invalid: {e}"))?;
        self.objective_config(self.bounds.speed_mps.max)
            .validate()
            .map_err(|e| format!("makes the objective invalid: {e}"))?;
        let rate_dt = self.stiffest_rate_per_s() * self.simulation.dt_s;
        // NaN (a NaN parameter) is refused as well.
        if rate_dt.is_nan() || rate_dt > MAX_RATE_DT {
            return Err(format!(
                "makes fixed-step RK4 unsafe: simulation.dt_s ({} s) times the stiffest wheel mode's rate ({:.1} 1/s: sqrt(k/m) of tyre and spring at {} m compression plus the largest damping over the unsprung mass) is {rate_dt:.3}, over {MAX_RATE_DT}",
                self.simulation.dt_s,
                self.stiffest_rate_per_s(),
                STIFFNESS_REFERENCE_DEFLECTION_M
            ));
        }
        Ok(())
    }

    /// The objective's settings with the speed range of J: v_lo the speed bound's minimum,
    /// v_hi `speed_max_mps` (the bound's maximum, lowered to a road limit where there is one).
    pub fn objective_config(&self, speed_max_mps: f64) -> ObjectiveConfig {
        ObjectiveConfig {
            speed_range: crate::objective::SpeedRange {
                low_mps: self.bounds.speed_mps.min,
                high_mps: speed_max_mps,
            },
            ..self.objective
        }
    }

    /// A bound on the magnitude of the fastest eigenvalue of the linearised model (1/s): per
    /// axle, sqrt(k/m_u) + c/m_u for the wheel between tyre and suspension spring, with k the
    /// tangent stiffness of both springs at [`STIFFNESS_REFERENCE_DEFLECTION_M`] and c the
    /// largest damping the bounds allow (max(1, ρ) × damper maximum, plus the tyre's). The
    /// body modes are far slower (their mass is ~20 times the wheel's).
    pub fn stiffest_rate_per_s(&self) -> f64 {
        let v = &self.vehicle;
        // Tangent stiffness of F(δ) = 100^(n−1)·k·δ^n (docs/model.md, Eq. 3) at δ_ref.
        let tangent = |k: f64, n: f64| {
            n * 100f64.powf(n - 1.0) * k * STIFFNESS_REFERENCE_DEFLECTION_M.powf(n - 1.0)
        };
        let rho = v.compression_ratio.max(1.0);
        let axle = |m: f64, kt: f64, nt: f64, ks: f64, ns: f64, c_max: f64, ct: f64| {
            ((tangent(kt, nt) + tangent(ks, ns)) / m).sqrt() + (rho * c_max + ct) / m
        };
        let front = axle(
            v.front_unsprung_mass_kg,
            v.front_tyre_stiffness_n_per_m,
            v.front_tyre_exponent,
            v.front_spring_stiffness_n_per_m,
            v.front_spring_exponent,
            self.bounds.damping_front_ns_per_m.max,
            v.front_tyre_damping_ns_per_m,
        );
        let rear = axle(
            v.rear_unsprung_mass_kg,
            v.rear_tyre_stiffness_n_per_m,
            v.rear_tyre_exponent,
            v.rear_spring_stiffness_n_per_m,
            v.rear_spring_exponent,
            self.bounds.damping_rear_ns_per_m.max,
            v.rear_tyre_damping_ns_per_m,
        );
        front.max(rear)
    }

    /// All parameters with their current values, in table order.
    pub fn to_params(&self) -> Vec<(&'static str, ParamValue)> {
        PARAMETERS
            .iter()
            .filter_map(|spec| self.get(spec.name).map(|v| (spec.name, v)))
            .collect()
    }

    /// The configuration of a parameter file: defaults overridden by the values of its
    /// sections for [`NODE_NAME`]; a file with none is an error, not the defaults (the
    /// offline commands' `--params-file`).
    pub fn from_file(path: &std::path::Path) -> Result<Config, ParamError> {
        let file = ParamFile::read(path)?;
        let Some(set) = file.for_node(NODE_NAME)? else {
            return Err(ParamError::NoSection {
                path: path.display().to_string(),
                what: file.missing_section(NODE_NAME).unwrap_or_default(),
            });
        };
        let mut config = Config::default();
        config.apply(&set)?;
        Ok(config)
    }

    /// Every parameter as a Markdown table row: name, type, value, rule, description. Values
    /// are rounded for reading (see [`ParamValue::rounded`]); every speed (a name ending in
    /// `_mps`) also in km/h; the rule of a [`STARTUP_ONLY`] one says so.
    pub fn to_markdown(&self) -> String {
        let mut out = String::from(
            "| name | type | default | range | description |\n|---|---|---|---|---|\n",
        );
        for spec in PARAMETERS {
            let value = self.get(spec.name);
            let shown = value.as_ref().map(ParamValue::rounded).unwrap_or_default();
            let kmh = value
                .as_ref()
                .and_then(|v| speed_kmh_note(spec.name, v))
                .map(|note| format!(" ({note})"))
                .unwrap_or_default();
            let startup = if spec.startup_only() {
                "; read at start-up only"
            } else {
                ""
            };
            out += &format!(
                "| `{}` | {} | `{shown}`{kmh} | {}{startup} | {} |\n",
                spec.name, spec.type_name, spec.rule, spec.description
            );
        }
        out
    }

    /// The configuration as a ROS 2 parameter file for [`NODE_NAME`].
    pub fn to_yaml(&self) -> String {
        let mut out = format!("{NODE_NAME}:\n  ros__parameters:\n");
        let mut section = "";
        for (name, value) in self.to_params() {
            let (head, leaf) = name.split_once('.').unwrap_or(("", name));
            if head != section {
                out.push_str(&format!("    {head}:\n"));
                section = head;
            }
            // Exact values (a file must reproduce the configuration), speeds noted in km/h.
            match speed_kmh_note(name, &value) {
                Some(note) => out.push_str(&format!("      {leaf}: {value}  # {note}\n")),
                None => out.push_str(&format!("      {leaf}: {value}\n")),
            }
        }
        out
    }
}

/// Parameter values by dotted name, as read from a file or the command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParamSet {
    /// The values, by full dotted name.
    pub values: BTreeMap<String, ParamValue>,
}

/// ROS 2's built-in parameter that puts a node on the simulated clock of `/clock` (bool).
/// Every ROS 2 node has it and a launch may give it to all of them (Autoware's does), so a
/// parameter file or `-p` may set it; it is not part of [`Config`]: the node hands it to the
/// ROS layer, which owns it at run time.
pub const USE_SIM_TIME: &str = "use_sim_time";

impl ParamSet {
    /// The value of [`USE_SIM_TIME`] in the set (None if not given); an error if it is not a
    /// bool.
    pub fn use_sim_time(&self) -> Result<Option<bool>, ParamError> {
        self.values
            .get(USE_SIM_TIME)
            .map(|v| bool::from_value(USE_SIM_TIME, v))
            .transpose()
    }

    /// Reads the parameters of `node` from a ROS 2 parameter file's text: see
    /// [`ParamFile::for_node`]. No section for `node` gives an empty set.
    pub fn from_yaml_str(text: &str, node: &str) -> Result<ParamSet, ParamError> {
        Ok(ParamFile::parse(text)?.for_node(node)?.unwrap_or_default())
    }

    /// Reads the parameters of `node` from a ROS 2 parameter file.
    pub fn from_file(path: &std::path::Path, node: &str) -> Result<ParamSet, ParamError> {
        Ok(ParamFile::read(path)?.for_node(node)?.unwrap_or_default())
    }
}

/// The key of a node's parameters in a ROS 2 parameter file.
const PARAMS_KEY: &str = "ros__parameters";

/// A ROS 2 parameter file's node sections, in file order: each node key with its
/// `ros__parameters` map. As rcl reads a file, namespace keys may nest above a node's key
/// (`car:` / `speed_advisor:` / `ros__parameters:` is the key `car/speed_advisor`), and a
/// value anywhere above `ros__parameters` makes the whole file invalid.
#[derive(Clone, Debug, Default)]
pub struct ParamFile {
    sections: Vec<(String, Yaml)>,
}

impl ParamFile {
    /// Parses a parameter file's text.
    pub fn parse(text: &str) -> Result<ParamFile, ParamError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| ParamError::Syntax {
            what: e.to_string(),
        })?;
        let mut file = ParamFile::default();
        match docs.first() {
            None => {}
            Some(Yaml::Hash(top)) => file.collect("", top)?,
            Some(_) => {
                return Err(ParamError::Syntax {
                    what: "top level must be a map of node names".into(),
                })
            }
        }
        Ok(file)
    }

    /// Reads and parses a parameter file.
    pub fn read(path: &std::path::Path) -> Result<ParamFile, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::parse(&text)
    }

    /// Adds the sections under the namespace key `prefix` ("" at the top level).
    fn collect(&mut self, prefix: &str, map: &yaml_rust2::yaml::Hash) -> Result<(), ParamError> {
        for (key, value) in map {
            let Some(key) = key.as_str() else {
                return Err(ParamError::Syntax {
                    what: "node names must be strings".into(),
                });
            };
            if key == PARAMS_KEY {
                if prefix.is_empty() {
                    return Err(ParamError::Syntax {
                        what: format!("{PARAMS_KEY} must be under a node name"),
                    });
                }
                if !matches!(value, Yaml::Hash(_)) {
                    return Err(ParamError::Syntax {
                        what: format!("section '{prefix}' has no {PARAMS_KEY} map"),
                    });
                }
                self.sections.push((prefix.to_string(), value.clone()));
                continue;
            }
            let path = if prefix.is_empty() {
                key.to_string()
            } else {
                format!("{prefix}/{key}")
            };
            let Yaml::Hash(inner) = value else {
                return Err(ParamError::Syntax {
                    what: format!("'{path}' holds a value before any {PARAMS_KEY}"),
                });
            };
            self.collect(&path, inner)?;
        }
        Ok(())
    }

    /// The node keys, in file order (nested keys joined with `/`).
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.sections.iter().map(|(key, _)| key.as_str())
    }

    /// What the file says to `node` when it names no section for it (so gives it nothing,
    /// as in rcl): "no section for the node /NAME (its node keys: ...)"; `None` if a section
    /// names it. A misspelt or wrong-namespace key is otherwise silent.
    pub fn missing_section(&self, node: &str) -> Option<String> {
        if self.sections_for(node).next().is_some() {
            return None;
        }
        let keys: Vec<&str> = self.keys().collect();
        let keys = if keys.is_empty() {
            "none".to_string()
        } else {
            keys.join(", ")
        };
        Some(format!(
            "no section for the node {} (its node keys: {keys})",
            fully_qualified(node)
        ))
    }

    /// The parameters of `node`, nested maps flattened to dotted names; `None` if no section
    /// names it. `node` is the node's name, or its fully qualified name
    /// (`/car/speed_advisor`). Read, in file order, later values over earlier ones: the
    /// sections `NAME:` and `/NAME:` (in any namespace), and every section whose key matches
    /// the fully qualified name as rcl matches them ([`node_key_matches`]: `/**`,
    /// `/car/speed_advisor`, `/**/speed_advisor`, `/*/speed_advisor`).
    pub fn for_node(&self, node: &str) -> Result<Option<ParamSet>, ParamError> {
        let mut found = None;
        for params in self.sections_for(node) {
            flatten(
                "",
                params,
                &mut found.get_or_insert_with(ParamSet::default).values,
            )?;
        }
        Ok(found)
    }

    /// The `ros__parameters` maps of the sections that name `node` ([`ParamFile::for_node`]),
    /// in file order.
    fn sections_for<'a>(&'a self, node: &str) -> impl Iterator<Item = &'a Yaml> + 'a {
        let fqn = fully_qualified(node);
        let name = fqn.rsplit('/').next().unwrap_or_default().to_string();
        let slash = format!("/{name}");
        self.sections
            .iter()
            .filter(move |(key, _)| *key == name || *key == slash || node_key_matches(key, &fqn))
            .map(|(_, params)| params)
    }
}

/// `node` as a fully qualified name: a bare name is in the root namespace.
fn fully_qualified(node: &str) -> String {
    if node.starts_with('/') {
        node.to_string()
    } else {
        format!("/{node}")
    }
}

/// Whether a parameter file's node key names the node of fully qualified name `fqn`, as rcl
/// reads the keys: a missing leading `/` is implied, `*` stands for one name token and `**`
/// for any number of them (none included).
pub fn node_key_matches(key: &str, fqn: &str) -> bool {
    fn tokens(s: &str) -> Vec<&str> {
        s.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn matches(pattern: &[&str], name: &[&str]) -> bool {
        match pattern.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|i| matches(rest, &name[i..])),
            Some((&token, rest)) => name
                .split_first()
                .is_some_and(|(&n, tail)| (token == "*" || token == n) && matches(rest, tail)),
        }
    }
    matches(&tokens(key), &tokens(fqn))
}

fn flatten(
    prefix: &str,
    y: &Yaml,
    out: &mut BTreeMap<String, ParamValue>,
) -> Result<(), ParamError> {
    match y {
        Yaml::Hash(map) => {
            for (k, v) in map {
                let key = match k {
                    Yaml::String(s) => s.clone(),
                    Yaml::Integer(i) => i.to_string(),
                    _ => {
                        return Err(ParamError::Syntax {
                            what: format!("bad key under '{prefix}'"),
                        })
                    }
                };
                let name = if prefix.is_empty() {
                    key
                } else {
                    format!("{prefix}.{key}")
                };
                flatten(&name, v, out)?;
            }
            Ok(())
        }
        _ if prefix.is_empty() => Err(ParamError::Syntax {
            what: "ros__parameters must be a map".into(),
        }),
        _ => {
            let value = from_yaml(y).map_err(|what| ParamError::Syntax {
                what: format!("parameter '{prefix}': {what}"),
            })?;
            out.insert(prefix.to_string(), value);
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_round_trips() {
        let config = Config::default();
        let text = config.to_yaml();
        let set = ParamSet::from_yaml_str(&text, NODE_NAME).unwrap();
        assert_eq!(set.values.len(), PARAMETERS.len());
        let mut back = Config::default();
        back.vehicle.body_mass_kg = 1.0;
        back.apply(&set).unwrap();
        assert_eq!(back, config);
    }

    #[test]
    fn bundled_default_file_is_complete_and_default() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("params/default.yaml");
        let set = ParamSet::from_file(&path, NODE_NAME).unwrap();
        for spec in PARAMETERS {
            assert!(
                set.values.contains_key(spec.name),
                "{} missing from params/default.yaml",
                spec.name
            );
        }
        assert_eq!(Config::from_file(&path).unwrap(), Config::default());
    }

    #[test]
    fn errors_name_the_parameter() {
        let mut c = Config::default();
        let e = c
            .set("vehicle.body_mass", &ParamValue::Double(1.0))
            .unwrap_err();
        assert!(matches!(e, ParamError::Unknown { .. }));
        let e = c
            .set("vehicle.body_mass_kg", &ParamValue::String("heavy".into()))
            .unwrap_err();
        assert!(e.to_string().contains("vehicle.body_mass_kg"), "{e}");
        let e = c
            .set("vehicle.body_mass_kg", &ParamValue::Double(-3.0))
            .unwrap_err();
        assert!(e.to_string().contains("vehicle.body_mass_kg"), "{e}");
        assert_eq!(c, Config::default(), "refused changes leave the old values");
        c.set("vehicle.body_mass_kg", &ParamValue::Integer(1200))
            .unwrap();
        assert_eq!(c.vehicle.body_mass_kg, 1200.0);
    }

    #[test]
    fn use_sim_time_is_checked_and_left_to_the_ros_layer() {
        let text = |extra: &str| {
            format!("speed_advisor:\n  ros__parameters:\n    use_sim_time: true\n{extra}")
        };
        let set = ParamSet::from_yaml_str(&text(""), NODE_NAME).unwrap();
        assert_eq!(set.use_sim_time().unwrap(), Some(true));
        let mut c = Config::default();
        c.apply(&set).unwrap();
        assert_eq!(c, Config::default());
        // A pair at fault is still named, not the built-in beside it.
        let set = ParamSet::from_yaml_str(
            &text("    bounds:\n      speed_min_mps: 9.0\n      speed_max_mps: 8.0\n"),
            NODE_NAME,
        )
        .unwrap();
        let e = c.apply(&set).unwrap_err().to_string();
        assert!(
            e.starts_with("parameter 'bounds.speed_max_mps', 'bounds.speed_min_mps' "),
            "{e}"
        );
        let mut set = ParamSet::default();
        set.values
            .insert(USE_SIM_TIME.into(), ParamValue::String("yes".into()));
        assert!(matches!(c.apply(&set), Err(ParamError::WrongType { .. })));
        assert_eq!(ParamSet::default().use_sim_time().unwrap(), None);
    }

    #[test]
    fn wildcard_and_other_nodes() {
        let text = "/**:\n  ros__parameters:\n    simulation:\n      dt_s: 0.0005\nother:\n  ros__parameters:\n    x: 1\n";
        let set = ParamSet::from_yaml_str(text, NODE_NAME).unwrap();
        assert_eq!(set.values.len(), 1);
        assert_eq!(set.values["simulation.dt_s"], ParamValue::Double(0.0005));
    }

    #[test]
    fn sections_are_read_for_the_fully_qualified_name_as_rcl_reads_them() {
        let section = |key: &str, dt: &str| {
            format!("{key}:\n  ros__parameters:\n    simulation:\n      dt_s: {dt}\n")
        };
        let dt = |text: &str, node: &str| {
            ParamSet::from_yaml_str(text, node)
                .unwrap()
                .values
                .get("simulation.dt_s")
                .cloned()
        };
        for key in [
            "/car/speed_advisor",
            "car/speed_advisor",
            "/**/speed_advisor",
            "/*/speed_advisor",
            "/car/*",
            "/**",
            "speed_advisor",
            "/speed_advisor",
        ] {
            assert_eq!(
                dt(&section(key, "0.0005"), "/car/speed_advisor"),
                Some(ParamValue::Double(0.0005)),
                "{key}"
            );
        }
        for key in [
            "/bus/speed_advisor",
            "/car/other",
            "/*",
            "/car/speed_advisor/x",
        ] {
            assert_eq!(
                dt(&section(key, "0.0005"), "/car/speed_advisor"),
                None,
                "{key}"
            );
        }
        // In the root namespace, `/*/speed_advisor` needs a namespace token; `/**/...` not.
        assert_eq!(
            dt(&section("/*/speed_advisor", "0.0005"), "speed_advisor"),
            None
        );
        assert_eq!(
            dt(&section("/**/speed_advisor", "0.0005"), "speed_advisor"),
            Some(ParamValue::Double(0.0005))
        );
        // Several sections: in file order, the later wins.
        let text = section("/**", "0.0005") + &section("/car/speed_advisor", "0.00025");
        assert_eq!(
            dt(&text, "/car/speed_advisor"),
            Some(ParamValue::Double(0.00025))
        );
    }

    #[test]
    fn namespace_keys_nest_above_the_node_key_as_in_rcl() {
        let text = "car:\n  speed_advisor:\n    ros__parameters:\n      simulation:\n        dt_s: 0.0005\n\
                    \x20 other:\n    ros__parameters:\n      x: 1\n\
                    /**:\n  speed_advisor:\n    ros__parameters:\n      simulation:\n        settle_s: 3.0\n";
        let file = ParamFile::parse(text).unwrap();
        assert_eq!(
            file.keys().collect::<Vec<_>>(),
            ["car/speed_advisor", "car/other", "/**/speed_advisor"]
        );
        let set = file.for_node("/car/speed_advisor").unwrap().unwrap();
        assert_eq!(set.values.len(), 2, "{set:?}");
        assert_eq!(set.values["simulation.dt_s"], ParamValue::Double(0.0005));
        assert_eq!(set.values["simulation.settle_s"], ParamValue::Double(3.0));
        // Another namespace: only the wildcard section.
        let set = file.for_node("/bus/speed_advisor").unwrap().unwrap();
        assert_eq!(
            set.values.keys().collect::<Vec<_>>(),
            ["simulation.settle_s"]
        );
        assert!(file.missing_section("/car/speed_advisor").is_none());
        assert!(file.for_node("/car/else").unwrap().is_none());
        assert_eq!(
            file.missing_section("/car/else").unwrap(),
            "no section for the node /car/else (its node keys: car/speed_advisor, car/other, \
             /**/speed_advisor)"
        );
        assert_eq!(
            ParamFile::parse("")
                .unwrap()
                .missing_section("speed_advisor")
                .unwrap(),
            "no section for the node /speed_advisor (its node keys: none)"
        );
    }

    #[test]
    fn a_value_above_ros_parameters_invalidates_the_file_as_in_rcl() {
        for (text, what) in [
            (
                "other:\n  speed: 3\nspeed_advisor:\n  ros__parameters: {}\n",
                "'other/speed' holds a value before any ros__parameters",
            ),
            ("speed_advisor: 3\n", "'speed_advisor' holds a value"),
            (
                "ros__parameters:\n  x: 1\n",
                "ros__parameters must be under a node name",
            ),
            (
                "car:\n  speed_advisor:\n    ros__parameters: 3\n",
                "section 'car/speed_advisor' has no ros__parameters map",
            ),
            ("[1, 2]\n", "top level must be a map"),
        ] {
            let e = ParamSet::from_yaml_str(text, NODE_NAME).unwrap_err();
            assert!(
                matches!(&e, ParamError::Syntax { what: w } if w.starts_with(what)),
                "{text:?}: {e}"
            );
        }
    }

    #[test]
    fn command_line_values_parse_as_yaml() {
        assert_eq!(ParamValue::parse("3").unwrap(), ParamValue::Integer(3));
        assert_eq!(ParamValue::parse("3.5").unwrap(), ParamValue::Double(3.5));
        assert_eq!(ParamValue::parse("true").unwrap(), ParamValue::Bool(true));
        assert_eq!(
            ParamValue::parse("[1, 2.5]").unwrap(),
            ParamValue::DoubleArray(vec![1.0, 2.5])
        );
        assert_eq!(
            ParamValue::parse("abc").unwrap(),
            ParamValue::String("abc".into())
        );
    }

    #[test]
    fn values_for_reading_are_rounded_and_speeds_noted_in_km_h() {
        assert_eq!(round_for_reading(2.7777777777777777), "2.778");
        assert_eq!(round_for_reading(13.88888888888889), "13.89");
        assert_eq!(round_for_reading(0.7193999999999999), "0.7194");
        assert_eq!(round_for_reading(1180.0), "1180");
        assert_eq!(round_for_reading(0.001), "0.001");
        assert_eq!(ParamValue::Double(1180.0).rounded(), "1180.0");
        assert_eq!(ParamValue::Double(633.615).rounded(), "633.615");
        assert_eq!(ParamValue::Double(10.0 / 3.6).rounded(), "2.778");
        assert_eq!(
            ParamValue::DoubleArray(vec![0.1, 1.0 / 3.0]).rounded(),
            "[0.1, 0.3333]"
        );
        assert_eq!(ParamValue::Integer(64).rounded(), "64");
        let speed = ParamValue::Double(50.0 / 3.6);
        assert_eq!(
            speed_kmh_note("node.road_speed_limit_mps", &speed).as_deref(),
            Some("50 km/h")
        );
        assert_eq!(speed_kmh_note("comfort.mtvv_limit_mps2", &speed), None);
        let md = Config::default().to_markdown();
        let row = md
            .lines()
            .find(|l| l.starts_with("| `node.fallback_speed_mps`"))
            .unwrap();
        assert!(row.contains("| `2.778` (10 km/h) |"), "{row}");
        // Every speed row carries km/h, no other row does.
        for spec in PARAMETERS {
            let row = md
                .lines()
                .find(|l| l.starts_with(&format!("| `{}` |", spec.name)))
                .unwrap();
            assert_eq!(
                row.contains(" km/h) |"),
                spec.name.ends_with("_mps"),
                "{row}"
            );
        }
        // The YAML keeps exact values, with the km/h as a comment.
        let yaml = Config::default().to_yaml();
        assert!(
            yaml.contains("      fallback_speed_mps: 2.7777777777777777  # 10 km/h\n"),
            "{yaml}"
        );
    }
}
