"""The node in the ROS 2 graph as `ros2 node list` and `ros2 node info` see it: its
participant's ros_discovery_info (rmw_dds_common/msg/ParticipantEntitiesInfo) read with Cyclone
DDS inside a private network namespace (loopback only; scenario_graph.py), against the
endpoints that DDS discovery announced for that participant. Each ROS 2 distribution's Gid:
16 bytes from Iron on (the default build, for Jazzy), 24 in Humble (the `humble` build,
scripts/build_humble.sh; the GUID then 8 zero bytes, as the Humble rmws fill it). A reader of
the other distribution's Gid cannot decode the sample: that is why the build follows the
distribution."""

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARIES = {
    "jazzy": (os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor")), 16),
    "humble": (os.environ.get("SPEED_ADVISOR_HUMBLE_BIN",
                              str(ROOT / "target" / "release" / "speed-advisor-humble")), 24),
}
# Endpoints of the participant that are not the node's: the graph's own topic (every other one,
# the /clock reader included, is the node's: vendor/ros2-client/PATCH.md, change 6).
NOT_THE_NODES = {"ros_discovery_info"}


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    done = {}

    def run(distro, gid_bytes=None):
        binary, native = BINARIES[distro]
        gid_bytes = gid_bytes or native
        if (distro, gid_bytes) not in done:
            assert Path(binary).exists(), f"build it first (scripts/build_humble.sh for humble): {binary} is missing"
            log = tmp_path_factory.mktemp("graph") / "node.log"
            argv = [str(Path(__file__).with_name("scenario_graph.py")), binary, str(log), str(gid_bytes),
                    "-r", "__ns:=/car"]
            result = run_scenario(argv, log, timeout_s=90)
            assert result["node_exit"] == 0, result["node_log"][-2000:]
            done[(distro, gid_bytes)] = result
        return done[(distro, gid_bytes)]

    return run


@pytest.mark.parametrize("distro", ["jazzy", "humble"])
def test_the_node_and_all_its_endpoints_are_in_the_graph(graph, distro):
    result = graph(distro)
    _, gid_bytes = BINARIES[distro]
    named = [i for i in result["infos"] if any(n["name"] == "speed_advisor" for n in i["nodes"])]
    assert len(named) == 1, result["infos"]
    info = named[0]
    assert [(n["namespace"], n["name"]) for n in info["nodes"]] == [("/car", "speed_advisor")], info
    # The Gid is the participant's GUID (then zeros in Humble's longer form).
    assert len(info["gid"]) == 2 * gid_bytes, info["gid"]
    guid, padding = info["gid"][:32], info["gid"][32:]
    assert padding == "0" * (2 * gid_bytes - 32), info["gid"]
    node = info["nodes"][0]

    def endpoints(kind):
        return {p["guid"]: p["topic"] for p in result[kind] if p["participant"] == guid}

    for kind, key in (("publications", "writers"), ("subscriptions", "readers")):
        announced = endpoints(kind)
        gids = {g[:32] for g in node[key]}
        assert all(g[32:] == "0" * (2 * gid_bytes - 32) for g in node[key]), node[key]
        # `ros2 node info` lists the node's endpoints by these Gids: every one the node has.
        missing = sorted(t for g, t in announced.items() if g not in gids and t not in NOT_THE_NODES)
        assert not missing, f"{kind} of the node not in its {key}: {missing}"
        unknown = sorted(gids - set(announced))
        assert not unknown, f"{key} that DDS discovery never announced: {unknown}"
    topics = set(endpoints("publications").values()) | set(endpoints("subscriptions").values())
    for topic in ("rt/car/speed_advisory", "rt/car/speed_bump", "rt/diagnostics", "rt/rosout", "rt/clock",
                  "rq/car/speed_advisor/get_parametersRequest", "rr/car/speed_advisor/set_parametersReply"):
        assert topic in topics, sorted(topics)


def test_a_reader_of_the_other_gid_cannot_read_the_jazzy_node(graph):
    # Why the build follows the distribution: a Humble reader (24-byte Gid) of the default
    # build's info gets no sample naming the node.
    result = graph("jazzy", gid_bytes=24)
    assert not any(n["name"] == "speed_advisor" for i in result["infos"] for n in i["nodes"]), result["infos"]
