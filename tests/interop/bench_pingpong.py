"""Round-trip latency on loopback (a benchmark, not a test): an rclpy pinger against our Rust echo node
(mavteam_echo, ros2-client/RustDDS) and against an rclpy echo node (Fast DDS), in the same run.

    scripts/bench-pingpong.sh            # runs this inside a loopback-only network namespace

Prints median and p99 round-trip times of N pings (std_msgs/msg/Header), one at a time.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

REPO = Path(__file__).resolve().parents[2]
N = int(os.environ.get("PINGS", "2000"))
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

ECHO = """
import rclpy, sys
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
rclpy.init()
n = rclpy.create_node("rclpy_echo")
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
pub = n.create_publisher(Header, "/pong", qos)
n.create_subscription(Header, "/ping", pub.publish, qos)
rclpy.spin(n)
"""


def measure(node, pub, box, label):
    deadline = time.time() + 30
    while node.count_subscribers("/ping") == 0 or node.count_publishers("/pong") == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.time() > deadline:
            raise SystemExit(f"{label}: echo node not matched within 30 s")
    # Warm-up until a pong of this echo comes back (the previous echo may linger in discovery).
    box.clear()
    while not box:
        pub.publish(Header(frame_id="warmup"))
        rclpy.spin_once(node, timeout_sec=0.1)
        if time.time() > deadline:
            raise SystemExit(f"{label}: no pong within 30 s")
    rtts = []
    for i in range(N):
        box.clear()
        tag = f"{i}"
        t0 = time.perf_counter()
        pub.publish(Header(frame_id=tag))
        while not any(h.frame_id == tag for h in box):
            rclpy.spin_once(node, timeout_sec=1.0)
            if time.perf_counter() - t0 > 5:
                raise SystemExit(f"{label}: ping {i} lost")
        rtts.append((time.perf_counter() - t0) * 1e6)
    rtts.sort()
    print(f"{label:>34}: {N} pings, median {rtts[N // 2]:.0f} us, p99 {rtts[int(N * 0.99)]:.0f} us, min {rtts[0]:.0f} us")


def main():
    rclpy.init()
    node = rclpy.create_node("pinger")
    box = []
    pub = node.create_publisher(Header, "/ping", QOS)
    node.create_subscription(Header, "/pong", box.append, QOS)
    bin_dir = Path(os.environ.get("MAVTEAM_BIN_DIR", REPO / "target" / "release"))
    for label, cmd in (("rclpy -> mavteam_echo (RustDDS)", [str(bin_dir / "mavteam_echo"), "--ros-args", "-r", "ping:=/ping", "-r", "pong:=/pong"]),
                       ("rclpy -> rclpy echo (Fast DDS)", [sys.executable, "-c", ECHO])):
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            measure(node, pub, box, label)
        finally:
            p.terminate()
            p.wait()
        time.sleep(1.0)  # let the echo's endpoints disappear from discovery
    rclpy.shutdown()


if __name__ == "__main__":
    main()
