"""Which of the sensor's messages ArduCopter SITL forwards from the sensor's port to the companion's.

The tier's wiring (fly.py): `propsonar sitl --sensor-only` on SERIAL1 (TCP 5762), the companion
on SERIAL2 (TCP 5763). This starts ArduCopter with the README's parameters and the sensor, then
listens on SERIAL2 as a companion would (it sends a HEARTBEAT each second: ArduPilot forwards only
to channels that have heard MAVLink) and counts the MAVLink 2 frames by (sysid, compid, msgid)
for 15 s. It answers whether the controller can get the sensor's full-resolution PROPSONAR_RANGE
(id 53102, propsonar dialect) through the autopilot. `--record` writes
docs/results/ardupilot-forwarding.md.

Usage: forwarding_probe.py [--bin PROPSONAR] [--record]
"""

import argparse
import collections
import socket
import sys
import time
from pathlib import Path

from pymavlink import mavutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fly  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
LISTEN_S = 15.0
NAMES = {0: "HEARTBEAT", 132: "DISTANCE_SENSOR", 251: "NAMED_VALUE_FLOAT (SIM_TRUTH)",
         53102: "PROPSONAR_RANGE"}


def frames(buf: bytes, ids: collections.Counter) -> bytes:
    """Counts the complete MAVLink 2 frames in `buf`; returns the unparsed rest."""
    i = 0
    while True:
        j = buf.find(b"\xfd", i)
        if j < 0 or len(buf) < j + 12:
            return buf[i:] if j < 0 else buf[j:]
        length, signed = buf[j + 1], buf[j + 2] & 1
        end = j + 12 + length + (13 if signed else 0)
        if len(buf) < end:
            return buf[j:]
        ids[(buf[j + 5], buf[j + 6], buf[j + 7] | buf[j + 8] << 8 | buf[j + 9] << 16)] += 1
        i = end


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", type=Path, default=REPO / "target/debug/propsonar")
    args = fly.args_unless_absent(ap, "ardupilot")
    if args is None:
        return 0
    work = REPO / "target/forwarding-probe"
    work.mkdir(parents=True, exist_ok=True)
    parm = work / "propsonar.parm"
    parm.write_text((REPO / "docs/autopilot/ardupilot.parm").read_text())
    ardu = fly.ardupilot_dir()
    procs = [fly.Proc([ardu / "build/sitl/bin/arducopter", "--model", "quad", "--speedup", "1",
                       "-I0", "-w", "--defaults",
                       f"{ardu / 'Tools/autotest/default_params/copter.parm'},{parm}",
                       "--home", "-35.363261,149.165230,584,0"], work / "autopilot.log", work)]
    ids = collections.Counter()
    try:
        pilot = fly.connect("tcp:127.0.0.1:5760", 60)
        fly.request_interval(pilot, mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000)
        north = fly.local_north(pilot, 60)
        procs.append(fly.Proc([args.bin.resolve(), "sitl", "--sensor-only", "--autopilot",
                               "ardupilot", "--wall-north", f"{north + 0.3:.3f}",
                               "--rangefinder", "false", "--link", "tcp-client:127.0.0.1:5762"],
                              work / "sensor.log", work))
        time.sleep(1.0)
        sock = socket.create_connection(("127.0.0.1", 5763))
        sock.settimeout(0.5)
        enc = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
        buf, next_heartbeat, t0 = b"", 0.0, time.monotonic()
        while time.monotonic() - t0 < LISTEN_S:
            if time.monotonic() >= next_heartbeat:
                next_heartbeat = time.monotonic() + 1.0
                sock.send(enc.heartbeat_encode(mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                               mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                          .pack(enc))
            try:
                buf = frames(buf + sock.recv(65536), ids)
            except socket.timeout:
                pass
        sock.close()
    finally:
        fly.stop_all(procs, "ardupilot", work)
    lines = ["| sysid | compid | msgid | message | frames |", "|---|---|---|---|---|"]
    for (sysid, compid, msgid), n in sorted(ids.items()):
        lines.append(f"| {sysid} | {compid} | {msgid} | {NAMES.get(msgid, '')} | {n} |")
    sensor = {msgid for (_, compid, msgid) in ids if compid == 158}
    verdict = ("PROPSONAR_RANGE is forwarded" if 53102 in sensor else
               "PROPSONAR_RANGE is not forwarded" + (" (DISTANCE_SENSOR is)" if 132 in sensor
                                                      else " (nor DISTANCE_SENSOR)"))
    print("\n".join(lines) + "\n" + verdict)
    if args.record:
        (REPO / "docs/results/ardupilot-forwarding.md").write_text("\n".join([
            "# What ArduCopter SITL forwards from the sensor's port to the companion's", "",
            "Command: `python3 tests/real_sitl/forwarding_probe.py --record` (ArduCopter 4.7 SITL "
            "with docs/autopilot/ardupilot.parm; `propsonar sitl --sensor-only` on SERIAL1, a "
            f"companion heartbeating on SERIAL2; MAVLink 2 frames counted on SERIAL2 for "
            f"{LISTEN_S:.0f} s; the sensor is (1, 158)).", "", *lines, "", verdict + ".", ""]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
