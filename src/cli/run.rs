//! `speed-advisor run [--ros-args ...]`: the ROS 2 node.

use anyhow::{Context as _, Result};
use clap::Args;
use speed_advisor::node::{self, ros_args::RosArgs, DEFAULT_NODE_NAME};
use speed_advisor::params::Config;
use std::process::ExitCode;

/// Arguments of `run`: only ROS arguments, the ROS way.
#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    /// ROS arguments: --ros-args [-p name:=value] [--params-file FILE] [-r from:=to] ... [--]
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    pub ros_args: Vec<String>,
}

/// Parses the ROS arguments, applies the parameters and runs the node until SIGINT/SIGTERM.
pub fn run(args: RunArgs) -> Result<ExitCode> {
    let ros = RosArgs::parse(&args.ros_args, DEFAULT_NODE_NAME)?;
    let node_name = ros.node_name(DEFAULT_NODE_NAME).to_string();
    let config = ros.apply(&Config::default(), &node_name)?;
    // Fail on an unusable configuration before any DDS traffic.
    node::settings_of(&config)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("speed-advisor-rt")
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(node::run(config, ros))?;
    // Do not wait for blocking tasks of the DDS stack that outlive the node.
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    Ok(ExitCode::SUCCESS)
}
