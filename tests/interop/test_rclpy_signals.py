"""Teammate signals in rclpy (docs/model.md "Signals between teammates"): our controller flies MAV 0
of a lockstep team of two with a self-organised signalling genome; this rclpy node flies MAV 1 and
speaks for it on /mav_1/signal, a different value each step. MAV 0's yaw is wired to what it hears
alone, so each of its commands shows the value rclpy injected the step before; its own signals
are echoed from /mav_0/signal. A signal no teammate could send is dropped and logged."""

import json
import time

from mav_team_msgs.msg import MavCommand, MavStatus, Signal
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

import mavmodel

STATE = QoSProfile(depth=100, durability=DurabilityPolicy.VOLATILE, reliability=ReliabilityPolicy.RELIABLE)
# /mav_N/signal keeps its last 8 steps for teammates that match late (docs/topics.md).
SIGNALS = QoSProfile(depth=8, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
ARCHITECTURE = "selforg-sonar-9"
INPUTS = 18
STEPS = 25
# How long rclpy holds MAV 1's answer to a step while MAV 0's command, status or odometry of that
# step has not reached it (a reader matched late sees none of the steps flown before).
GRACE_S = 2.0


def genome(path):
    """Yaw = tanh(heard signal); no pitch, roll or detonation; the signal unit says tanh(0.5)."""
    genes = [0.0] * (3 * INPUTS + 5 + INPUTS + 1)
    genes[17] = 1.0                  # yaw weight of input 17, the mean heard signal
    genes[3 * INPUTS + 1 + 3] = -1.0  # detonation bias: never
    genes[-1] = 0.5                  # signal bias
    path.write_text(json.dumps({"format": "mavteam-genome", "format_version": 1, "architecture": ARCHITECTURE, "genes": genes,
                                "provenance": {"tool": "test_rclpy_signals"}}))
    return path


def injected(step):
    return ((step % 7) - 3) / 4.0


def stamp_of(m):
    return (m.header.stamp.sec, m.header.stamp.nanosec)


def test_rclpy_echoes_the_signals_and_a_signal_it_injects_is_heard_next_step(ros, procs, tmp_path):
    settings = tmp_path / "settings.yaml"
    settings.write_text("team_size: 2\nsignals:\n  range_gu: 1000.0\n")
    g = genome(tmp_path / "signal.genome.json")
    node = ros.node
    cmd_pub = node.create_publisher(MavCommand, "/mav_1/cmd", STATE)
    signal_pub = node.create_publisher(Signal, "/mav_1/signal", SIGNALS)
    statuses, odoms, answered = {}, {}, {}
    node.create_subscription(MavStatus, "/mav_1/status", lambda s: statuses.__setitem__(stamp_of(s), s), STATE)
    node.create_subscription(Odometry, "/mav_1/odom", lambda o: odoms.__setitem__(stamp_of(o), o), STATE)
    # Whether rclpy's reader of MAV 0's commands is matched with our writer (its own matched event:
    # the graph listing the writer is not enough, the episode is over within 0.1 s).
    cmds, cmd_matched = [], []
    node.create_subscription(MavCommand, "/mav_0/cmd", cmds.append, STATE,
                             event_callbacks=SubscriptionEventCallbacks(matched=lambda info: cmd_matched.append(info.current_count)))
    own_status = ros.collect(MavStatus, "/mav_0/status", STATE)
    own_odom = ros.collect(Odometry, "/mav_0/odom", STATE)
    echoed = ros.collect(Signal, "/mav_0/signal", SIGNALS)
    # Generous timeouts: a slow machine must not make a step stale (rclpy answers from Python).
    shared = ("-p", f"settings_file:={settings}")
    # The controller first, and the sim once rclpy's reader has matched its command writer: the
    # episode is 25 quick steps, over before a late match would help (in two full runs rclpy saw
    # none of MAV 0's commands, once after its graph already listed the writer).
    procs.start("mav_0", "mav_controller", "-r", "__ns:=/mav_0", "-p", f"genome_file:={g}", "-p", "target_timeout_ms:=20000", *shared)
    ros.wait_for(lambda: cmd_matched and cmd_matched[-1] >= 1, 30, "rclpy's reader matches MAV 0's command writer")
    procs.start("mav_sim", "mav_sim", "-p", "team_size:=2", "-p", "episodes:=1", "-p", "seed:=21", "-p", "lockstep_timeout_ms:=20000", *shared)
    procs.start("target_tracker", "target_tracker")

    first_seen = {}

    def mav_0_seen(stamp):
        return (any(stamp_of(c) == stamp for c in cmds) and any(stamp_of(s) == stamp for s in own_status)
                and any(stamp_of(o) == stamp for o in own_odom))

    def fly_mav_1():
        # Answer every step of MAV 1 whose status has come: its signal first, then its command. The
        # sim waits for the answer (lockstep), so holding it until rclpy has MAV 0's side of the step
        # keeps a late-matched reader of ours from missing the whole quick episode (it did once in CI:
        # no command seen at all).
        for stamp, o in list(odoms.items()):
            s = statuses.get(stamp)
            if stamp in answered or s is None or o.twist.twist.linear.x <= 0.0:
                continue
            if not mav_0_seen(stamp) and time.time() - first_seen.setdefault(stamp, time.time()) < GRACE_S:
                continue
            p = o.pose.pose.position
            signal_pub.publish(Signal(header=o.header, mav_id=1, episode=s.episode, seed=s.seed, step=s.step, position=p,
                                      attacking=False, values=[injected(s.step)]))
            cmd_pub.publish(MavCommand(header=o.header, yaw=0.0, pitch=0.0, roll=0.0, detonate=False, inputs_stale=False))
            answered[stamp] = s.step
        return len(answered) > STEPS + 1

    ros.wait_for(fly_mav_1, 90, f"{STEPS} lockstep steps flown by MAV 1 from rclpy")
    # One message no teammate of a team of two could send: dropped and logged, nothing else changes.
    signal_pub.publish(Signal(mav_id=7, values=[0.0]))
    ros.wait_for(lambda: fly_mav_1() and "message dropped: mav_id 7 is not in a team of 2" in procs.log("mav_0"), 30,
                 "the controller's log line for the foreign signal")

    # rclpy may match our writers a step or two late: every step it saw is checked, and it saw most.
    step_of = {stamp_of(s): s.step for s in own_status}
    yaws = {step_of[stamp_of(c)]: c for c in cmds if stamp_of(c) in step_of}
    seen = [step for step in range(STEPS) if step in yaws]
    assert len(seen) >= STEPS - 5, f"commands of steps {seen} seen in rclpy ({len(cmds)} commands, {len(own_status)} statuses)"
    for step in seen:
        c = yaws[step]
        heard = 0.0 if step == 0 else injected(step - 1)
        assert c.yaw == mavmodel.tanh(heard), f"step {step}: yaw {c.yaw}, expected tanh({heard})"
        assert (c.pitch, c.roll, c.detonate, c.inputs_stale) == (0.0, 0.0, False, False), f"step {step}"
    assert "incomplete within the timeout" not in procs.log("mav_0"), "every step heard MAV 1 in time"
    # Its own signal, echoed: one per step, its place at the start of the step, tanh(0.5).
    pose = {stamp_of(o): o.pose.pose.position for o in own_odom}
    by_step = {s.step: s for s in echoed}
    seen = [step for step in range(STEPS) if step in by_step and stamp_of(by_step[step]) in pose]
    assert len(seen) >= STEPS - 5, f"signals of steps {seen} echoed in rclpy"
    for step in seen:
        s = by_step[step]
        p = pose[stamp_of(s)]
        assert (s.mav_id, s.seed, s.header.frame_id) == (0, 21, "map")
        assert (s.position.x, s.position.y, s.position.z) == (p.x, p.y, p.z)
        assert list(s.values) == [mavmodel.tanh(0.5)] and not s.attacking
