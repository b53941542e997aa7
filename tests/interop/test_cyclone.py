"""Our own interfaces against a second, independent DDS implementation: Eclipse Cyclone DDS's Python
binding, with the types declared here to match msgs/mav_team_msgs/msg/*.msg. It echoes our command,
status and episode topics, and flies one MAV of a lockstep team itself (mavmodel.py, the same genome):
the episode still equals the offline one."""

import json
import os
import subprocess
import time
from dataclasses import dataclass

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import mavmodel
from conftest import BIN, DEFAULT_GENOME, REPO

os.environ.setdefault(
    "CYCLONEDDS_URI",
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces>"
    "</General></Domain></CycloneDDS>")


def ros_type(package, name):
    return f"{package}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=ros_type("builtin_interfaces", "Time")):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename=ros_type("std_msgs", "Header")):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename=ros_type("geometry_msgs", "Point")):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Quaternion(IdlStruct, typename=ros_type("geometry_msgs", "Quaternion")):
    x: t.float64
    y: t.float64
    z: t.float64
    w: t.float64


@dataclass
class Vector3(IdlStruct, typename=ros_type("geometry_msgs", "Vector3")):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Pose(IdlStruct, typename=ros_type("geometry_msgs", "Pose")):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename=ros_type("geometry_msgs", "PoseWithCovariance")):
    pose: Pose
    covariance: t.array[t.float64, 36]


@dataclass
class Twist(IdlStruct, typename=ros_type("geometry_msgs", "Twist")):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename=ros_type("geometry_msgs", "TwistWithCovariance")):
    twist: Twist
    covariance: t.array[t.float64, 36]


@dataclass
class Odometry(IdlStruct, typename=ros_type("nav_msgs", "Odometry")):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class PointStamped(IdlStruct, typename=ros_type("geometry_msgs", "PointStamped")):
    header: Header
    point: Point


# --- mav_team_msgs, as in msgs/mav_team_msgs/msg/*.msg ----------------------------------------------
@dataclass
class MavCommand(IdlStruct, typename=ros_type("mav_team_msgs", "MavCommand")):
    header: Header
    yaw: t.float64
    pitch: t.float64
    roll: t.float64
    detonate: bool
    inputs_stale: bool


@dataclass
class MavStatus(IdlStruct, typename=ros_type("mav_team_msgs", "MavStatus")):
    header: Header
    mav_id: t.uint32
    episode: t.uint32
    seed: t.uint64
    step: t.uint32
    state: t.uint8
    energy_fu: t.uint32


@dataclass
class MavResult(IdlStruct, typename=ros_type("mav_team_msgs", "MavResult")):
    id: t.uint32
    cause: str
    steps: t.uint32
    energy_fu: t.uint32
    position: Point


@dataclass
class EpisodeResult(IdlStruct, typename=ros_type("mav_team_msgs", "EpisodeResult")):
    header: Header
    episode: t.uint32
    seed: t.uint64
    success: bool
    steps: t.uint32
    has_detonation: bool
    closest_detonation_gu: t.float64
    energy_retained_fu: t.uint32
    mavs: t.sequence[MavResult]
    substituted_commands: t.uint32
    stale_commands: t.uint32
    hits: t.uint32
    target: Point


@dataclass
class GenomeInfo(IdlStruct, typename=ros_type("mav_team_msgs", "GenomeInfo")):
    header: Header
    genome_file: str
    architecture: str
    genes: t.sequence[t.float64]
    sha256: str
    provenance_json: str


STATE = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(100), Policy.Durability.Volatile)
LATCHED = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(100), Policy.Durability.TransientLocal)


class Peer:
    def __init__(self, domain):
        self.dp = DomainParticipant(domain)

    def reader(self, name, kind, qos=STATE):
        return DataReader(self.dp, Topic(self.dp, "rt" + name, kind), qos=qos)

    def writer(self, name, kind, qos=STATE):
        return DataWriter(self.dp, Topic(self.dp, "rt" + name, kind), qos=qos)


def take_until(reader, predicate, timeout, what):
    end = time.time() + timeout
    while time.time() < end:
        for s in reader.take(N=100):
            if predicate(s):
                return s
        time.sleep(0.005)
    raise AssertionError(f"within {timeout} s (Cyclone DDS): {what}")


def offline(seed, team_size):
    out = subprocess.run([str(BIN / "mav-evolve"), "episode", "--genome", str(DEFAULT_GENOME), "--seed", str(seed), "--team-size", str(team_size)],
                         cwd=REPO, capture_output=True, check=True, text=True)
    return json.loads(out.stdout)


def as_outcome(r):
    return {
        "seed": r.seed, "success": r.success, "steps": r.steps,
        "closest_detonation_gu": r.closest_detonation_gu if r.has_detonation else None,
        "energy_retained": r.energy_retained_fu if r.has_detonation else None,
        "hits": r.hits, "target": [r.target.x, r.target.y, r.target.z],
        "mavs": [{"id": m.id, "cause": m.cause, "steps": m.steps, "energy": m.energy_fu, "position": [m.position.x, m.position.y, m.position.z]} for m in r.mavs],
    }


def test_cyclone_echoes_our_interfaces(domain, procs):
    peer = Peer(domain)
    cmd = peer.reader("/mav_0/cmd", MavCommand)
    status = peer.reader("/mav_0/status", MavStatus)
    episodes = peer.reader("/sim/episode", EpisodeResult, LATCHED)
    genome = peer.reader("/mav_0/genome", GenomeInfo, LATCHED)
    procs.team(1, DEFAULT_GENOME, "-p", "episodes:=0", "-p", "seed:=40")
    c = take_until(cmd, lambda c: -1.0 <= c.yaw <= 1.0 and c.header.frame_id == "mav_0/base_link", 30, "a MavCommand on /mav_0/cmd")
    s = take_until(status, lambda s: s.step > 5 and s.state == 0, 30, "a MavStatus of a flying MAV")
    assert s.mav_id == 0 and s.energy_fu == 1000 - s.step
    r = take_until(episodes, lambda r: r.seed == 40, 60, "the EpisodeResult of seed 40")
    assert as_outcome(r) == offline(40, 1) and r.substituted_commands == 0
    g = take_until(genome, lambda g: True, 30, "the latched GenomeInfo")
    assert g.architecture == "paper3d-8in-4out" and len(g.genes) == 29 and g.genome_file.endswith("default.genome.json")
    assert json.loads(g.provenance_json)["tool"].startswith("mav-evolve")
    del c


@pytest.mark.parametrize("seed", [3, 8])
def test_cyclone_flies_one_mav_of_a_lockstep_team(domain, procs, seed):
    genes = json.loads(DEFAULT_GENOME.read_text())["genes"]
    peer = Peer(domain)
    odom = peer.reader("/mav_1/odom", Odometry)
    target = peer.reader("/target/position", PointStamped)
    cmd = peer.writer("/mav_1/cmd", MavCommand)
    episodes = peer.reader("/sim/episode", EpisodeResult, LATCHED)
    # Our controllers fly MAVs 0, 2, 3; this Python peer flies MAV 1 with the same genome.
    procs.team(4, DEFAULT_GENOME, "-p", "episodes:=1", "-p", f"seed:={seed}", controllers=[0, 2, 3])
    targets = {}
    answered = set()
    end = time.time() + 90
    while time.time() < end:
        for b in target.take(N=100):
            targets[(b.header.stamp.sec, b.header.stamp.nanosec)] = (b.point.x, b.point.y, b.point.z)
        for o in odom.take(N=100):
            stamp = (o.header.stamp.sec, o.header.stamp.nanosec)
            tgt = targets.get(stamp)
            if tgt is None:
                # The broadcast for this step is still in flight: the sim re-sends the odometry.
                continue
            p, q = o.pose.pose.position, o.pose.pose.orientation
            yaw, pitch, roll, det = mavmodel.act(genes, mavmodel.inputs((p.x, p.y, p.z), (q.x, q.y, q.z, q.w), tgt))
            cmd.write(MavCommand(header=Header(stamp=Time(*stamp), frame_id="mav_1/base_link"), yaw=yaw, pitch=pitch, roll=roll, detonate=det, inputs_stale=False))
            answered.add(stamp)
        results = episodes.take(N=10)
        if results:
            assert as_outcome(results[0]) == offline(seed, 4), "one MAV flown from Cyclone DDS / Python: same episode as offline"
            assert len(answered) > 20
            return
        time.sleep(0.001)
    raise AssertionError("no EpisodeResult within 90 s")
