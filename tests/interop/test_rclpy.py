"""Our nodes against real rclpy (ROS 2 Kilted, Fast DDS): graph, echo of every standard-typed topic,
parameters, services, rosout and sim time."""

import csv
import json
import subprocess

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log, Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes, ListParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.parameter import Parameter as RclpyParameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState
from visualization_msgs.msg import MarkerArray

from conftest import BIN, DEFAULT_GENOME, REPO

SIM_PARAMS = ["mode", "rate_hz", "lockstep_timeout_ms", "resend_ms", "dropout_steps", "episodes", "seed", "team_size",
              "settings_file", "markers_every", "startup_wait_s", "world_file", "publish_sonar"]
TRACKER_PARAMS = ["period_steps", "latency_steps", "noise_std_gu", "dropout_probability"]
CONTROLLER_PARAMS = ["genome_file", "genome_dirs", "mav_id", "settings_file", "wait_for_target", "target_timeout_ms"]


def test_graph_lists_every_node_and_topic_with_its_type(ros, procs):
    procs.team(2, DEFAULT_GENOME, "-p", "episodes:=0")
    expected_nodes = {("mav_sim", "/"), ("target_tracker", "/"), ("mav_controller", "/mav_0"), ("mav_controller", "/mav_1")}
    try:
        ros.wait_for(lambda: expected_nodes <= set(ros.node.get_node_names_and_namespaces()), 30, "ros2 node list")
    except AssertionError:
        raise AssertionError(f"ros2 node list shows {ros.node.get_node_names_and_namespaces()}, expected {expected_nodes}")
    expected_topics = {
        "/clock": "rosgraph_msgs/msg/Clock",
        "/sim/target": "geometry_msgs/msg/PointStamped",
        "/sim/target_state": "mav_team_msgs/msg/TargetState",
        "/target/position": "geometry_msgs/msg/PointStamped",
        "/sim/markers": "visualization_msgs/msg/MarkerArray",
        "/sim/episode": "mav_team_msgs/msg/EpisodeResult",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/rosout": "rcl_interfaces/msg/Log",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    }
    for i in range(2):
        expected_topics.update({
            f"/mav_{i}/odom": "nav_msgs/msg/Odometry",
            f"/mav_{i}/battery": "sensor_msgs/msg/BatteryState",
            f"/mav_{i}/status": "mav_team_msgs/msg/MavStatus",
            f"/mav_{i}/cmd": "mav_team_msgs/msg/MavCommand",
            f"/mav_{i}/genome": "mav_team_msgs/msg/GenomeInfo",
        })

    def topics_ok():
        seen = dict(ros.node.get_topic_names_and_types())
        return all(t in seen and ty in seen[t] for t, ty in expected_topics.items())

    ros.wait_for(topics_ok, 30, f"ros2 topic list -t shows {expected_topics}")
    # Per node, as `ros2 node info` would: the controller publishes its command and reads its odometry.
    pubs = dict(ros.node.get_publisher_names_and_types_by_node("mav_controller", "/mav_1"))
    subs = dict(ros.node.get_subscriber_names_and_types_by_node("mav_controller", "/mav_1"))
    assert "mav_team_msgs/msg/MavCommand" in pubs["/mav_1/cmd"]
    assert "nav_msgs/msg/Odometry" in subs["/mav_1/odom"]
    assert "geometry_msgs/msg/PointStamped" in subs["/target/position"]


def offline_trace(tmp_path, seed, team_size):
    trace = tmp_path / "trace.csv"
    out = subprocess.run([str(BIN / "mav-evolve"), "episode", "--genome", str(DEFAULT_GENOME), "--seed", str(seed),
                          "--team-size", str(team_size), "--trace", str(trace)], cwd=REPO, capture_output=True, check=True, text=True)
    rows = {}
    with open(trace) as f:
        for r in csv.DictReader(f):
            rows[(int(r["step"]), int(r["mav"]))] = r
    return json.loads(out.stdout), rows


def test_echo_with_default_qos_matches_the_offline_trace(ros, procs, tmp_path):
    seed = 7
    outcome, rows = offline_trace(tmp_path, seed, 2)
    boxes = {
        "clock": ros.collect(Clock, "/clock"),
        "target": ros.collect(PointStamped, "/sim/target"),
        "broadcast": ros.collect(PointStamped, "/target/position"),
        "odom0": ros.collect(Odometry, "/mav_0/odom", qos=1000),
        "odom1": ros.collect(Odometry, "/mav_1/odom", qos=1000),
        "battery": ros.collect(BatteryState, "/mav_1/battery"),
        "markers": ros.collect(MarkerArray, "/sim/markers"),
    }
    # The sim waits for its controllers: start it first, let rclpy match its writers, then the rest.
    procs.start("mav_sim", "mav_sim", "-p", "team_size:=2", "-p", f"seed:={seed}", "-p", "episodes:=1", "-p", "markers_every:=1",
                "-p", "startup_wait_s:=60.0")
    ros.wait_for(lambda: ros.node.count_publishers("/mav_1/odom") > 0 and ros.node.count_publishers("/sim/markers") > 0, 30,
                 "mav_sim's publishers matched")
    procs.start("target_tracker", "target_tracker")
    ros.wait_for(lambda: ros.node.count_publishers("/target/position") > 0, 30, "the tracker's publisher matched")
    ros.spin(1.0)
    for i in range(2):
        procs.start(f"mav_{i}", "mav_controller", "-r", f"__ns:=/mav_{i}", "-p", f"genome_file:={DEFAULT_GENOME}")
    steps = outcome["steps"]
    ros.wait_for(lambda: any(round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 20e6) >= steps for m in boxes["odom0"]),
                 60, f"/mav_0/odom up to step {steps}")
    ros.spin(0.5)
    for name, box in boxes.items():
        assert box, f"rclpy received nothing on {name}"
    # Odometry of step k (stamp k x 20 ms) equals the offline trace at step k, bit for bit, in REP 103.
    checked = 0
    for mav, box in ((0, boxes["odom0"]), (1, boxes["odom1"])):
        for m in box:
            k = round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 20e6)
            row = rows.get((k, mav))
            if row is None or row["status"] != "flying":
                continue
            p, q = m.pose.pose.position, m.pose.pose.orientation
            assert (p.x, p.y, p.z) == (float(row["x"]), float(row["y"]), float(row["z"])), f"mav_{mav} step {k} position"
            assert (q.w, q.x, q.y, q.z) == (float(row["qw"]), float(row["qx"]), float(row["qy"]), float(row["qz"])), f"mav_{mav} step {k} attitude"
            assert m.header.frame_id == "map" and m.child_frame_id == f"mav_{mav}/base_link"
            checked += 1
    assert checked > steps, f"compared {checked} odometry messages"
    # Clock advances 20 ms per step; the broadcast equals the truth with the tracker's defaults.
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in boxes["clock"]]
    assert stamps == sorted(stamps) and stamps[-1] >= (steps - 1) * 20_000_000
    truth = {(t.header.stamp.sec, t.header.stamp.nanosec): (t.point.x, t.point.y, t.point.z) for t in boxes["target"]}
    for b in boxes["broadcast"]:
        key = (b.header.stamp.sec, b.header.stamp.nanosec)
        if key in truth:
            assert (b.point.x, b.point.y, b.point.z) == truth[key]
    assert boxes["target"][0].point.z == 15.0
    battery = boxes["battery"][-1]
    assert battery.capacity == 1000.0 and abs(battery.charge - battery.percentage * 1000.0) < 1e-3
    assert battery.charge == outcome["mavs"][1]["energy"], "the last battery message carries the final energy"
    ns = {mk.ns for ma in boxes["markers"] for mk in ma.markers}
    assert {"arena", "target", "mavs"} <= ns


def _client(ros, node_name):
    c = AsyncParameterClient(ros.node, node_name)
    assert ros.wait_for(lambda: c.services_are_ready(), 30, f"parameter services of {node_name}")
    return c


def test_parameters_list_get_describe_set_on_every_node(ros, procs, tmp_path):
    procs.team(1, DEFAULT_GENOME, "-p", "episodes:=0")
    for node_name, names in (("/mav_sim", SIM_PARAMS), ("/target_tracker", TRACKER_PARAMS), ("/mav_0/mav_controller", CONTROLLER_PARAMS)):
        c = _client(ros, node_name)
        listed = ros.wait_future(c.list_parameters(), 20, f"{node_name} list_parameters").result.names
        assert set(names) | {"use_sim_time"} <= set(listed), f"{node_name}: {listed}"
        values = ros.wait_future(c.get_parameters(names), 20, f"{node_name} get_parameters").values
        assert len(values) == len(names) and all(v.type != ParameterType.PARAMETER_NOT_SET for v in values)
        described = ros.wait_future(c.describe_parameters(names), 20, f"{node_name} describe_parameters").descriptors
        assert [d.name for d in described] == names
        types = ros.wait_future(c.get_parameter_types(names), 20, f"{node_name} get_parameter_types").types
        assert list(types) == [v.type for v in values]
    sim = _client(ros, "/mav_sim")
    got = ros.wait_future(sim.get_parameters(["mode", "team_size", "rate_hz"]), 20, "sim values").values
    assert (got[0].string_value, got[1].integer_value, got[2].double_value) == ("lockstep", 1, 50.0)
    refused = ros.wait_future(sim.set_parameters([RclpyParameter("seed", value=9)]), 20, "set seed").results[0]
    assert not refused.successful and "start-up" in refused.reason
    tracker = _client(ros, "/target_tracker")
    ok = ros.wait_future(tracker.set_parameters([RclpyParameter("noise_std_gu", value=0.5)]), 20, "set noise").results[0]
    assert ok.successful, ok.reason
    bad = ros.wait_future(tracker.set_parameters([RclpyParameter("dropout_probability", value=3.0)]), 20, "set dropout").results[0]
    assert not bad.successful and "dropout_probability" in bad.reason
    wrong_type = ros.wait_future(tracker.set_parameters([RclpyParameter("noise_std_gu", value="loud")]), 20, "set wrong type").results[0]
    assert not wrong_type.successful


def test_genome_swap_from_rclpy(ros, procs, tmp_path):
    rosout = ros.collect(Log, "/rosout", qos=1000)
    # The start-up genome's folder is one of genome_dirs by default: swaps may name files there.
    start = tmp_path / "default.genome.json"
    start.write_text(DEFAULT_GENOME.read_text())
    procs.team(1, start, "-p", "episodes:=0")
    ctl = _client(ros, "/mav_0/mav_controller")
    good = tmp_path / "paper.genome.json"
    good.write_text((REPO / "params" / "genomes" / "paper.genome.json").read_text())
    outside = ros.wait_future(ctl.set_parameters([RclpyParameter("genome_file", value="/etc/passwd")]), 30, "set an outside genome_file").results[0]
    assert not outside.successful and "outside genome_dirs" in outside.reason, outside.reason
    res = ros.wait_future(ctl.set_parameters([RclpyParameter("genome_file", value=str(good))]), 30, "set genome_file").results[0]
    assert res.successful, res.reason
    ros.wait_for(lambda: any(m.name == "mav_0.mav_controller" and "genome_file now" in m.msg and "paper.genome.json" in m.msg for m in rosout),
                 30, "the controller flying the new genome (rosout)")
    bad = tmp_path / "broken.genome.json"
    bad.write_text(good.read_text().replace('"architecture": "paper3d-8in-4out"', '"architecture": "lstm"'))
    res = ros.wait_future(ctl.set_parameters([RclpyParameter("genome_file", value=str(bad))]), 30, "set a bad genome_file").results[0]
    assert not res.successful
    assert "broken.genome.json" in res.reason and "architecture" in res.reason, res.reason
    now = ros.wait_future(ctl.get_parameters(["genome_file"]), 20, "get genome_file").values[0].string_value
    assert now == str(good), "the refused file did not replace the flying one"


def test_every_service_we_offer_is_callable(ros, procs):
    procs.team(1, DEFAULT_GENOME, "-p", "episodes:=0")
    types = {
        "get_parameters": GetParameters, "get_parameter_types": GetParameterTypes, "set_parameters": SetParameters,
        "set_parameters_atomically": SetParametersAtomically, "list_parameters": ListParameters, "describe_parameters": DescribeParameters,
    }
    for node_name, ns, param in (("mav_sim", "/", "rate_hz"), ("target_tracker", "/", "noise_std_gu"), ("mav_controller", "/mav_0", "target_timeout_ms")):
        full = f"{ns.rstrip('/')}/{node_name}"

        def services_of():
            try:
                return dict(ros.node.get_service_names_and_types_by_node(node_name, ns))
            except Exception:  # not discovered yet
                return {}

        ros.wait_for(lambda: all(f"{full}/{s}" in services_of() for s in types), 30, f"all six parameter services of {full}")
        services = services_of()
        for short, srv in types.items():
            name = f"{full}/{short}"
            assert f"rcl_interfaces/srv/{srv.__name__}" in services[name]
            client = ros.node.create_client(srv, name)
            assert client.wait_for_service(timeout_sec=20), name
            req = srv.Request()
            if short in ("get_parameters", "get_parameter_types", "describe_parameters"):
                req.names = [param]
            elif short == "set_parameters":
                req.parameters = [Parameter(name="use_sim_time", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False))]
            elif short == "set_parameters_atomically":
                req.parameters = [Parameter(name="use_sim_time", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False))]
            # A new rclpy client's first request to a ros2-client server can take ~3 s: wait, don't sleep.
            resp = ros.wait_future(client.call_async(req), 30, f"an answer from {name}")
            assert resp is not None, name
            ros.node.destroy_client(client)


def test_rosout_carries_full_node_names(ros, procs):
    # Transient local, as rqt_console reads /rosout: a node's start-up lines may be written before
    # it has discovered this reader; its writer keeps them (1000 lines, 10 s, as rcl's does).
    rosout = ros.collect(Log, "/rosout", qos=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    # Endless episodes: a sim done after one episode may be gone (and its lines with it) before
    # rclpy has discovered it.
    procs.team(2, DEFAULT_GENOME, "-p", "episodes:=0")
    names_wanted = {"mav_sim", "target_tracker", "mav_0.mav_controller", "mav_1.mav_controller"}
    try:
        ros.wait_for(lambda: names_wanted <= {m.name for m in rosout}, 30, f"rosout lines from {names_wanted}")
    except AssertionError:
        raise AssertionError(f"rosout lines came from {sorted({m.name for m in rosout})}, expected {sorted(names_wanted)}")
    flying = [m for m in rosout if m.name == "mav_1.mav_controller" and "flying" in m.msg]
    assert flying and flying[0].level == 20


def test_an_rclpy_clock_drives_use_sim_time(ros, procs):
    rosout = ros.collect(Log, "/rosout", qos=1000)
    clock = ros.node.create_publisher(Clock, "/clock", 10)
    procs.start("target_tracker", "target_tracker", "-p", "use_sim_time:=true")
    tracker = _client(ros, "/target_tracker")
    stamp = Time(sec=4242, nanosec=500)

    def logged_with_sim_time():
        clock.publish(Clock(clock=stamp))
        fut = tracker.set_parameters([RclpyParameter("noise_std_gu", value=0.25)])
        ros.wait_future(fut, 20, "set noise_std_gu")
        ros.spin(0.2)
        return any(m.name == "target_tracker" and "noise_std_gu" in m.msg and (m.stamp.sec, m.stamp.nanosec) == (4242, 500) for m in rosout)

    ros.wait_for(logged_with_sim_time, 40, "a rosout line of /target_tracker stamped with rclpy's /clock (4242.0000005 s)")
