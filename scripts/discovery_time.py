"""How long an rclpy peer takes to see a whole team's ROS graph (the swarm issue's figure).

Starts an rclpy node (ROS 2 Kilted, Fast DDS), then `mavteam run --team-size N` (lockstep, the
launcher's default controller layout: a container above 8 MAVs), and prints, from the launch, when
rclpy first listed every node (mav_sim, target_tracker, each /mav_i/mav_controller) and every
/mav_i/odom and /mav_i/cmd topic. scripts/bench-discovery.sh runs it inside a loopback-only
network namespace, as the tests run (`scripts/bench-discovery.sh --team-size 64`);
docs/performance.md records the figures.
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--team-size", type=int, default=64)
    ap.add_argument("--domain", type=int, default=81)
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--head-start-s", type=float, default=0.0, help="rclpy runs this long before the team starts")
    ap.add_argument("--settings", help="passed to mavteam run (e.g. params/evolution-swarm-256.yaml)")
    a = ap.parse_args()
    os.environ["ROS_DOMAIN_ID"] = str(a.domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy  # after the environment is set: Fast DDS reads it at init

    rclpy.init()
    node = rclpy.create_node("discovery_probe")
    n = a.team_size
    want_nodes = {"/mav_sim", "/target_tracker"} | {f"/mav_{i}/mav_controller" for i in range(n)}
    want_topics = {f"/mav_{i}/{leaf}" for i in range(n) for leaf in ("odom", "cmd")}
    cmd = [str(REPO / "target" / "release" / "mavteam"), "run", "--team-size", str(n), "--episodes", "1000"]
    if a.settings:
        cmd += ["--settings", a.settings]
    end = time.monotonic() + a.head_start_s
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    t0 = time.monotonic()
    team = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen_nodes = seen_topics = None
    names, topics = set(), set()
    try:
        while time.monotonic() - t0 < a.timeout_s and (seen_nodes is None or seen_topics is None):
            rclpy.spin_once(node, timeout_sec=0.05)
            now = time.monotonic() - t0
            if seen_nodes is None:
                names = {(ns.rstrip("/") + "/" + name) for name, ns in node.get_node_names_and_namespaces()}
                if want_nodes <= names:
                    seen_nodes = now
            if seen_topics is None:
                topics = {t for t, _ in node.get_topic_names_and_types()}
                if want_topics <= topics:
                    seen_topics = now
            if team.poll() is not None:
                sys.exit(f"mavteam run ended early (exit {team.returncode})")
    finally:
        team.terminate()
        try:
            team.wait(10)
        except subprocess.TimeoutExpired:
            team.kill()
        node.destroy_node()
        rclpy.shutdown()
    fmt = lambda t: f"{t:.2f} s" if t is not None else f"not within {a.timeout_s:.0f} s"
    print(f"{n} MAVs: rclpy listed all {len(want_nodes)} nodes after {fmt(seen_nodes)}, all {len(want_topics)} odom/cmd topics after {fmt(seen_topics)}")
    for what, missing in (("nodes", want_nodes - names), ("topics", want_topics - topics)):
        if missing:
            print(f"  {len(missing)} {what} never listed, e.g. {sorted(missing)[:5]}")
    return 0 if seen_nodes is not None and seen_topics is not None else 1


if __name__ == "__main__":
    sys.exit(main())
