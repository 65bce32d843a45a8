"""ROS 2 launch file for the speed-advisor node.

    ros2 launch launch/speed_advisor.launch.py
    ros2 launch launch/speed_advisor.launch.py \
        bump_topic:=/perception/speed_bumps road_speed_limit_mps:=8.33

The node is a plain executable (not installed in an ament package), so it is started by path:
`executable` defaults to target/release/speed-advisor of this repository (build it first with
`cargo build --release`), or give `executable:=/path/to/speed-advisor`. Parameters come from
params/default.yaml (or `params_file:=...`); the road speed limit given here overrides the
file's value. The interface package `speed_advisor_msgs` (msg/) must be built and sourced for
the ros2 tools to decode the messages (docs/ros2.md, "For ROS users")."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# The repository root: this file is launch/speed_advisor.launch.py.
REPO = Path(__file__).resolve().parents[1]


def generate_launch_description():
    """The node `speed_advisor` with its parameters file and topic remaps."""
    args = [
        DeclareLaunchArgument(
            "executable",
            default_value=str(REPO / "target" / "release" / "speed-advisor"),
            description="path of the speed-advisor binary",
        ),
        DeclareLaunchArgument(
            "params_file",
            default_value=str(REPO / "params" / "default.yaml"),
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
            default_value="13.88888888888889",
            description="node.road_speed_limit_mps: the legal speed limit of the road (m/s; 50 km/h)",
        ),
        DeclareLaunchArgument(
            "log_level", default_value="info", description="debug|info|warn|error|fatal"
        ),
    ]
    node = Node(
        # No package: the node is started by path (launch_ros runs `executable` as given).
        executable=LaunchConfiguration("executable"),
        name="speed_advisor",
        # `run` is the node's subcommand; launch_ros appends --ros-args and what follows.
        arguments=["run"],
        parameters=[
            LaunchConfiguration("params_file"),
            {
                "node.road_speed_limit_mps": ParameterValue(
                    LaunchConfiguration("road_speed_limit_mps"), value_type=float
                )
            },
        ],
        remappings=[
            ("speed_bump", LaunchConfiguration("bump_topic")),
            ("speed_advisory", LaunchConfiguration("advisory_topic")),
        ],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")],
        output="screen",
        emulate_tty=True,
    )
    return LaunchDescription(args + [node])
