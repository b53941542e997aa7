"""Our own interfaces in rclpy: msgs/mav_team_msgs built with colcon and rosidl from PyPI wheels
(scripts/setup-python.sh), imported by real rclpy, echoed from our nodes; the genome swap seen on
the latched GenomeInfo topic."""

import json

from mav_team_msgs.msg import EpisodeResult, GenomeInfo, MavCommand, MavStatus, TargetState
from rclpy.parameter import Parameter as RclpyParameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from conftest import DEFAULT_GENOME, PAPER_GENOME
from test_cyclone import offline

LATCHED = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


def test_rclpy_echoes_our_interfaces_and_sees_the_genome_swap(ros, procs):
    cmds = ros.collect(MavCommand, "/mav_0/cmd")
    status = ros.collect(MavStatus, "/mav_0/status")
    targets = ros.collect(TargetState, "/sim/target_state")
    episodes = ros.collect(EpisodeResult, "/sim/episode", LATCHED)
    genomes = ros.collect(GenomeInfo, "/mav_0/genome", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                                                    reliability=ReliabilityPolicy.RELIABLE))
    procs.team(1, DEFAULT_GENOME, "-p", "episodes:=0", "-p", "seed:=60")
    r = ros.wait_for(lambda: next((e for e in episodes if e.seed == 60), None), 60, "EpisodeResult of seed 60 in rclpy")
    want = offline(60, 1)
    got = {"seed": r.seed, "success": r.success, "steps": r.steps,
           "closest_detonation_gu": r.closest_detonation_gu if r.has_detonation else None,
           "energy_retained": r.energy_retained_fu if r.has_detonation else None,
           "hits": r.hits, "target": [r.target.x, r.target.y, r.target.z],
           "mavs": [{"id": m.id, "cause": m.cause, "steps": m.steps, "energy": m.energy_fu,
                     "position": [m.position.x, m.position.y, m.position.z]} for m in r.mavs]}
    assert got == want
    assert r.substituted_commands == 0
    # The target's state each step, as the tracker reads it: the paper's static target of this episode.
    t = ros.wait_for(lambda: next((s for s in targets if s.seed >= 60 and s.step > 0), None), 30, "a TargetState in rclpy")
    assert t.behaviour == "static" and t.hits_required == 1 and t.position.z == 15.0 and t.header.frame_id == "map"
    # The episodes go on (episodes:=0): commands and status keep coming even if rclpy matched late.
    ros.wait_for(lambda: len(cmds) > 10, 30, "MavCommand messages on /mav_0/cmd in rclpy")
    assert all(-1.0 <= c.yaw <= 1.0 and c.header.frame_id == "mav_0/base_link" for c in cmds)
    ros.wait_for(lambda: any(s.state == MavStatus.STATE_FLYING for s in status), 30, "a MavStatus of a flying MAV in rclpy")
    first = ros.wait_for(lambda: genomes[-1] if genomes else None, 30, "the latched GenomeInfo")
    assert first.genome_file.endswith("default.genome.json") and len(first.genes) == 29
    assert json.loads(first.provenance_json)["settings_hash"].startswith("sha256:")

    client = AsyncParameterClient(ros.node, "/mav_0/mav_controller")
    ros.wait_for(client.services_are_ready, 30, "the controller's parameter services")
    res = ros.wait_future(client.set_parameters([RclpyParameter("genome_file", value=str(PAPER_GENOME))]), 30, "set genome_file").results[0]
    assert res.successful, res.reason
    swapped = ros.wait_for(lambda: next((g for g in genomes if g.genome_file.endswith("paper.genome.json")), None), 30,
                           "GenomeInfo naming the new genome")
    assert list(swapped.genes) == json.loads(PAPER_GENOME.read_text())["genes"]
    assert swapped.sha256 != first.sha256
