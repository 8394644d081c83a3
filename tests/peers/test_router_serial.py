"""`propsonar run` on a serial link made of a socat pty pair: unplug and replug (socat stopped, the
ptys removed, then created again) loses nothing outside the unplugged window, the router never
exits, and random garbage between frames costs only the frames it damaged.
"""

import os

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported

import random
import shutil
import subprocess
import time
from collections import Counter

import pytest
from pymavlink.dialects.v20 import common as mavlink

from test_router import (  # noqa: F401 (start_router is a fixture)
    COMPANION,
    SENSOR,
    USER_COMMAND,
    Peer,
    free_port,
    heartbeat,
    poll_all,
    start_router,
    wait_until,
)

SEED = 0x5E41A1
BAUD = 115200
GCS = (255, 190)


class PtyPair:
    """socat's two linked ptys: the router opens `router_end`, the test writes `peer_end`."""

    def __init__(self, directory):
        self.router_end = directory / "tty-router"
        self.peer_end = directory / "tty-peer"
        self.proc = None

    def plug(self):
        if shutil.which("socat") is None:
            pytest.fail("socat is not installed (scripts/install-deps.sh installs it)")
        self.proc = subprocess.Popen(
            ["socat", f"pty,raw,echo=0,link={self.router_end}", f"pty,raw,echo=0,link={self.peer_end}"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        while not (self.router_end.exists() and self.peer_end.exists()):
            if time.monotonic() > deadline:
                pytest.fail("socat did not create the ptys")
            time.sleep(0.02)

    def unplug(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while self.router_end.exists() or self.peer_end.exists():
            if time.monotonic() > deadline:
                pytest.fail("socat left its ptys behind")
            time.sleep(0.02)


class SerialPeer:
    """The device behind the serial port (the sensor): raw bytes in and out of the pty."""

    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.encoder = mavlink.MAVLink(None, srcSystem=SENSOR[0], srcComponent=SENSOR[1])
        self.decoder = mavlink.MAVLink(None)
        self.received = []

    def frame(self, msg) -> bytes:
        return msg.pack(self.encoder)

    def write(self, data: bytes):
        view = memoryview(data)
        deadline = time.monotonic() + 5
        while view:
            try:
                view = view[os.write(self.fd, view):]
            except BlockingIOError:
                if time.monotonic() > deadline:
                    pytest.fail("the pty stopped taking bytes")
                time.sleep(0.001)

    def poll(self):
        while True:
            try:
                data = os.read(self.fd, 4096)
            except (BlockingIOError, OSError):
                return
            if not data:
                return
            for msg in self.decoder.parse_buffer(data) or []:
                self.received.append(msg)

    def heard(self, ids, msg_type="HEARTBEAT"):
        return any(
            m.get_type() == msg_type and (m.get_srcSystem(), m.get_srcComponent()) == ids
            for m in self.received
        )

    def close(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def distance_frames(peer: SerialPeer, tags):
    return [peer.frame(mavlink.MAVLink_distance_sensor_message(0, 20, 400, t, 1, 7, 0, 255)) for t in tags]


def tags_at(gcs: Peer, kind="DISTANCE_SENSOR"):
    return Counter(m.current_distance for m in gcs.received if m.get_type() == kind and m.id == 7)


def commands_at(peer: SerialPeer):
    return Counter(
        int(m.param1) for m in peer.received if m.get_type() == "COMMAND_LONG" and m.command == USER_COMMAND
    )


def send_commands(gcs: Peer, tags):
    for tag in tags:
        gcs.conn.mav.command_long_send(SENSOR[0], SENSOR[1], USER_COMMAND, 0, tag, 0, 0, 0, 0, 0, 0)
        time.sleep(0.002)


def test_serial_unplug_replug_and_line_noise(start_router, tmp_path):
    rng = random.Random(SEED)
    ptys = PtyPair(tmp_path)
    ptys.plug()
    gcs_port = free_port()
    router = start_router(f"--link=serial:{ptys.router_end}:{BAUD}", f"--link=udp-server:127.0.0.1:{gcs_port}")
    gcs = Peer("gcs", f"udpout:127.0.0.1:{gcs_port}", GCS)
    device = SerialPeer(ptys.peer_end)
    try:
        # Both ends heard: the device sees the companion heartbeat, the GCS sees the device's.
        def hello():
            heartbeat(gcs, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)
            device.write(device.frame(mavlink.MAVLink_heartbeat_message(0, 8, 0, 0, 4, 3)))

        wait_until(
            [gcs, device],
            lambda: device.heard(COMPANION) and gcs.heard(SENSOR) and device.heard(GCS),
            "both ends of the router to hear each other",
            tick=hello,
        )

        # Phase 1: frames with random garbage between them; five frames damaged on purpose.
        frames = distance_frames(device, range(100, 160))
        damaged = set(rng.sample(range(len(frames)), 5))
        stream = bytearray()
        for i, frame in enumerate(frames):
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(0, 30)))
            if i in damaged:
                frame = bytearray(frame)
                frame[12] ^= 0x5A  # inside the payload: the checksum no longer matches
            stream += frame
        for start in range(0, len(stream), 64):  # in pieces, as a UART delivers them
            device.write(bytes(stream[start:start + 64]))
            time.sleep(0.002)
        send_commands(gcs, range(10, 20))
        poll_all([gcs, device], 1.0)
        intact = Counter(100 + i for i in range(len(frames)) if i not in damaged)
        assert tags_at(gcs) == intact, f"seed {SEED:#x}, damaged {sorted(damaged)}"
        assert commands_at(device) == Counter(range(10, 20))

        # Unplug: the ptys disappear; what is sent meanwhile is lost, the router stays up.
        device.close()
        ptys.unplug()
        router.wait_for_log("lost")
        send_commands(gcs, range(50, 55))
        poll_all([gcs], 1.0)
        assert router.proc.poll() is None, router.log()

        # Replug: the router reopens the port by itself.
        ptys.plug()
        device = SerialPeer(ptys.peer_end)
        gcs.received.clear()
        wait_until([gcs, device], lambda: device.heard(COMPANION), "the router to reopen the serial port",
                   tick=lambda: heartbeat(gcs, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID))
        device.received.clear()
        for frame in distance_frames(device, range(200, 260)):
            device.write(frame)
            time.sleep(0.002)
        send_commands(gcs, range(60, 80))
        poll_all([gcs, device], 1.0)
        assert tags_at(gcs) == Counter(range(200, 260))
        assert commands_at(device) == Counter(range(60, 80))
    finally:
        gcs.close()
        device.close()
        if ptys.proc and ptys.proc.poll() is None:
            ptys.unplug()
    assert router.stop() == 0, router.log()
    assert any("serial port" in line and "open" in line for line in router.lines)
