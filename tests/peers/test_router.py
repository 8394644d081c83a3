"""`propsonar run` as a MAVLink router between real peers on UDP loopback (pymavlink, MAVProxy).

A sensor, an autopilot and two ground stations (one QGroundControl-style listening for the router,
one MAVProxy-style connecting to it) exchange tagged messages; each must receive exactly what the
routing rules say, nothing twice. Also: MAVProxy receives the sensor's DISTANCE_SENSOR through the
router, the router's .tlog reads back with mavlogdump, and bad input exits 2 with one line.
Every port is a free port on 127.0.0.1, every wait is bounded.
"""

import os

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: MAVLink 2 everywhere

import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

# The companion's own heartbeat (defaults of `propsonar run`).
COMPANION = (1, 191)
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
# Peers of the UDP test: (sysid, compid).
AUTOPILOT = (1, 1)
SENSOR = (1, 158)
QGC = (255, 190)
MAVPROXY_GCS = (255, 230)
# A free command number for tagged commands (MAV_CMD_USER_1).
USER_COMMAND = 31010
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def free_port(kind=socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RouterProcess:
    """`propsonar run ...` with its log collected; stopped with SIGTERM (clean shutdown)."""

    def __init__(self, binary: Path, args, cwd: Path):
        env = dict(os.environ, RUST_LOG="info", NO_COLOR="1")
        self.proc = subprocess.Popen(
            [str(binary), "run", "--status-interval-s", "1", *map(str, args)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            cwd=cwd,
            env=env,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for raw in self.proc.stderr:
            self.lines.append(ANSI.sub("", raw.decode(errors="replace")).rstrip())

    def log(self) -> str:
        return "\n".join(self.lines)

    def wait_for_log(self, needle: str, timeout_s: float = 10.0, count: int = 1):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if sum(needle in line for line in list(self.lines)) >= count:
                return
            if self.proc.poll() is not None:
                pytest.fail(f"router exited {self.proc.returncode}:\n{self.log()}")
            time.sleep(0.02)
        pytest.fail(f"router never logged {needle!r} x{count}:\n{self.log()}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._reader.join(timeout=5)
        return self.proc.returncode


@pytest.fixture
def start_router(propsonar_bin, tmp_path):
    started = []

    def start(*args):
        router = RouterProcess(propsonar_bin, args, tmp_path)
        started.append(router)
        # The heartbeat attaches after every link started, so server sockets are bound by then.
        router.wait_for_log("link=heartbeat")
        return router

    yield start
    for router in started:
        router.stop()


class Peer:
    """A pymavlink endpoint that keeps everything it receives."""

    def __init__(self, name: str, device: str, ids):
        self.name = name
        self.conn = mavutil.mavlink_connection(device, source_system=ids[0], source_component=ids[1])
        self.received: list = []

    def poll(self):
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            if msg.get_type() != "BAD_DATA":
                self.received.append(msg)

    def heard(self, ids, msg_type="HEARTBEAT") -> bool:
        return any(
            m.get_type() == msg_type and (m.get_srcSystem(), m.get_srcComponent()) == ids
            for m in self.received
        )

    def close(self):
        self.conn.close()


def poll_all(peers, duration_s: float):
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        for peer in peers:
            peer.poll()
        time.sleep(0.005)


def wait_until(peers, condition, what: str, timeout_s: float = 10.0, tick=None):
    """Polls the peers until condition() holds; tick() runs every 0.2 s (e.g. to send heartbeats)."""
    deadline = time.monotonic() + timeout_s
    next_tick = 0.0
    while time.monotonic() < deadline:
        if tick and time.monotonic() >= next_tick:
            tick()
            next_tick = time.monotonic() + 0.2
        for peer in peers:
            peer.poll()
        if condition():
            return
        time.sleep(0.005)
    pytest.fail(f"timed out waiting for {what}")


def heartbeat(peer: Peer, mav_type, autopilot):
    peer.conn.mav.heartbeat_send(mav_type, autopilot, 0, 0, mavlink.MAV_STATE_ACTIVE)


def tag_of(msg):
    """The test's tag carried by each tagged message type, or None for untagged traffic."""
    kind = msg.get_type()
    if kind == "DISTANCE_SENSOR" and msg.id == 7:
        return ("DISTANCE_SENSOR", msg.current_distance)
    if kind == "COMMAND_LONG" and msg.command == USER_COMMAND:
        return ("COMMAND_LONG", int(msg.param1))
    if kind == "COMMAND_ACK" and msg.command == USER_COMMAND:
        return ("COMMAND_ACK", msg.result_param2)
    return None


def command(peer: Peer, target, tag: int):
    peer.conn.mav.command_long_send(target[0], target[1], USER_COMMAND, 0, tag, 0, 0, 0, 0, 0, 0)


def test_udp_routing_between_sensor_autopilot_and_two_ground_stations(start_router):
    ports = {name: free_port() for name in ("autopilot", "sensor", "qgc", "mavproxy")}
    router = start_router(
        f"--link=udp-server:127.0.0.1:{ports['autopilot']}",
        f"--link=udp-server:127.0.0.1:{ports['sensor']}",
        # QGroundControl listens (on 14550 in the field) and the router sends to it.
        f"--link=udp-client:127.0.0.1:{ports['qgc']}",
        f"--link=udp-server:127.0.0.1:{ports['mavproxy']}",
    )
    autopilot = Peer("autopilot", f"udpout:127.0.0.1:{ports['autopilot']}", AUTOPILOT)
    sensor = Peer("sensor", f"udpout:127.0.0.1:{ports['sensor']}", SENSOR)
    qgc = Peer("qgc", f"udpin:127.0.0.1:{ports['qgc']}", QGC)
    gcs2 = Peer("mavproxy", f"udpout:127.0.0.1:{ports['mavproxy']}", MAVPROXY_GCS)
    peers = [autopilot, sensor, qgc, gcs2]
    kinds = {
        "autopilot": (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA),
        "sensor": (mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID),
        "qgc": (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID),
        "mavproxy": (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID),
    }
    ids = {"autopilot": AUTOPILOT, "sensor": SENSOR, "qgc": QGC, "mavproxy": MAVPROXY_GCS}
    try:
        # QGC can only answer once the router has sent it something (the companion heartbeat).
        wait_until(peers, lambda: qgc.heard(COMPANION), "the companion heartbeat at QGC")

        def hello():
            for peer in peers:
                heartbeat(peer, *kinds[peer.name])

        def everyone_heard_everyone():
            return all(
                a.heard(ids[b.name]) and a.heard(COMPANION) for a in peers for b in peers if a is not b
            )

        wait_until(peers, everyone_heard_everyone, "every peer to hear every other", tick=hello)
        poll_all(peers, 0.3)
        for peer in peers:
            peer.received.clear()

        expected = Counter()
        others = [p for p in peers if p is not sensor]
        for i in range(30):  # broadcast: everyone but the sender
            sensor.conn.mav.distance_sensor_send(i, 20, 400, 1000 + i, 1, 7, 0, 255)
            expected.update((p.name, "DISTANCE_SENSOR", 1000 + i) for p in others)
        cases = [
            (qgc, AUTOPILOT, 100, [autopilot]),  # exact target
            (gcs2, SENSOR, 200, [sensor]),
            (gcs2, (1, 0), 300, [autopilot, sensor]),  # any component of system 1
            (qgc, (42, 1), 400, []),  # never heard: dropped
            (qgc, (0, 0), 500, [autopilot, sensor, gcs2]),  # broadcast
        ]
        for sender, target, base, receivers in cases:
            for i in range(5):
                command(sender, target, base + i)
                expected.update((p.name, "COMMAND_LONG", base + i) for p in receivers)
                time.sleep(0.002)
        for i in range(5):  # COMMAND_ACK's target fields are MAVLink 2 extensions
            autopilot.conn.mav.command_ack_send(USER_COMMAND, 0, 0, 600 + i, QGC[0], QGC[1])
            expected[("qgc", "COMMAND_ACK", 600 + i)] += 1
        poll_all(peers, 1.5)

        got = Counter()
        for peer in peers:
            for msg in peer.received:
                tag = tag_of(msg)
                if tag is not None:
                    got[(peer.name, *tag)] += 1
        missing = expected - got
        extra = got - expected
        assert not missing and not extra, f"missing {sorted(missing)}\nextra {sorted(extra)}"
        # The companion's own HEARTBEAT reaches everyone, as an onboard controller.
        for peer in peers:
            companion = [
                m
                for m in peer.received
                if m.get_type() == "HEARTBEAT" and (m.get_srcSystem(), m.get_srcComponent()) == COMPANION
            ]
            assert companion, f"{peer.name} got no companion heartbeat in 1.5 s"
            assert companion[0].type == MAV_TYPE_ONBOARD_CONTROLLER
            assert companion[0].autopilot == MAV_AUTOPILOT_INVALID
    finally:
        for peer in peers:
            peer.close()
    assert router.stop() == 0, router.log()
    # The status line names the links with their counters; nothing arrived damaged.
    status = [line for line in router.lines if "final status:" in line]
    assert status and "crc 0" in status[-1], router.log()


def test_companion_heartbeat_is_one_hertz(start_router):
    port = free_port()
    start_router(f"--link=udp-server:127.0.0.1:{port}")
    gcs = Peer("gcs", f"udpout:127.0.0.1:{port}", QGC)
    try:
        wait_until([gcs], lambda: gcs.heard(COMPANION), "the first companion heartbeat", tick=lambda: heartbeat(gcs, 6, 8))
        gcs.received.clear()
        start = time.monotonic()
        poll_all([gcs], 3.2)
        beats = [m for m in gcs.received if m.get_type() == "HEARTBEAT"]
        elapsed = time.monotonic() - start
    finally:
        gcs.close()
    # 1 Hz: three (or four, by phase) heartbeats in 3.2 s.
    assert 3 <= len(beats) <= 4, f"{len(beats)} heartbeats in {elapsed:.1f} s"


class AcceptedPeer:
    """The far end of the router's tcp-client link: a TCP server socket we accept it on."""

    def __init__(self, listener: socket.socket, ids):
        listener.settimeout(10)
        self.sock, _ = listener.accept()
        self.sock.setblocking(False)
        self.encoder = mavlink.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        self.decoder = mavlink.MAVLink(None)
        self.received = []

    def send(self, msg):
        self.sock.sendall(msg.pack(self.encoder))

    def poll(self):
        while True:
            try:
                data = self.sock.recv(4096)
            except (BlockingIOError, OSError):
                return
            if not data:
                return
            self.received.extend(self.decoder.parse_buffer(data) or [])

    def heard(self, ids, msg_type="HEARTBEAT"):
        return any(
            m.get_type() == msg_type and (m.get_srcSystem(), m.get_srcComponent()) == ids
            for m in self.received
        )

    def close(self):
        self.sock.close()


def tagged_commands(peer) -> Counter:
    return Counter(
        int(m.param1) for m in peer.received if m.get_type() == "COMMAND_LONG" and m.command == USER_COMMAND
    )


def test_tcp_server_with_two_clients_and_a_reconnecting_tcp_client(start_router):
    server_port = free_port(socket.SOCK_STREAM)
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    router = start_router(
        f"--link=tcp-server:127.0.0.1:{server_port}",
        f"--link=tcp-client:127.0.0.1:{listener.getsockname()[1]}",
    )
    a = Peer("a", f"tcp:127.0.0.1:{server_port}", QGC)
    b = Peer("b", f"tcp:127.0.0.1:{server_port}", MAVPROXY_GCS)
    autopilot = AcceptedPeer(listener, AUTOPILOT)
    try:
        def hello():
            heartbeat(a, mavlink.MAV_TYPE_GCS, 8)
            heartbeat(b, mavlink.MAV_TYPE_GCS, 8)
            autopilot.send(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3))

        peers = [a, b, autopilot]
        wait_until(peers, lambda: a.heard(MAVPROXY_GCS) and b.heard(QGC) and a.heard(AUTOPILOT)
                   and autopilot.heard(QGC) and autopilot.heard(MAVPROXY_GCS), "tcp peers to meet", tick=hello)
        for tag in range(10):  # broadcast from one TCP client: the other client and the autopilot
            command(a, (0, 0), tag)
        poll_all(peers, 0.8)
        assert tagged_commands(b) == Counter(range(10))
        assert tagged_commands(autopilot) == Counter(range(10))
        assert tagged_commands(a) == Counter()

        # The autopilot end drops the connection; the router connects again by itself.
        autopilot.close()
        router.wait_for_log("reopening")
        autopilot = AcceptedPeer(listener, AUTOPILOT)
        peers = [a, b, autopilot]
        for peer in peers:
            peer.received.clear()
        for tag in range(20, 30):  # to system 255, any component: both ground stations
            autopilot.send(mavlink.MAVLink_command_long_message(255, 0, USER_COMMAND, 0, tag, 0, 0, 0, 0, 0, 0))
        poll_all(peers, 0.8)
        assert tagged_commands(a) == Counter(range(20, 30))
        assert tagged_commands(b) == Counter(range(20, 30))
    finally:
        for peer in (a, b, autopilot):
            peer.close()
        listener.close()
    assert router.stop() == 0, router.log()


def mavproxy_command(master: str, out: str):
    exe = Path(sys.executable).parent / "mavproxy.py"
    program = [str(exe)] if exe.exists() else [sys.executable, "-m", "MAVProxy.mavproxy"]
    return program + [
        f"--master={master}",
        f"--out={out}",
        "--daemon",
        "--non-interactive",
        "--no-state",
        "--default-modules=",
    ]


def test_mavproxy_receives_the_sensor_distance_through_the_router(start_router, tmp_path):
    sensor_port, mavproxy_port, listen_port = free_port(), free_port(), free_port()
    start_router(
        f"--link=udp-server:127.0.0.1:{sensor_port}", f"--link=udp-server:127.0.0.1:{mavproxy_port}"
    )
    # MAVProxy as the ground station: master on the router's port, forwarding to our listener.
    mavproxy = subprocess.Popen(
        mavproxy_command(f"udpout:127.0.0.1:{mavproxy_port}", f"udpout:127.0.0.1:{listen_port}"),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    sensor = Peer("sensor", f"udpout:127.0.0.1:{sensor_port}", SENSOR)
    listener = Peer("listener", f"udpin:127.0.0.1:{listen_port}", (254, 1))
    try:
        # MAVProxy is in once its output carries the companion heartbeat it got from the router.
        wait_until(
            [sensor, listener],
            lambda: listener.heard(COMPANION),
            "MAVProxy forwarding the router's traffic",
            timeout_s=30,
            tick=lambda: heartbeat(sensor, mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID),
        )
        for i in range(20):
            sensor.conn.mav.distance_sensor_send(i, 20, 400, 2000 + i, 1, 7, 0, 255)
            time.sleep(0.02)
        poll_all([sensor, listener], 1.5)
        distances = [
            m.current_distance
            for m in listener.received
            if m.get_type() == "DISTANCE_SENSOR" and (m.get_srcSystem(), m.get_srcComponent()) == SENSOR
        ]
        assert distances == [2000 + i for i in range(20)]
    finally:
        sensor.close()
        listener.close()
        mavproxy.terminate()
        try:
            mavproxy.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mavproxy.kill()


def test_tlog_is_readable_by_mavlogdump(start_router, tmp_path):
    port = free_port()
    tlog = tmp_path / "flight.tlog"
    router = start_router(f"--link=udp-server:127.0.0.1:{port}", f"--tlog={tlog}")
    sensor = Peer("sensor", f"udpout:127.0.0.1:{port}", SENSOR)
    try:
        wait_until([sensor], lambda: sensor.heard(COMPANION), "the companion heartbeat",
                   tick=lambda: heartbeat(sensor, 0, 8))
        for i in range(25):
            sensor.conn.mav.distance_sensor_send(i, 20, 400, 3000 + i, 1, 7, 0, 255)
            time.sleep(0.01)
        poll_all([sensor], 0.5)
    finally:
        sensor.close()
    assert router.stop() == 0, router.log()
    dump = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "DISTANCE_SENSOR,HEARTBEAT", str(tlog)],
        capture_output=True,
        timeout=60,
        check=True,
    ).stdout.decode()
    distances = [int(v) for v in re.findall(r"current_distance : (\d+)", dump)]
    assert distances == [3000 + i for i in range(25)], dump[:2000]
    assert re.search(r"HEARTBEAT \{type : 18, autopilot : 8", dump), dump[:2000]
    # Timestamps are wall-clock microseconds: mavlogdump prints today's date.
    assert time.strftime("%Y-%m-%d") in dump


@pytest.mark.parametrize(
    "args, message",
    [
        (["--link", "udp:127.0.0.1:1"], "unknown kind `udp`"),
        (["--link", "serial:/dev/ttyACM0"], "expected serial:DEVICE:BAUD"),
        (["--link", "tcp-client:127.0.0.1:notaport"], "is not HOST:PORT"),
        ([], "no links"),
        (["--config", "/nonexistent/run.toml"], "cannot read config"),
        (["--config", "{bad_config}"], "line 2"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(propsonar_bin, tmp_path, args, message):
    bad_config = tmp_path / "bad.toml"
    bad_config.write_text("[router]\ndedup_window_ms = 'soon'\n")
    args = [a.replace("{bad_config}", str(bad_config)) for a in args]
    proc = subprocess.run([str(propsonar_bin), "run", *args], capture_output=True, timeout=30)
    stderr = ANSI.sub("", proc.stderr.decode()).strip()
    assert proc.returncode == 2, stderr
    assert len(stderr.splitlines()) == 1 and message in stderr, stderr
