//! The ROS 2 node: a thin adapter between DDS (ros2-client on tokio) and the pure
//! [`Advisor`](crate::advisor::Advisor).
//!
//! Threads: the tokio runtime runs the ros2-client spinner (parameter services, graph), the
//! subscription, the publishers, timers and signals; two worker threads run the advisor's
//! CPU-heavy jobs, so the runtime never blocks on them: one only the first advice of new
//! bumps (on its own thread and rayon's global pool), the other anything (refinement above
//! all, on a rayon pool of its own that runs `node.refinement_nice` nice steps below the
//! node), so that the node's DDS traffic, the first advice of the next bump and the rest of
//! the stack go first. The advisor's state sits behind a mutex that is only held for bookkeeping,
//! never during a job.

pub mod autoware;
pub mod clock;
pub mod diagnostics;
pub mod logging;
pub mod play;
pub mod recorder;
pub mod ros_args;
pub mod warm;
pub mod wire;

use crate::advisor::{Advisor, AdvisorSettings, Lane, SettingsError, Stats};
use crate::bag::{Channel, LogTopics};
use crate::msgs::{self, OptimiserTrace, SpeedAdvisory, SpeedBump, Time, TopicQos};
use crate::params::{Config, ParamSpec, ParamType, ParamValue, Rule, STARTUP_ONLY};
use clock::unix_ns;
use diagnostics::{advisor_status, DiagnosticArray};
use futures::StreamExt;
use ros2_client::log::LogLevel;
use ros2_client::parameters::{NumericRange, ParameterDescriptor, ParameterType};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue,
    QosProfile,
};
use ros_args::RosArgs;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use thiserror::Error;
use tokio::sync::mpsc;

/// Capacity of the channel from the workers to the DDS side (messages): advisories wait for
/// room, traces beyond it are dropped and counted (`dropped_traces` on /diagnostics).
pub const OUTPUT_CHANNEL_CAPACITY: usize = 256;

/// The node's default name in the ROS graph.
pub const DEFAULT_NODE_NAME: &str = crate::params::NODE_NAME;

/// Why the node cannot start or run.
#[derive(Debug, Error)]
pub enum NodeError {
    /// ROS_DOMAIN_ID is not a domain id.
    #[error("ROS_DOMAIN_ID must be an integer in 0..=232, got '{0}'")]
    DomainId(String),
    /// A name (node, namespace or topic) is not a valid ROS name.
    #[error("invalid ROS name '{name}': {reason}")]
    Name {
        /// The name given.
        name: String,
        /// Why.
        reason: String,
    },
    /// DDS entity creation failed.
    #[error("DDS: {0}")]
    Dds(String),
    /// The parameters cannot drive the advisor.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The run log cannot be started.
    #[error("run log in node.log_directory: {0}")]
    RunLog(String),
    /// The worker thread failed.
    #[error("worker thread: {0}")]
    Worker(String),
    /// A ROS argument asks for something this node cannot do.
    #[error("{0}")]
    Unsupported(String),
    /// A `replay --publish` option is out of range.
    #[error("invalid play option {0}")]
    PlayOption(#[from] play::InvalidPlayOption),
    /// A parameter the ROS layer reads (use_sim_time) is invalid.
    #[error(transparent)]
    Params(#[from] crate::params::ParamError),
}

/// The domain id from `ROS_DOMAIN_ID` (unset or empty = 0), as rcl reads it.
pub fn domain_id_from_env(value: Option<&str>) -> Result<u16, NodeError> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(v) => v
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| NodeError::DomainId(v.to_string())),
    }
}

/// The ros2-client value of a parameter value.
pub fn to_ros(value: &ParamValue) -> ParameterValue {
    match value {
        ParamValue::Bool(v) => ParameterValue::Boolean(*v),
        ParamValue::Integer(v) => ParameterValue::Integer(*v),
        ParamValue::Double(v) => ParameterValue::Double(*v),
        ParamValue::String(v) => ParameterValue::String(v.clone()),
        ParamValue::DoubleArray(v) => ParameterValue::DoubleArray(v.clone()),
    }
}

/// The parameter value of a ros2-client value, or a reason if the type has no counterpart.
pub fn from_ros(value: &ParameterValue) -> Result<ParamValue, String> {
    Ok(match value {
        ParameterValue::Boolean(v) => ParamValue::Bool(*v),
        ParameterValue::Integer(v) => ParamValue::Integer(*v),
        ParameterValue::Double(v) => ParamValue::Double(*v),
        ParameterValue::String(v) => ParamValue::String(v.clone()),
        ParameterValue::DoubleArray(v) => ParamValue::DoubleArray(v.clone()),
        ParameterValue::IntegerArray(v) => {
            ParamValue::DoubleArray(v.iter().map(|x| *x as f64).collect())
        }
        other => return Err(format!("unsupported parameter type {other:?}")),
    })
}

/// The advisor's settings of a configuration.
pub fn settings_of(config: &Config) -> Result<AdvisorSettings, SettingsError> {
    AdvisorSettings::new(config, config.bounds, config.optimiser)
}

/// Checks a runtime parameter change: the whole configuration must stay valid, and the
/// start-up-only parameters cannot change. Returns the new configuration.
pub fn check_change(config: &Config, name: &str, value: &ParameterValue) -> Result<Config, String> {
    let value = from_ros(value).map_err(|e| format!("parameter '{name}': {e}"))?;
    if STARTUP_ONLY.contains(&name) && config.get(name).as_ref() != Some(&value) {
        return Err(format!(
            "parameter '{name}' is read at start-up only; restart the node to change it"
        ));
    }
    let mut next = config.clone();
    next.set(name, &value).map_err(|e| e.to_string())?;
    settings_of(&next).map_err(|e| format!("parameter '{name}': {e}"))?;
    Ok(next)
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic elsewhere must not take the node down with a poisoned lock.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The node's log: through the `log` facade, whose sink ([`logging`]) writes to stderr and
/// to rosout.
struct Log;

impl Log {
    fn log(&self, level: LogLevel, msg: &str) {
        let level = match level {
            LogLevel::Fatal | LogLevel::Error => log::Level::Error,
            LogLevel::Warn => log::Level::Warn,
            LogLevel::Info => log::Level::Info,
            LogLevel::Debug => log::Level::Debug,
        };
        log::log!(target: "speed_advisor::node", level, "{msg}");
    }
}

/// Says on rosout what the run log's recorder reports.
fn report(log: &Log, event: Option<recorder::Event>) {
    match event {
        Some(recorder::Event::Failed(cause)) => log.log(
            LogLevel::Error,
            &format!("run log: {cause}; advice goes on, retrying"),
        ),
        Some(recorder::Event::Resumed(path)) => log.log(
            LogLevel::Info,
            &format!("run log: logging to {}", path.display()),
        ),
        None => {}
    }
}

/// Stamps, records and publishes one advisory.
async fn send_advisory(
    publisher: &ros2_client::Publisher<SpeedAdvisory>,
    recorder: &mut recorder::Recorder,
    log: &Log,
    stamp: Time,
    mut advisory: SpeedAdvisory,
) {
    advisory.header.stamp = stamp;
    let now_ns = unix_ns();
    let event = recorder.record(now_ns, "record an advisory", |l| {
        l.write_advisory(&advisory, now_ns)
    });
    report(log, event);
    if let Err(e) = publisher.async_publish(advisory).await {
        log.log(LogLevel::Error, &format!("cannot publish advisory: {e:?}"));
    }
}

/// What the tokio side and the worker share.
struct Shared {
    advisor: Mutex<Advisor>,
    /// Work may be waiting; with `wake`.
    pending: Mutex<bool>,
    wake: Condvar,
    stop: AtomicBool,
    config: Mutex<Config>,
    /// Bumped on each accepted parameter change.
    config_version: AtomicU64,
    /// ROS time for stamps, and the advisor's time.
    clock: clock::Clock,
    /// Outputs (traces) dropped because the channel to the DDS side was full.
    dropped_outputs: AtomicU64,
}

impl Shared {
    fn now_s(&self) -> f64 {
        self.clock.now_s()
    }

    fn notify(&self) {
        *lock(&self.pending) = true;
        self.wake.notify_all();
    }
}

/// What the worker hands to the tokio side.
enum Output {
    Advisory(SpeedAdvisory),
    Trace(OptimiserTrace),
}

/// A rayon pool of as many threads as cores (named `name-0`, `name-1`, ...), each `nice` nice
/// steps below the thread that makes it ([`lower_this_thread`]: the pool's threads are made
/// here, so nothing else is lowered). A nice value the system refuses is logged, not fatal.
fn compute_pool(name: &'static str, nice: u32) -> rayon::ThreadPoolBuilder {
    rayon::ThreadPoolBuilder::new()
        .thread_name(move |i| format!("{name}-{i}"))
        .start_handler(move |_| lower_this_thread(name, nice))
}

/// Lowers the calling thread's priority by `nice` nice steps (Linux only: elsewhere the
/// nice value belongs to the whole process, which must not be lowered; a no-op there).
fn lower_this_thread(name: &str, nice: u32) {
    let Ok(increment) = i32::try_from(nice) else {
        return;
    };
    if increment == 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: nice(2) only changes the calling thread's own scheduling priority on
        // Linux. Its -1 is also a valid new value, so errno tells a failure apart.
        let failed = unsafe {
            *libc::__errno_location() = 0;
            libc::nice(increment) == -1 && *libc::__errno_location() != 0
        };
        if failed {
            log::warn!(
                "{name}: cannot lower this thread by {nice} nice steps: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    #[cfg(not(target_os = "linux"))]
    log::warn!("{name}: node.refinement_nice is {nice}, but only Linux lowers one thread");
}

/// The worker: takes jobs from the advisor, runs them unlocked (on `pool`, else on this
/// thread with rayon's global pool), hands back the results.
fn worker(
    shared: Arc<Shared>,
    lane: Lane,
    pool: Option<rayon::ThreadPool>,
    out: mpsc::Sender<Output>,
) {
    let mut version = shared.config_version.load(Ordering::SeqCst);
    while !shared.stop.load(Ordering::SeqCst) {
        let v = shared.config_version.load(Ordering::SeqCst);
        if v != version {
            version = v;
            let config = lock(&shared.config).clone();
            // The validator already accepted this configuration.
            if let Ok(settings) = settings_of(&config) {
                lock(&shared.advisor).set_settings(settings, shared.now_s());
            }
        }
        let job = lock(&shared.advisor).next_job_in(shared.now_s(), lane);
        match job {
            Some(job) => {
                let t0 = Instant::now();
                let result = match &pool {
                    Some(pool) => pool.install(|| job.run()),
                    None => job.run(),
                };
                let compute_s = t0.elapsed().as_secs_f64();
                let (advisories, traces) = {
                    let mut advisor = lock(&shared.advisor);
                    let advisories = advisor.complete(result, shared.now_s(), compute_s);
                    (advisories, advisor.take_traces())
                };
                // The result may be work for the other worker (a started search to refine):
                // wake it now rather than at its next timeout.
                shared.notify();
                let outputs = traces
                    .into_iter()
                    .map(Output::Trace)
                    .chain(advisories.into_iter().map(Output::Advisory));
                for o in outputs {
                    match o {
                        // Advice is never dropped: the worker waits for room (the DDS side
                        // drains the channel every loop pass).
                        Output::Advisory(_) => {
                            if out.blocking_send(o).is_err() {
                                return;
                            }
                        }
                        // A trace may go when the channel is full: counted, on /diagnostics.
                        Output::Trace(_) => match out.try_send(o) {
                            Ok(()) => {}
                            Err(mpsc::error::TrySendError::Full(_)) => {
                                shared.dropped_outputs.fetch_add(1, Ordering::Relaxed);
                            }
                            Err(mpsc::error::TrySendError::Closed(_)) => return,
                        },
                    }
                }
            }
            None => {
                let mut pending = lock(&shared.pending);
                if !*pending {
                    pending = shared
                        .wake
                        .wait_timeout(pending, Duration::from_millis(100))
                        .map(|(g, _)| g)
                        .unwrap_or_else(|p| p.into_inner().0);
                }
                *pending = false;
            }
        }
    }
}

/// What `ros2 param describe` answers for the parameter of `spec`: its description (with its
/// unit), its rule in words, a closed rule as the ROS range too, and read-only for a start-up
/// parameter ([`STARTUP_ONLY`]: a set is refused).
pub fn descriptor_of(spec: &ParamSpec) -> ParameterDescriptor {
    // ROS ranges are closed; a step of 0 means any value between.
    let range = match spec.rule {
        Rule::Between(lo, hi) if spec.type_name == <f64 as ParamType>::TYPE_NAME => {
            NumericRange::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            }
        }
        Rule::Between(lo, hi) if spec.type_name == <u64 as ParamType>::TYPE_NAME => {
            NumericRange::IntegerRange {
                from_value: lo as i64,
                to_value: hi as i64,
                step: 0,
            }
        }
        _ => NumericRange::NotSpecified,
    };
    let read_only = spec.startup_only();
    ParameterDescriptor {
        name: spec.name.to_string(),
        // The store answers with the value's type.
        param_type: ParameterType::NotSet,
        description: spec.description.to_string(),
        additional_constraints: match (spec.rule, read_only) {
            (Rule::Any, false) => String::new(),
            (Rule::Any, true) => "read at start-up only".to_string(),
            (rule, false) => format!("{rule}"),
            (rule, true) => format!("{rule}; read at start-up only"),
        },
        read_only,
        dynamic_typing: false,
        range,
    }
}

/// The ros2-client profile of one of the interface's QoS (reliable, keep last `depth`).
pub fn qos_profile(qos: TopicQos) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(match qos.durability {
            msgs::Durability::Volatile => Durability::Volatile,
            msgs::Durability::TransientLocal => Durability::TransientLocal,
        })
        .history(History::KeepLast { depth: qos.depth })
}

/// Creates the DDS topic `name` of one of the interface's channels, with that channel's ROS
/// type and QoS ([`Channel`]): the one table the run logs' offered QoS also comes from.
pub fn channel_topic(
    node: &Node,
    name: &Name,
    channel: Channel,
) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
    let type_name = channel.type_name();
    // `package/msg/Type`, as every entry of the table is.
    let (package, type_base) = type_name.split_once("/msg/").unwrap_or(("", type_name));
    node.create_topic(
        name,
        MessageTypeName::new(package, type_base),
        &qos_profile(channel.qos()),
    )
    .map_err(|e| NodeError::Dds(format!("cannot create the topic {name}: {e:?}")))
}

/// The ros2-client context on the domain `ROS_DOMAIN_ID` names (unset = 0).
pub fn context_from_env() -> Result<(Context, u16), NodeError> {
    let domain_id = domain_id_from_env(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
        .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
    Ok((context, domain_id))
}

/// The absolute topic name of `raw` after remapping, resolved in `namespace`.
// Always absolute: ros2-client 0.12 turns a relative name in the root namespace into
// `rt//name`, which no other DDS participant would match.
pub fn topic_name(raw: &str, args: &RosArgs, namespace: &str) -> Result<Name, NodeError> {
    let full = ros_args::resolve_name(&args.remap_topic(raw, namespace), namespace);
    Name::parse(&full).map_err(|e| NodeError::Name {
        name: full.clone(),
        reason: format!("{e:?}"),
    })
}

/// Runs the node until SIGINT or SIGTERM: `config` is the start-up configuration (defaults,
/// parameter files and `-p` already applied), `args` the ROS arguments (names, remaps,
/// logging). Must be called inside a multi-threaded tokio runtime.
pub async fn run(config: Config, args: RosArgs) -> Result<(), NodeError> {
    if let Some(enclave) = &args.enclave {
        return Err(NodeError::Unsupported(format!(
            "DDS security is not supported (--enclave {enclave}): run without an enclave"
        )));
    }

    let settings = settings_of(&config)?;
    let domain_id = domain_id_from_env(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
    let node_name = args.node_name(DEFAULT_NODE_NAME).to_string();
    let namespace = args.namespace.clone().unwrap_or_else(|| "/".to_string());
    let logger = logging::logger_name(&namespace, &node_name);
    let levels = logging::levels_of(&args.log_levels, &logger).map_err(NodeError::Unsupported)?;
    logging::install(levels, args.stdout);
    let name = NodeName::new(&namespace, &node_name).map_err(|e| NodeError::Name {
        name: format!("{namespace}/{node_name}"),
        reason: format!("{e:?}"),
    })?;

    let shared = Arc::new(Shared {
        advisor: Mutex::new(Advisor::new(settings)),
        pending: Mutex::new(false),
        wake: Condvar::new(),
        stop: AtomicBool::new(false),
        config: Mutex::new(config.clone()),
        config_version: AtomicU64::new(0),
        clock: clock::Clock::new(),
        dropped_outputs: AtomicU64::new(0),
    });

    let mut options = NodeOptions::new()
        .enable_rosout(args.rosout)
        .start_parameter_services(true);
    for (pname, value) in config.to_params() {
        options = options.declare_parameter(pname, to_ros(&value));
    }
    // ros2-client owns the built-in: `ros2 param set` may switch the clock at run time.
    options = options.declare_parameter(
        crate::params::USE_SIM_TIME,
        ros2_client::ParameterValue::Boolean(args.use_sim_time(&node_name)?),
    );
    for spec in crate::params::PARAMETERS {
        options = options.describe_parameter(descriptor_of(spec));
    }
    let validator_shared = Arc::clone(&shared);
    let action_shared = Arc::clone(&shared);
    options = options
        .parameter_validator(Box::new(move |pname, value| {
            let config = lock(&validator_shared.config).clone();
            check_change(&config, pname, value).map(|_| ())
        }))
        .parameter_set_action(Box::new(move |pname, value| {
            let mut config = lock(&action_shared.config);
            let next = check_change(&config, pname, value)?;
            if *config != next {
                *config = next;
                action_shared.config_version.fetch_add(1, Ordering::SeqCst);
                action_shared.notify();
            }
            Ok(())
        }));

    let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
        .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
    let mut node = context
        .new_node(name, options)
        .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
    logging::attach_rosout(node.logging_handle(), &logger);
    for warning in args.param_files_without_section(&node_name) {
        log::warn!("{warning}");
    }
    shared.clock.attach(node.clock());
    let log = Log;

    let dds = |e: ros2_client::CreateError| NodeError::Dds(format!("{e:?}"));
    let input_name = topic_name(&config.node.input_topic, &args, &namespace)?;
    let output_name = topic_name(&config.node.output_topic, &args, &namespace)?;
    let diagnostics_name = topic_name(&config.node.diagnostics_topic, &args, &namespace)?;
    // `~/trace`: private to the node.
    let trace_name = topic_name(
        &format!("{}/{node_name}/trace", namespace.trim_end_matches('/')),
        &args,
        &namespace,
    )?;
    let topics = LogTopics {
        speed_bump: input_name.to_string(),
        speed_advisory: output_name.to_string(),
        diagnostics: diagnostics_name.to_string(),
        trace: trace_name.to_string(),
    };
    let log_options = recorder::run_log_options(&config.node, topics).unwrap_or_else(|e| {
        log.log(LogLevel::Error, &format!("run log: {e}; no run log"));
        None
    });
    if let Some(options) = &log_options {
        // Before this run's file exists: the newest run in the directory is the previous one.
        let files = warm::newest_run_files(&options.dir, &options.prefix);
        let entries = warm::cache_from_run_logs(&files, &config.node);
        if !entries.is_empty() {
            log.log(
                LogLevel::Info,
                &format!(
                    "warm-start cache: {} solution(s) from the previous run's log",
                    entries.len()
                ),
            );
            lock(&shared.advisor).warm_cache(entries);
        }
    }
    // A log directory that cannot be written is reported and retried, never fatal.
    let mut recorded_sim_time = shared.clock.is_simulated();
    let (mut recorder, event) = recorder::Recorder::new(
        log_options,
        recorder::recorded_parameters(&config, recorded_sim_time),
        unix_ns(),
    );
    report(&log, event);
    let input_topic = channel_topic(&node, &input_name, Channel::SpeedBump)?;
    let output_topic = channel_topic(&node, &output_name, Channel::SpeedAdvisory)?;
    let diagnostics_topic = channel_topic(&node, &diagnostics_name, Channel::Diagnostics)?;
    let subscription = node
        .create_subscription::<SpeedBump>(&input_topic, None)
        .map_err(dds)?;
    let advisory_pub = node
        .create_publisher::<SpeedAdvisory>(&output_topic, None)
        .map_err(dds)?;
    let diagnostics_pub = node
        .create_publisher::<DiagnosticArray>(&diagnostics_topic, None)
        .map_err(dds)?;
    let trace_topic = channel_topic(&node, &trace_name, Channel::Trace)?;
    let trace_pub = node
        .create_publisher::<OptimiserTrace>(&trace_topic, None)
        .map_err(dds)?;

    let mut velocity_limit =
        autoware::VelocityLimitOutput::new(&mut node, &config.node, &args, &namespace)?;
    let mut limit_config = config.node.clone();

    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(spinner.spin());

    let (advice_tx, mut advice_rx) = mpsc::channel::<Output>(OUTPUT_CHANNEL_CAPACITY);
    // Two workers: one refines (and takes anything), the other only computes the first
    // advice of new bumps, so that a new bump never waits for another's generation. The
    // first advice runs on its worker's thread and rayon's global pool, at the node's
    // priority, with no hand-over to wake another thread for; the refinement on a pool of
    // its own, below that priority.
    if let Err(e) = compute_pool("first-pool", 0).build_global() {
        log.log(
            LogLevel::Info,
            &format!("rayon's global pool was already made: {e}"),
        );
    }
    let refine_pool = compute_pool("refine-pool", config.node.refinement_nice)
        .build()
        .map_err(|e| NodeError::Worker(format!("refinement thread pool: {e}")))?;
    let mut workers = Vec::new();
    for (name, lane, pool) in [
        ("advisor-refine", Lane::Any, Some(refine_pool)),
        ("advisor-first", Lane::FirstAdvice, None),
    ] {
        let worker_shared = Arc::clone(&shared);
        let tx = advice_tx.clone();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || worker(worker_shared, lane, pool, tx))
            .map_err(|e| NodeError::Worker(e.to_string()))?;
        workers.push(thread);
    }
    drop(advice_tx);

    // Made once, before the loop: a signal arriving while another branch runs is kept.
    let signal = |kind| {
        tokio::signal::unix::signal(kind).map_err(|e| NodeError::Worker(format!("signal: {e}")))
    };
    let mut sigint = signal(tokio::signal::unix::SignalKind::interrupt())?;
    let mut sigterm = signal(tokio::signal::unix::SignalKind::terminate())?;
    let mut detections = Box::pin(subscription.async_stream());
    let mut tick = tokio::time::interval(Duration::from_millis(10));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    // On the advisor's clock, as diagnostic_updater's timer is on the node's: under
    // `use_sim_time` a paused bag sends none, one played at twice the rate twice as many.
    let mut diagnostics_period_s = config.node.diagnostics_period_s;
    let mut next_diagnostics_s = shared.now_s() + diagnostics_period_s;
    let mut previous_stats = Stats::default();
    log.log(
        LogLevel::Info,
        &format!(
            "{} ready on domain {domain_id}: {} -> {}",
            node.fully_qualified_name(),
            input_name,
            output_name
        ),
    );

    let mut config_version = 0;
    loop {
        tokio::select! {
            item = detections.next() => match item {
                Some(Ok((bump, _info))) => {
                    let now_ns = unix_ns();
                    report(&log, recorder.record(now_ns, "record a SpeedBump", |l| l.write_bump(&bump, now_ns)));
                    // The ROS time of the arrival, which the detection's stamp is read against.
                    let (now_s, ros_now) = (shared.now_s(), shared.clock.stamp());
                    let rejected = lock(&shared.advisor).on_detection(&bump, now_s, ros_now);
                    match rejected {
                        Some(a) => {
                            log.log(LogLevel::Warn, &format!("rejected bump {}: {}", bump.id, a.reason));
                            send_advisory(&advisory_pub, &mut recorder, &log, shared.clock.stamp(), a).await;
                        }
                        None => shared.notify(),
                    }
                }
                Some(Err(e)) => log.log(LogLevel::Warn, &format!("cannot read a SpeedBump: {e:?}")),
                None => {
                    log.log(LogLevel::Error, "SpeedBump subscription ended");
                    break;
                }
            },
            Some(output) = advice_rx.recv() => match output {
                Output::Advisory(a) => {
                    if a.status == SpeedAdvisory::STATUS_FALLBACK {
                        log.log(LogLevel::Warn, &format!("bump {}: FALLBACK: {}", a.bump_id, a.reason));
                    }
                    velocity_limit.on_advisory(&a, &limit_config);
                    send_advisory(&advisory_pub, &mut recorder, &log, shared.clock.stamp(), a).await;
                }
                Output::Trace(mut trace) => {
                    trace.header.stamp = shared.clock.stamp();
                    let now_ns = unix_ns();
                    report(&log, recorder.record(now_ns, "record a trace", |l| l.write_trace(&trace, now_ns)));
                    if let Err(e) = trace_pub.async_publish(trace).await {
                        log.log(LogLevel::Warn, &format!("cannot publish a trace: {e:?}"));
                    }
                }
            },
            _ = tick.tick() => {
                let now_s = shared.now_s();
                let v = shared.config_version.load(Ordering::SeqCst);
                // use_sim_time is ros2-client's to set (`ros2 param set`): polled here.
                let sim_time = shared.clock.is_simulated();
                if v != config_version || sim_time != recorded_sim_time {
                    config_version = v;
                    recorded_sim_time = sim_time;
                    let config = lock(&shared.config).clone();
                    // A new period applies from now on (the next report at most one new
                    // period away).
                    let period_s = config.node.diagnostics_period_s;
                    if period_s != diagnostics_period_s {
                        diagnostics_period_s = period_s;
                        next_diagnostics_s = next_diagnostics_s.min(now_s + period_s);
                    }
                    limit_config = config.node.clone();
                    let parameters = recorder::recorded_parameters(&config, sim_time);
                    report(&log, recorder.set_parameters(parameters, unix_ns()));
                }
                report(&log, recorder.tick(unix_ns()));
                let (fallbacks, diag, approaches) = {
                    let mut advisor = lock(&shared.advisor);
                    advisor.expire(now_s);
                    let approaches = advisor.approaches(now_s);
                    let fallbacks = advisor.overdue(now_s);
                    let diag = if now_s >= next_diagnostics_s {
                        let stats = advisor.stats().clone();
                        let status = advisor_status(
                            &stats,
                            &previous_stats,
                            advisor.tracks(),
                            advisor.cache().len(),
                            advisor.settings().simulation.kernel.kernel(),
                        );
                        previous_stats = stats;
                        Some(status)
                    } else {
                        None
                    };
                    (fallbacks, diag, approaches)
                };
                for a in fallbacks {
                    log.log(LogLevel::Warn, &format!("bump {}: FALLBACK: {}", a.bump_id, a.reason));
                    velocity_limit.on_advisory(&a, &limit_config);
                    send_advisory(&advisory_pub, &mut recorder, &log, shared.clock.stamp(), a).await;
                }
                velocity_limit.update(&approaches, &limit_config, shared.clock.stamp(), &log).await;
                if let Some(mut status) = diag {
                    status.values.push(diagnostics::KeyValue {
                        key: "dropped_traces".to_string(),
                        value: shared.dropped_outputs.load(Ordering::Relaxed).to_string(),
                    });
                    next_diagnostics_s += diagnostics_period_s;
                    // After a stall (or a simulated clock moved far on), no burst of
                    // catch-up reports.
                    if next_diagnostics_s <= now_s {
                        next_diagnostics_s = now_s + diagnostics_period_s;
                    }
                    let mut array = DiagnosticArray { status: vec![status, recorder.status()], ..DiagnosticArray::default() };
                    array.header.stamp = shared.clock.stamp();
                    let now_ns = unix_ns();
                    report(&log, recorder.record(now_ns, "record diagnostics", |l| l.write_diagnostics(&array, now_ns)));
                    if let Err(e) = diagnostics_pub.async_publish(array).await {
                        log.log(LogLevel::Warn, &format!("cannot publish diagnostics: {e:?}"));
                    }
                }
            },
            _ = sigint.recv() => {
                log.log(LogLevel::Info, "SIGINT: shutting down");
                break;
            },
            _ = sigterm.recv() => {
                log.log(LogLevel::Info, "SIGTERM: shutting down");
                break;
            },
        }
    }

    // Stop the worker after its current job (at most one generation), then leave the graph:
    // dropping the DDS entities and the node sends the disposal messages.
    shared.stop.store(true, Ordering::SeqCst);
    shared.notify();
    let joined =
        tokio::task::spawn_blocking(move || workers.into_iter().all(|w| w.join().is_ok())).await;
    if !matches!(joined, Ok(true)) {
        log.log(LogLevel::Error, "worker thread ended abnormally");
    }
    if recorder.is_logging() {
        match recorder.finish() {
            Ok(files) => log.log(
                LogLevel::Info,
                &format!(
                    "run log finished: {}",
                    files
                        .iter()
                        .map(|f| f.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
            Err(e) => log.log(LogLevel::Error, &format!("run log: cannot finish: {e}")),
        }
    }
    drop(detections);
    drop(subscription);
    drop(advisory_pub);
    drop(diagnostics_pub);
    drop(trace_pub);
    drop(velocity_limit);
    logging::detach_rosout();
    // Dropping the node stops its spinner (stop_spinner() first would make the drop's own
    // stop signal fail on the closed channel, an ERROR record at every shutdown).
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(2), spin_task).await;
    drop(context);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_id_as_rcl_reads_it() {
        assert_eq!(domain_id_from_env(None).unwrap(), 0);
        assert_eq!(domain_id_from_env(Some("")).unwrap(), 0);
        assert_eq!(domain_id_from_env(Some("42")).unwrap(), 42);
        assert!(domain_id_from_env(Some("233")).is_err());
        assert!(domain_id_from_env(Some("x"))
            .unwrap_err()
            .to_string()
            .contains("ROS_DOMAIN_ID"));
    }

    #[test]
    fn runtime_changes_are_checked_whole() {
        let c = Config::default();
        let next = check_change(
            &c,
            "node.road_speed_limit_mps",
            &ParameterValue::Double(5.0),
        )
        .unwrap();
        assert_eq!(next.node.road_speed_limit_mps, 5.0);
        let e = check_change(
            &c,
            "node.road_speed_limit_mps",
            &ParameterValue::Double(0.1),
        )
        .unwrap_err();
        assert!(e.contains("node.road_speed_limit_mps"), "{e}");
        let e = check_change(&c, "node.max_height_m", &ParameterValue::Double(-1.0)).unwrap_err();
        assert!(e.contains("node.max_height_m"), "{e}");
        let e = check_change(
            &c,
            "node.input_topic",
            &ParameterValue::String("other".into()),
        )
        .unwrap_err();
        assert!(e.contains("start-up"), "{e}");
        assert!(check_change(
            &c,
            "node.input_topic",
            &ParameterValue::String("speed_bump".into())
        )
        .is_ok());
        let e = check_change(&c, "node.nope", &ParameterValue::Integer(1)).unwrap_err();
        assert!(e.contains("node.nope"), "{e}");
    }

    #[test]
    fn parameter_values_round_trip() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(3),
            ParamValue::Double(2.5),
            ParamValue::String("a".into()),
            ParamValue::DoubleArray(vec![1.0]),
        ] {
            assert_eq!(from_ros(&to_ros(&v)).unwrap(), v);
        }
    }
}
