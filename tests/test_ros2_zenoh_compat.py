"""Wire compatibility of motorik's ROS 2 mirror with the zenoh a ROS 2 machine runs (issue 25).

Every current rmw_zenoh release (Humble 0.1.9, Jazzy 0.2.10, Kilted 0.6.7, Rolling 0.12.0) bundles
zenoh-c 1.8.0 (zenoh_cpp_vendor); earlier ones with positional attachments 1.3.2 to 1.6.2.
motorik runs eclipse-zenoh 1.10. The ROS side here is the Python binding of an older zenoh in a
venv of its own (``make .venv-zenoh/<version>/.installed``, a dependency of ``make test``): the
binding is built on the Rust zenoh of its version, as zenoh-c is. eclipse-zenoh 1.8.0 itself has
no binary wheel on the package index (an sdist only, which needs a Rust toolchain and crates to
build), so the test runs the two releases around it, 1.7.2 and 1.9.0 (``ROS2_ZENOH`` in the
Makefile; ``MOTORIK_ROS2_ZENOH`` picks others, each from its own venv).

In that venv run rmw_zenohd's router and a node behind it (tests/ros2_node_old_zenoh.py); motorik
runs in its own process with ``--ros2 --ros2-router``. The node must see motorik's node and
publishers in its graph (tokens parsed as rmw_zenoh parses them), receive /joint_states from the
publisher the graph names (its GID), in order, decodable with rosbags' typestore, and the
latched /robot_description.
"""
import base64
import json
import os
import struct
import subprocess
import threading

import pytest
from rosbags.typesys import Stores, get_typestore

from motorik.runtime.io import endpoint, free_port
from motorik.runtime.io.ros2 import messages as ros2
from test_ros2_graph import motorik_run, parse_token

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
NODE = os.path.join(ROOT, "tests", "ros2_node_old_zenoh.py")
VERSIONS = os.environ.get("MOTORIK_ROS2_ZENOH", "1.7.2 1.9.0").split()
SECONDS = 1.0


def old_python(version: str) -> str:
    """The Python of the venv that holds eclipse-zenoh `version` (made by the Makefile)."""
    py = os.path.join(ROOT, ".venv-zenoh", version, "bin", "python")
    if not os.path.exists(py):
        if os.environ.get("CI"):
            pytest.fail(f"{py}: missing; `make test` makes it (make .venv-zenoh/{version}/.installed)")
        pytest.skip(f"no {py}: make .venv-zenoh/{version}/.installed")
    return py


def readline(pipe, timeout: float) -> str:
    """A line of `pipe`, or "" after `timeout` [s] (a node that never gets ready fails the test, not the suite)."""
    box: list = []
    reader = threading.Thread(target=lambda: box.append(pipe.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    return box[0] if box else ""


@pytest.mark.parametrize("version", VERSIONS)
def test_a_ros2_node_on_an_older_zenoh_receives_the_mirror(version):
    py = old_python(version)
    port, domain, distro = free_port(), 6, "jazzy"
    js_key = ros2.data_key("/joint_states", ros2.JOINT_STATE, domain, distro)
    desc_key = ros2.data_key("/robot_description", ros2.STRING, domain, distro)
    node = subprocess.Popen([py, NODE, str(port), str(domain), js_key, desc_key], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = readline(node.stdout, 60.0).split()
        if ready != ["ready", version]:
            node.kill()
            pytest.fail(f"eclipse-zenoh {version}: the ROS side did not start: {ready} {node.communicate()[1]}")
        ticks, _ = motorik_run(SECONDS, "--ros2", "--ros2-domain", str(domain), "--ros2-distro", distro,
                               "--ros2-router", endpoint(port))
        out, err = node.communicate("done\n", timeout=60)
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
    assert node.returncode == 0, err
    got = json.loads(out)
    # the graph, as rmw_zenoh parses it: motorik's node and its publishers, with Jazzy's types and hashes
    entities = [parse_token(k) for k in got["tokens"]]
    assert [e["node"] for e in entities if e["kind"] == "NN"] == ["motorik_panda"]
    pubs = {e["topic"]: e for e in entities if e["kind"] == "MP"}
    assert set(pubs) == {"/joint_states", "/tf", "/tf_static", "/clock", "/robot_description"}, pubs
    js = pubs["/joint_states"]
    assert js["hash"] == ros2.TYPE_HASHES[ros2.JOINT_STATE] and js["reliable"] and js["depth"] == 10
    # the samples: through the old router to the old node, from the publisher the graph knows, in
    # order; half at least (each hop drops under congestion, as in test_ros2_graph; the finding
    # of an incompatible pair would be 0)
    samples = [(base64.b64decode(p), base64.b64decode(a)) for p, a in got["joint_states"]]
    print(f"eclipse-zenoh {version}: {len(samples)} of {ticks} /joint_states at the node, {got['routed']} at the router")
    assert 0.5 * ticks <= got["routed"] <= ticks, (got["routed"], ticks)
    assert 0.5 * ticks <= len(samples) <= ticks, (len(samples), ticks)
    store = get_typestore(Stores.ROS2_JAZZY)
    seqs = []
    for payload, att in samples:
        msg = store.deserialize_cdr(payload, ros2.JOINT_STATE)
        assert len(msg.name) == len(msg.position) == 9
        seq, _stamp, n = struct.unpack_from("<qqB", att)
        assert n == 16 and att[17:] == js["gid"]
        seqs.append(seq)
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    # the URDF, latched through motorik's advanced publisher, received by the old advanced subscriber
    (payload, att), = [(base64.b64decode(p), base64.b64decode(a)) for p, a in got["robot_description"]]
    assert "panda_joint1" in store.deserialize_cdr(payload, ros2.STRING).data
    assert att[17:] == pubs["/robot_description"]["gid"]
