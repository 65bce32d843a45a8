"""The ROS 2 launch file is valid Python and declares what docs/adapter.md says it does.

launch_ros is not installed here, so the file is compiled and its syntax tree inspected; it is
not executed."""

import ast
import py_compile
from pathlib import Path

LAUNCH = Path(__file__).resolve().parents[2] / "launch" / "speed_advisor.launch.py"


def test_launch_file_compiles(tmp_path):
    # doraise: a syntax error fails the test instead of being printed and ignored.
    py_compile.compile(str(LAUNCH), cfile=str(tmp_path / "launch.pyc"), doraise=True)


def test_launch_file_declares_the_node():
    tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
    funcs = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    nodes = [c for c in calls if getattr(c.func, "id", None) == "Node"]
    assert len(nodes) == 1, "one launch_ros Node"
    keywords = {k.arg: k.value for k in nodes[0].keywords}
    for key in ("executable", "name", "arguments", "parameters", "remappings"):
        assert key in keywords, f"Node(...) lacks {key}="
    assert ast.literal_eval(keywords["name"]) == "speed_advisor"
    assert ast.literal_eval(keywords["arguments"]) == ["run"]
    # The remapped names are the node's default topic names (params/default.yaml).
    remapped = [ast.literal_eval(t.elts[0]) for t in keywords["remappings"].elts]
    defaults = (LAUNCH.parents[1] / "params" / "default.yaml").read_text()
    for name in remapped:
        assert f'"{name}"' in defaults, f"remap of {name}: not a default topic name"
    # The default parameters file the launch file points at exists.
    assert "default.yaml" in LAUNCH.read_text()
    assert (LAUNCH.parents[1] / "params" / "default.yaml").is_file()
