"""Fixtures of the interop tests: our real binaries as child processes (killed at teardown), a real
rclpy (ROS 2 Kilted, Fast DDS) node per test, one ROS domain id per test, deadlines on every wait.

Run through scripts/test.sh, which puts everything in a private loopback-only network namespace.
"""

import ctypes
import itertools
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("MAVTEAM_BIN_DIR", REPO / "target" / "release"))
DEFAULT_GENOME = REPO / "params" / "genomes" / "default.genome.json"
PAPER_GENOME = REPO / "params" / "genomes" / "paper.genome.json"

# Every DDS participant of the tests stays on loopback (Fast DDS reads this too).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")

_domains = itertools.count(150)


def _in_private_network():
    with open("/proc/self/net/dev") as f:
        names = [line.split(":")[0].strip() for line in f.readlines()[2:]]
    return all(n == "lo" for n in names)


@pytest.fixture(autouse=True, scope="session")
def _private_network():
    assert _in_private_network(), "interop tests must run in a loopback-only network namespace: use scripts/test.sh"


def _die_with_parent():
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


class Processes:
    """Our node processes of one test; stopped (SIGTERM, then SIGKILL) at teardown."""

    def __init__(self, domain, tmp_path):
        self.domain = domain
        self.tmp = tmp_path
        self.children = []

    def start(self, tag, binary, *ros_args, args=()):
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        log = open(self.tmp / f"{tag}.log", "w")
        cmd = [str(BIN / binary), *args]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        p = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
        self.children.append((tag, p))
        return p

    def team(self, team_size, genome=DEFAULT_GENOME, *sim_args, controllers=None, settings=None):
        """Sim, tracker and one controller per MAV (or only those in `controllers`); `settings`: a
        settings file for the sim and every controller."""
        shared = ("-p", f"settings_file:={settings}") if settings else ()
        self.start("mav_sim", "mav_sim", "-p", f"team_size:={team_size}", *shared, *sim_args)
        self.start("target_tracker", "target_tracker")
        for i in range(team_size) if controllers is None else controllers:
            self.start(f"mav_{i}", "mav_controller", "-r", f"__ns:=/mav_{i}", "-p", f"genome_file:={genome}", *shared)

    def log(self, tag):
        return (self.tmp / f"{tag}.log").read_text()

    def stop(self):
        for _, p in self.children:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.time() + 3
        for _, p in self.children:
            try:
                p.wait(max(0.0, deadline - time.time()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def domain():
    return next(_domains)


@pytest.fixture
def procs(domain, tmp_path, request):
    p = Processes(domain, tmp_path)
    yield p
    p.stop()
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        for tag, _ in p.children:
            print(f"--- {tag}\n" + "\n".join(p.log(tag).splitlines()[-15:]))


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


class Ros:
    """A real rclpy node on the test's domain, with waits that fail with a message."""

    def __init__(self, domain):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("interop_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds):
        end = time.time() + seconds
        while time.time() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.time())))

    def wait_for(self, predicate, timeout, what):
        end = time.time() + timeout
        while time.time() < end:
            value = predicate()
            if value:
                return value
            self.executor.spin_once(timeout_sec=0.05)
        raise AssertionError(f"within {timeout} s: {what}")

    def wait_future(self, future, timeout, what):
        self.wait_for(future.done, timeout, what)
        return future.result()

    def collect(self, msg_type, topic, qos=10):
        box = []
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


# rclpy's participant is up this long before a test starts our nodes, as a user's tool usually is:
# these tests are about the behaviour of a tool that is already up. Starting both together is
# test_rclpy_discovery.py's subject (Fast DDS used to miss some of our writers then: vendor/README.md).
HEAD_START_S = 2.0


@pytest.fixture
def ros(domain):
    r = Ros(domain)
    r.spin(HEAD_START_S)
    yield r
    r.close()
