"""The ROS 2 launch file is valid Python, declares the arguments its docstring and
docs/adapter.md use, and builds the node's command as they say.

launch and launch_ros are not installed here (they come with a ROS 2 distribution), so the
file runs against stand-ins for the five names it imports, each doing what the real one does
for this file: DeclareLaunchArgument keeps its default, LaunchConfiguration.perform reads the
launch context, OpaqueFunction and Node keep their arguments."""

import ast
import importlib.util
import py_compile
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch" / "speed_advisor.launch.py"


def test_launch_file_compiles(tmp_path):
    # doraise: a syntax error fails the test instead of being printed and ignored.
    py_compile.compile(str(LAUNCH), cfile=str(tmp_path / "launch.pyc"), doraise=True)


class Recorded:
    """A stand-in that keeps its call's arguments."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file as a module, its launch and launch_ros imports stood in for."""
    modules = {
        "launch": {"LaunchDescription": Recorded},
        "launch.actions": {"DeclareLaunchArgument": Recorded, "OpaqueFunction": Recorded},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Recorded},
    }
    for name, names in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(names)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("speed_advisor_launch", LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launch(module, **given):
    """The declared arguments' defaults, and the Node the file starts with `given` set."""
    description = module.generate_launch_description()
    (entities,) = description.args
    declared = {a.args[0]: a.kwargs["default_value"] for a in entities if a.args}
    (opaque,) = [e for e in entities if "function" in e.kwargs]
    unknown = set(given) - set(declared)
    assert not unknown, f"not declared: {unknown}"
    (node,) = opaque.kwargs["function"]({**declared, **given})
    return declared, node.kwargs


def test_launch_file_declares_what_its_docs_use(launch_file):
    declared, _ = launch(launch_file)
    docstring = launch_file.__doc__
    for name in declared:
        assert f"`{name}`" in docstring, f"the docstring does not list {name}"
    # docs/adapter.md's and docs/ros2.md's examples give these.
    for doc in ("docs/adapter.md", "docs/ros2.md"):
        for line in (ROOT / doc).read_text().splitlines():
            if "ros2 launch launch/speed_advisor.launch.py" in line:
                for word in line.split():
                    if ":=" in word:
                        assert word.split(":=")[0] in declared, f"{doc}: {word}"
    assert Path(declared["params_file"]) == ROOT / "params" / "default.yaml"
    assert Path(declared["params_file"]).is_file()


def test_defaults_are_the_installed_files_once_installed(launch_file, tmp_path):
    # Where ament/CMakeLists.txt installs the launch file, the binary and the parameters
    # (tests/ros2/build_check.sh loads the installed copy and checks these files exist).
    prefix = tmp_path / "install"
    installed = prefix / "share" / "speed_advisor" / "launch" / "speed_advisor.launch.py"
    executable, params = launch_file.default_paths(installed)
    assert executable == prefix / "lib" / "speed_advisor" / "speed-advisor"
    assert params == prefix / "share" / "speed_advisor" / "params" / "default.yaml"
    # Run from the repository: its release build and its parameters file.
    executable, params = launch_file.default_paths(LAUNCH)
    assert executable == ROOT / "target" / "release" / "speed-advisor"
    assert params == ROOT / "params" / "default.yaml"
    # Anywhere else named launch/ is a checkout of the repository.
    checkout = tmp_path / "speed_advisor"
    executable, _ = launch_file.default_paths(checkout / "launch" / "speed_advisor.launch.py")
    assert executable == checkout / "target" / "release" / "speed-advisor"


def test_the_node_is_started_as_docs_ros2_md_says(launch_file):
    declared, node = launch(launch_file)
    assert node["name"] == "speed_advisor"
    assert node["arguments"] == ["run"]
    assert node["executable"] == declared["executable"]
    assert node["ros_arguments"] == ["--log-level", "info"]
    # The remapped names are the node's default topic names (params/default.yaml).
    defaults = (ROOT / "params" / "default.yaml").read_text()
    for name, target in node["remappings"]:
        assert f'"{name}"' in defaults, f"remap of {name}: not a default topic name"
        assert target == f"/{name}"
    _, node = launch(launch_file, bump_topic="/perception/speed_bumps")
    assert ("speed_bump", "/perception/speed_bumps") in node["remappings"]


def test_an_unset_road_limit_leaves_the_parameters_files_value(launch_file, tmp_path):
    params = str(tmp_path / "mine.yaml")
    _, node = launch(launch_file, params_file=params)
    assert node["parameters"] == [params]
    _, node = launch(launch_file, params_file=params, road_speed_limit_mps="8.33")
    assert node["parameters"] == [params, {"node.road_speed_limit_mps": 8.33}]
    with pytest.raises(ValueError, match="road_speed_limit_mps:=fast"):
        launch(launch_file, road_speed_limit_mps="fast")


def test_use_sim_time_is_given_as_a_bool_only_when_set(launch_file, tmp_path):
    params = str(tmp_path / "mine.yaml")
    _, node = launch(launch_file, params_file=params)
    assert node["parameters"] == [params]
    for given, value in (("true", True), ("False", False)):
        _, node = launch(launch_file, params_file=params, use_sim_time=given)
        # A bool, not the string: the node refuses a use_sim_time that is not one.
        assert node["parameters"] == [params, {"use_sim_time": value}]
    with pytest.raises(ValueError, match="use_sim_time:=yes"):
        launch(launch_file, use_sim_time="yes")


def test_launch_file_uses_no_name_it_does_not_import():
    # The stand-ins cover exactly what the file imports from launch and launch_ros.
    tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
    imported = {
        (n.module, a.name)
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and n.module.startswith("launch")
        for a in n.names
    }
    assert imported == {
        ("launch", "LaunchDescription"),
        ("launch.actions", "DeclareLaunchArgument"),
        ("launch.actions", "OpaqueFunction"),
        ("launch.substitutions", "LaunchConfiguration"),
        ("launch_ros.actions", "Node"),
    }
