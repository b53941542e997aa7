"""The live view (issue 14): a WebSocket client speaking the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1, inline schemas)
connects to `mav_bridge` in the test namespace, gets the advertised channels with their ros2msg
schemas, subscribes, and decodes a message of each kind with mcap-ros2-support's decoder built from
the advertised schema. A client that joins late still gets the latched topics (the buildings), as a
late ROS reader of a transient-local topic does."""

import json
import struct
import time

from mcap_ros2._dynamic import generate_dynamic
from websockets.sync.client import connect

from conftest import REPO

URBAN = REPO / "params" / "evolution-urban.yaml"
URBAN_GENOME = REPO / "params" / "genomes" / "urban.genome.json"

# One topic of each kind the run publishes (a MAV's, the sim's, the tracker's, a controller's).
KINDS = ["/clock", "/tf", "/sim/markers", "/sim/obstacles", "/sim/settings", "/sim/target", "/sim/target_state",
         "/target/position", "/mav_1/odom", "/mav_1/battery", "/mav_1/status", "/mav_1/cmd", "/mav_1/sonar_4", "/rosout"]


def open_view(port, within):
    end = time.time() + within
    while True:
        try:
            return connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10, max_size=None)
        except OSError:
            if time.time() > end:
                raise
            time.sleep(0.2)


class Viewer:
    def __init__(self, ws):
        self.ws = ws
        self.channels = {}
        self.info = None
        self.times = []
        self.decoded = {}
        self.subscribed = {}

    def pump(self, seconds):
        end = time.time() + seconds
        while time.time() < end:
            try:
                frame = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                m = json.loads(frame)
                if m["op"] == "serverInfo":
                    self.info = m
                elif m["op"] == "advertise":
                    for c in m["channels"]:
                        self.channels[c["topic"]] = c
            elif frame[0] == 1:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = self.subscribed[sub]
                c = self.channels[topic]
                decoder = generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]]
                self.decoded.setdefault(topic, []).append((log_time, decoder(frame[13:])))
            elif frame[0] == 2:
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])

    def subscribe(self, topics):
        subs = []
        for k, topic in enumerate(topics, start=len(self.subscribed) + 1):
            self.subscribed[k] = topic
            subs.append({"id": k, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def wait_for(self, predicate, timeout, what):
        end = time.time() + timeout
        while time.time() < end:
            if predicate():
                return
            self.pump(0.2)
        raise AssertionError(f"within {timeout} s: {what}; channels {sorted(self.channels)}, decoded {sorted(self.decoded)}")


def test_the_live_view_serves_every_kind_of_topic_with_its_schema_and_sim_time(procs, domain):
    port = 18000 + domain
    procs.start("bridge", "mav_bridge", "-p", f"address:=127.0.0.1:{port}", "-p", "use_sim_time:=true")
    procs.team(2, URBAN_GENOME, "-p", "mode:=realtime", "-p", "episodes:=0", settings=URBAN)
    with open_view(port, 20) as ws:
        check_view(Viewer(ws))
    # A viewer that joins seconds after the latched topics were published still gets them.
    with open_view(port, 5) as ws:
        late = Viewer(ws)
        late.wait_for(lambda: "/sim/obstacles" in late.channels and "/sim/settings" in late.channels, 10, "advertised to a late viewer")
        late.subscribe(["/sim/obstacles", "/sim/settings"])
        late.wait_for(lambda: "/sim/obstacles" in late.decoded and "/sim/settings" in late.decoded, 10, "latched topics re-sent to a late viewer")
        assert len(late.decoded["/sim/obstacles"]) == 1, "the last sample of a depth-1 latched topic, once"


def check_view(v):
    v.wait_for(lambda: v.info is not None and all(k in v.channels for k in KINDS), 30, "every kind advertised")
    assert "time" in v.info["capabilities"]
    for topic in KINDS:
        c = v.channels[topic]
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c
    assert v.channels["/mav_1/odom"]["schemaName"] == "nav_msgs/msg/Odometry"
    assert "MSG: geometry_msgs/Pose" in v.channels["/mav_1/odom"]["schema"]
    v.subscribe(KINDS)
    v.wait_for(lambda: all(k in v.decoded for k in KINDS), 30, "a message of each kind decoded")
    odom = v.decoded["/mav_1/odom"][-1][1]
    assert odom.child_frame_id == "mav_1/base_link" and odom.header.frame_id == "map"
    buildings = [m for m in v.decoded["/sim/obstacles"][0][1].markers if m.ns == "buildings" and m.action == 0]
    assert len(buildings) == 26, "the urban world's buildings, latched: sent to a client that joined after them"
    assert json.loads(v.decoded["/sim/settings"][0][1].data)["team_size"] == 2
    assert v.times and v.times == sorted(v.times), "sim time broadcast, never backwards"
    clock = v.decoded["/clock"][-1][1].clock
    assert abs(v.times[-1] - (clock.sec * 10**9 + clock.nanosec)) < 2 * 10**9, "server time is sim time"
