"""Our MCAP recordings in rosbag2's two Python readers (issue 14): `mcap-ros2-support` (decodes from the
schemas stored in the file) and `rosbags` (its own CDR decoder and Kilted type store, with the file's
definitions for our own types). A lockstep recording (`mavteam run --record`) and the offline export
of the same run (`mav-evolve episode --mcap`) decode completely in both and agree."""

import os
import subprocess
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from conftest import BIN, REPO

RUN = ["--settings", "params/evolution-urban.yaml", "--genome", "params/genomes/urban.genome.json", "--episodes", "2", "--seed", "5"]


def record(domain, path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    out = subprocess.run([str(BIN / "mavteam"), "run", *RUN, "--record", str(path)], cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def export(path):
    out = subprocess.run([str(BIN / "mav-evolve"), "episode", *RUN, "--mcap", str(path)], cwd=REPO, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def layout(path):
    """Profile, schema encodings, channel encodings and QoS metadata, message count per topic."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        counts = Counter(summary.channels[c].topic for c, n in summary.statistics.channel_message_counts.items() for _ in range(n))
        return header.profile, summary, counts


def decode_all_mcap_ros2(path):
    by_topic = {}
    with open(path, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    return by_topic


def decode_all_rosbags(path):
    by_topic = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        for connection, _, raw in reader.messages():
            by_topic.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    return by_topic, qos


def odometry(msgs):
    """(stamp, position, orientation) of each distinct odometry message, in stamp order."""
    seen = set()
    for o in msgs:
        p, q = o.pose.pose.position, o.pose.pose.orientation
        seen.add(((o.header.stamp.sec, o.header.stamp.nanosec), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)))
    return sorted(seen)


def test_a_recording_and_the_offline_export_decode_in_both_readers_and_agree(domain, tmp_path):
    live, offline = tmp_path / "live.mcap", tmp_path / "offline.mcap"
    assert record(domain, live) == export(offline), "the same run"
    decoded = {}
    for path in (live, offline):
        profile, summary, counts = layout(path)
        assert profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert all(c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata for c in summary.channels.values())
        a = decode_all_mcap_ros2(path)
        b, qos = decode_all_rosbags(path)
        assert Counter({t: len(v) for t, v in a.items()}) == counts, "mcap-ros2-support decodes every message"
        assert Counter({t: len(v) for t, v in b.items()}) == counts, "rosbags decodes every message"
        assert qos["/sim/settings"][0].durability.name == "TRANSIENT_LOCAL" and qos["/mav_0/odom"][0].durability.name == "VOLATILE"
        for topic in ("/mav_0/odom", "/mav_3/odom"):
            assert odometry(a[topic]) == odometry(b[topic]), f"{path.name} {topic}: both readers read the same"
        decoded[path.name] = a
    for topic in ("/mav_0/odom", "/mav_1/odom", "/mav_2/odom", "/mav_3/odom"):
        assert odometry(decoded["live.mcap"][topic]) == odometry(decoded["offline.mcap"][topic]), topic
    assert len(odometry(decoded["offline.mcap"]["/mav_0/odom"])) == 124 + 180
    ranges = decoded["offline.mcap"]["/mav_0/sonar_4"]
    assert all(r.radiation_type == 0 and r.max_range == 150.0 for r in ranges)
    results = decoded["live.mcap"]["/sim/episode"]
    assert [r.seed for r in results] == [5, 6] and all(r.success for r in results)
    assert {r.header.frame_id for r in decoded["live.mcap"]["/mav_2/battery"]} == {"mav_2/base_link"}
    assert decoded["live.mcap"]["/rosout"], "the run's log lines are recorded too"
