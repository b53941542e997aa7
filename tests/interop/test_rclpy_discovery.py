"""An rclpy node started together with the team (no head start, unlike the other interop tests) sees
the whole graph: every node's name, and data from writers of every participant.

Before the re-announcement patch (vendor/README.md, rustdds: REANNOUNCE_DELAY), Fast DDS joining while
our participants started acknowledged the discovery data of some of our writers yet never matched
them, in about one start of three at 4 MAVs: node names missing (their ros_discovery_info writer),
/rosout lines or odometry never delivered, for good. Three fresh starts per test make a return of
that failure show (0.67^3: under a third of runs would pass with it).
"""

import itertools
import time

import pytest
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from conftest import Processes, Ros

# Domains of their own (the shared counter of conftest starts at 150 and the tests take a few each).
_domains = itertools.count(220)
WITHIN_S = 10.0  # the swarm issue's bound for a whole 64-MAV graph


@pytest.mark.parametrize("team_size", [4, 16])
def test_rclpy_started_with_the_team_sees_every_node_and_writer(team_size, tmp_path):
    want_nodes = {"/mav_sim", "/target_tracker"} | {f"/mav_{i}/mav_controller" for i in range(team_size)}
    want_rosout = {"mav_sim", "target_tracker"} | {f"mav_{i}.mav_controller" for i in range(team_size)}
    for start in range(3):
        domain = next(_domains)
        ros = Ros(domain)  # no head start: the team is launched at once
        rosout = ros.collect(Log, "/rosout", qos=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        odom = ros.collect(Odometry, f"/mav_{team_size - 1}/odom", qos=QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        procs = Processes(domain, tmp_path)
        tag = f"start{start}"
        team = procs.start(tag, "mavteam", args=("run", "--team-size", str(team_size), "--episodes", "1000"))
        t0 = time.time()
        try:
            def names():
                return {ns.rstrip("/") + "/" + name for name, ns in ros.node.get_node_names_and_namespaces()}

            def whole():
                return want_nodes <= names() and want_rosout <= {m.name for m in rosout} and len(odom) > 0

            try:
                ros.wait_for(whole, WITHIN_S, "the whole graph")
            except AssertionError:
                raise AssertionError(
                    f"start {start} of {team_size} MAVs: within {WITHIN_S} s rclpy missed nodes {sorted(want_nodes - names())}, "
                    f"rosout of {sorted(want_rosout - {m.name for m in rosout})}, odometry of MAV {team_size - 1}: {len(odom)} messages"
                ) from None
            assert team.poll() is None, f"mavteam run ended early: {procs.log(tag)[-2000:]}"
            print(f"start {start}, {team_size} MAVs: whole graph after {time.time() - t0:.2f} s")
        finally:
            procs.stop()
            ros.close()
