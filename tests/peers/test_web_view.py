"""The live web view in headless Chromium: the page served by `propsonar listen --web` and
`propsonar sitl --web` must show the simulated sensor's distance, pushed over its websocket.
Skips, saying why, only where Debian's chromium is not installed (scripts/install-deps.sh
installs it). Every wait is bounded; nothing sleeps.
"""

import os
import signal
import subprocess

import pytest

from conftest import run
from webview import (
    Lines,
    ListeningSensor,
    chromium,
    chromium_available,
    dump_until,
    free_tcp_port,
    shown,
)

pytestmark = pytest.mark.skipif(
    not chromium_available(),
    reason="headless Chromium not found (/usr/bin/chromium; apt-get install chromium, or set CHROMIUM)",
)

DISTANCE_M = 0.4
# Page loads tried while the simulated vehicle's sensor settles (each is bounded by Chromium's own
# virtual-time budget and timeout).
SITL_ATTEMPTS = 5


def serving_web_view(binary, *args):
    """The binary running with args, once its log says the web view is up; its log lines."""
    env = dict(os.environ, RUST_LOG="info", NO_COLOR="1")
    proc = subprocess.Popen(
        [str(binary), *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env
    )
    log = Lines(proc.stderr)
    try:
        log.wait_for(lambda l: "web view at" in l)
    except BaseException:
        proc.kill()
        proc.wait(timeout=30)
        raise
    return proc, log


def test_the_page_of_listen_shows_the_piped_recordings_distance(propsonar_bin, tmp_path):
    wav = tmp_path / "s.wav"
    run([propsonar_bin, "simulate", "--distance", DISTANCE_M, "--duration", "3", "--out", wav])
    port = free_tcp_port()
    sensor = ListeningSensor(propsonar_bin, wav, port)
    try:
        sensor.wait_for_time(2.9)
        # Every estimate is out; a load whose virtual-time budget ran out before the websocket's
        # snapshot arrived (a loaded machine) still shows the initial "--": load it again.
        dom = dump_until(
            f"http://127.0.0.1:{port}/",
            lambda d: shown(d, "distance") not in (None, "--"),
            timeout_s=30.0,
        )
    finally:
        code = sensor.close()
    assert shown(dom, "status") == "live", dom[-3000:]
    distance = shown(dom, "distance")
    assert distance is not None and abs(float(distance) - DISTANCE_M) < 0.02, distance
    assert shown(dom, "detected") == "wall detected"
    assert int(shown(dom, "quality")) > 50
    assert code == 0, sensor.log.seen


def test_the_page_of_sitl_shows_the_simulated_sensor_and_the_autopilot(propsonar_bin):
    port = free_tcp_port()
    proc, log = serving_web_view(
        propsonar_bin, "sitl", "--link", f"udp-server:127.0.0.1:{free_tcp_port()}",
        "--web", f"127.0.0.1:{port}", "--start-distance", "0.3", "--duration", "120",
    )
    try:
        for _ in range(SITL_ATTEMPTS):
            dom = chromium(f"http://127.0.0.1:{port}/", "--dump-dom")
            if shown(dom, "detected") == "wall detected":
                break
    finally:
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    assert shown(dom, "source").startswith("sitl (ardupilot"), dom[-3000:]
    distance = float(shown(dom, "distance"))
    assert abs(distance - 0.3) < 0.03, distance
    assert "disarmed" in shown(dom, "controller")
    assert "<td>sitl</td>" in dom, "the link counters are shown"
    assert code == 0, log.seen[-20:]


def test_the_page_of_run_shows_a_sensor_routed_to_it(propsonar_bin, tmp_path):
    """`run --web` takes everything from the routed MAVLink: the DISTANCE_SENSOR and
    PROPSONAR_DELAY_SERIES that `listen` sends it over UDP, and the link counters."""
    wav = tmp_path / "s.wav"
    run([propsonar_bin, "simulate", "--distance", DISTANCE_M, "--duration", "3", "--out", wav])
    udp, run_web = free_tcp_port(), free_tcp_port()
    router, log = serving_web_view(
        propsonar_bin, "run", "--link", f"udp-server:127.0.0.1:{udp}", "--web",
        f"127.0.0.1:{run_web}", "--no-heartbeat",
    )
    try:
        sensor = ListeningSensor(
            propsonar_bin, wav, free_tcp_port(), ["--link", f"udp-client:127.0.0.1:{udp}"]
        )
        try:
            sensor.wait_for_time(2.9)
            # The link counters are polled from the router once a second: the sensor's link may
            # appear a period after its first frames.
            dom = dump_until(f"http://127.0.0.1:{run_web}/", lambda d: "<td>udp-server" in d)
        finally:
            sensor.close()
    finally:
        router.send_signal(signal.SIGTERM)
        code = router.wait(timeout=30)
    distance = shown(dom, "distance")
    assert distance is not None and abs(float(distance) - DISTANCE_M) <= 0.02, dom[-3000:]
    assert shown(dom, "source") == "propsonar run"
    assert "<td>udp-server" in dom, "the router's links are listed"
    assert code == 0, log.seen[-20:]
