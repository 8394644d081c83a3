"""`propsonar listen -` as a complete sensor: a simulated recording piped into standard input, the
sensor's MAVLink received by pymavlink (bindings generated from the project's dialect) on UDP
loopback. pymavlink must decode DISTANCE_SENSOR at the simulated distance from the sensor's ids,
and the HEARTBEAT, PROPSONAR_STATUS and PROPSONAR_DELAY_SERIES the firmware sends too. The file is
piped as fast as the pipe takes it (no pacing, no sleeps); every wait is bounded.
"""

import os
import socket
import subprocess
import threading

from conftest import run

SENSOR = (1, 158)
MAV_DISTANCE_SENSOR_ULTRASOUND = 1
DISTANCE_M = 0.4
TIMEOUT_S = 60.0


def test_pymavlink_receives_the_distance_sensor_of_a_piped_recording(
    propsonar_bin, propsonar_mavlink, tmp_path
):
    wav = tmp_path / "s.wav"
    run([propsonar_bin, "simulate", "--distance", DISTANCE_M, "--duration", "4", "--out", wav])
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(TIMEOUT_S)
    port = rx.getsockname()[1]
    received = bytearray()
    done = threading.Event()

    def collect():
        while not done.is_set():
            try:
                data, _ = rx.recvfrom(65536)
            except OSError:
                return
            received.extend(data)

    reader = threading.Thread(target=collect, daemon=True)
    reader.start()
    env = dict(os.environ, RUST_LOG="warn", NO_COLOR="1")
    with open(wav, "rb") as audio:
        proc = subprocess.run(
            [str(propsonar_bin), "listen", "-", "--no-records", "--link", f"udp-client:127.0.0.1:{port}"],
            stdin=audio,
            capture_output=True,
            timeout=TIMEOUT_S,
            env=env,
        )
    stderr = proc.stderr.decode(errors="replace")
    assert proc.returncode == 0, stderr
    assert "listen: <stdin>: 4.00 s of audio" in stderr and "0 dropouts" in stderr, stderr
    done.set()
    # wake the reader blocked in recvfrom with an empty datagram, then let it see `done`
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as waker:
        waker.sendto(b"", ("127.0.0.1", port))
    reader.join(timeout=TIMEOUT_S)
    rx.close()

    mav = propsonar_mavlink.MAVLink(None)
    msgs = mav.parse_buffer(bytes(received)) or []
    by_type = {}
    for m in msgs:
        assert (m.get_srcSystem(), m.get_srcComponent()) == SENSOR
        by_type.setdefault(m.get_type(), []).append(m)
    distances = by_type.get("DISTANCE_SENSOR", [])
    # 4 s at 44.1 kHz in 2048-sample frames: 86 estimates (UDP on loopback may lose a few)
    assert len(distances) >= 60, {k: len(v) for k, v in by_type.items()}
    assert all(d.type == MAV_DISTANCE_SENSOR_ULTRASOUND for d in distances)
    late = sorted(d.current_distance for d in distances[len(distances) // 2 :])
    assert abs(late[len(late) // 2] - DISTANCE_M * 100) <= 2, late
    for kind in ("HEARTBEAT", "PROPSONAR_STATUS", "PROPSONAR_DELAY_SERIES"):
        assert by_type.get(kind), f"no {kind}: {sorted(by_type)}"
    status = by_type["PROPSONAR_STATUS"][-1]
    assert status.sample_rate_hz == 44100 and status.frame_len == 2048
    assert abs(status.distance_m - DISTANCE_M) < 0.02
