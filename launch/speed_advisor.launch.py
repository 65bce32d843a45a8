"""ROS 2 launch file for the speed-advisor node.

    ros2 launch speed_advisor speed_advisor.launch.py      # installed by colcon
    ros2 launch launch/speed_advisor.launch.py             # from the repository
    ros2 launch launch/speed_advisor.launch.py \
        bump_topic:=/perception/speed_bumps road_speed_limit_mps:=8.33

Arguments (all optional):
- `executable`: the speed-advisor binary. Default: installed by colcon (the package
  `speed_advisor`, ament/), `<prefix>/lib/speed_advisor/speed-advisor`; run from the
  repository, its target/release/speed-advisor (build it first with `cargo build --release`).
- `params_file`: ROS 2 parameters file; default params/default.yaml (installed:
  `<prefix>/share/speed_advisor/params/default.yaml`).
- `bump_topic`, `advisory_topic`: remaps of the SpeedBump input (`/speed_bump`) and the
  SpeedAdvisory output (`/speed_advisory`).
- `road_speed_limit_mps`: `node.road_speed_limit_mps` (m/s), over the file's value when given;
  unset, the file's value holds.
- `use_sim_time`: true or false: ROS 2's built-in `use_sim_time` (the simulated clock of
  `/clock`, docs/ros2.md "Simulated time"), over the file's value when given; unset, the
  file's value holds (false if it has none).
- `log_level`: debug, info, warn, error or fatal; default info.

The interface package `speed_advisor_msgs` (msg/) must be built and sourced for the ros2 tools
to decode the messages (docs/ros2.md, "For ROS users")."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def default_paths(launch_file):
    """The binary and the parameters file that go with `launch_file` (a path): installed by
    colcon, `<prefix>/share/speed_advisor/launch/` (ament/CMakeLists.txt), or in the
    repository, `launch/`.

    Not resolved: under `colcon build --symlink-install` the installed file is a link into
    the repository, and the installed binary and parameters are the ones to use."""
    share = launch_file.parent.parent
    if share.name == "speed_advisor" and share.parent.name == "share":
        prefix = share.parent.parent
        return prefix / "lib" / "speed_advisor" / "speed-advisor", share / "params" / "default.yaml"
    return share / "target" / "release" / "speed-advisor", share / "params" / "default.yaml"


EXECUTABLE, PARAMS_FILE = default_paths(Path(__file__).absolute())


def node_parameters(params_file, road_speed_limit_mps, use_sim_time=""):
    """The node's parameters: the file, then the road speed limit (m/s) and `use_sim_time`
    where they were given.

    An empty argument adds nothing, so the file's value holds."""
    parameters = [params_file]
    text = road_speed_limit_mps.strip()
    if text:
        try:
            limit = float(text)
        except ValueError:
            raise ValueError(f"road_speed_limit_mps:={text}: not a number (m/s)") from None
        parameters.append({"node.road_speed_limit_mps": limit})
    text = use_sim_time.strip().lower()
    if text:
        if text not in ("true", "false"):
            raise ValueError(f"use_sim_time:={use_sim_time}: not true or false")
        parameters.append({"use_sim_time": text == "true"})
    return parameters


def launch_node(context):
    """The node `speed_advisor`, built once the launch arguments are known."""

    def value(name):
        return LaunchConfiguration(name).perform(context)

    return [
        Node(
            # By path (launch_ros runs `executable` as given), installed or not.
            executable=value("executable"),
            name="speed_advisor",
            # `run` is the node's subcommand; launch_ros appends --ros-args and what follows.
            arguments=["run"],
            parameters=node_parameters(
                value("params_file"), value("road_speed_limit_mps"), value("use_sim_time")
            ),
            remappings=[
                ("speed_bump", value("bump_topic")),
                ("speed_advisory", value("advisory_topic")),
            ],
            ros_arguments=["--log-level", value("log_level")],
            output="screen",
            emulate_tty=True,
        )
    ]


def generate_launch_description():
    """The launch arguments and the node."""
    args = [
        DeclareLaunchArgument(
            "executable",
            default_value=str(EXECUTABLE),
            description="path of the speed-advisor binary",
        ),
        DeclareLaunchArgument(
            "params_file",
            default_value=str(PARAMS_FILE),
            description="ROS 2 parameters file (section speed_advisor: ros__parameters:)",
        ),
        DeclareLaunchArgument(
            "bump_topic",
            default_value="/speed_bump",
            description="input: speed_advisor_msgs/msg/SpeedBump from perception (or its adapter)",
        ),
        DeclareLaunchArgument(
            "advisory_topic",
            default_value="/speed_advisory",
            description="output: speed_advisor_msgs/msg/SpeedAdvisory (transient local)",
        ),
        DeclareLaunchArgument(
            "road_speed_limit_mps",
            default_value="",
            description="node.road_speed_limit_mps: the legal speed limit of the road (m/s); "
            "empty: the parameters file's value",
        ),
        DeclareLaunchArgument(
            "use_sim_time",
            default_value="",
            description="true: the simulated clock of /clock (ros2 bag play --clock); "
            "empty: the parameters file's value",
        ),
        DeclareLaunchArgument(
            "log_level", default_value="info", description="debug|info|warn|error|fatal"
        ),
    ]
    return LaunchDescription(args + [OpaqueFunction(function=launch_node)])
