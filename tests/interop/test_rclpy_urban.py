"""The urban world seen from real rclpy (ROS 2 Kilted): the buildings as latched markers on
/sim/obstacles, checked against the world file, and each MAV's nine sonars as sensor_msgs/msg/Range
(Kilted's layout, with variance) on /mav_N/sonar_k, in frames mav_N/sonar_k."""

import math

import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Range
from visualization_msgs.msg import Marker, MarkerArray

from conftest import DEFAULT_GENOME, REPO

WORLD = REPO / "params" / "worlds" / "urban.yaml"


def test_obstacles_and_sonar_ranges_of_the_urban_world(ros, procs, tmp_path):
    settings = tmp_path / "urban.yaml"
    settings.write_text(f"world: {WORLD}\n")
    ranges = {k: ros.collect(Range, f"/mav_0/sonar_{k}", qos=1000) for k in range(9)}
    procs.team(1, DEFAULT_GENOME, "-p", f"settings_file:={settings}", "-p", "episodes:=0", "-p", "seed:=3")
    ros.wait_for(lambda: any(ranges.values()) and ros.node.count_publishers("/sim/obstacles") > 0, 30, "sonar ranges and the obstacles' publisher")
    # A late joiner still gets the buildings: reliable, transient local, depth 1.
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    obstacles = ros.collect(MarkerArray, "/sim/obstacles", qos=latched)
    ros.wait_for(lambda: obstacles, 30, "the latched /sim/obstacles")
    ros.wait_for(lambda: all(len(b) >= 20 for b in ranges.values()), 60, "20 steps of all nine sonars")

    buildings = yaml.safe_load(WORLD.read_text())["buildings"]
    cubes = [m for m in obstacles[-1].markers if m.type == Marker.CUBE]
    assert len(cubes) == len(buildings) >= 20
    for m in cubes:
        b = buildings[m.id]
        assert m.ns == "buildings" and m.header.frame_id == "map"
        assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (b["centre"][0], b["centre"][1], b["size"][2] / 2)
        assert (m.scale.x, m.scale.y, m.scale.z) == tuple(float(v) for v in b["size"])

    finite = 0
    for k, box in ranges.items():
        for r in box:
            assert r.header.frame_id == f"mav_0/sonar_{k}"
            assert r.radiation_type == Range.ULTRASOUND
            assert abs(r.field_of_view - math.radians(15.0)) < 1e-6 and r.min_range == 0.0 and r.max_range == 150.0
            assert r.variance == 0.0
            assert r.range == math.inf or 0.0 <= r.range <= 150.0, f"sonar {k}: {r.range} (REP 117: +inf when nothing is in range)"
            finite += r.range != math.inf
    assert finite > 0, "some sonar saw a wall, the ground or a building"
