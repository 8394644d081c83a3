"""Measures PX4 SIH's hover around a steady OFFBOARD position target, with no wall controller.

PX4 SIH runs on the mocap rig as the tier flies it (fly.py's px4_start: external vision from the
simulator's truth); after AUTO.TAKEOFF this script streams one fixed SET_POSITION_TARGET_LOCAL_NED
(where the vehicle hovers) at 50 Hz, switches to OFFBOARD and logs, for `--seconds`, SIH's truth
(HIL_STATE_QUATERNION), EKF2's estimate (LOCAL_POSITION_NED) and the target PX4 tracks
(POSITION_TARGET_LOCAL_NED) to DIR/hover.csv, then prints the north sway of each (truth - target,
estimate - truth) as percentiles. `--param NAME=VALUE` (repeatable) sets PX4 parameters at start;
`--zero-velocity` sends velocity 0 as feed-forward beside the position.

Usage: hover_probe.py --out DIR [--seconds 30] [--param MPC_XY_P=1.2 ...] [--zero-velocity]
"""

import argparse
import math
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fly  # noqa: E402
from mocap import TruthFilter  # noqa: E402

EARTH_RADIUS_M = 6_378_137.0


def percentiles(values):
    if not values:
        return "none"
    s = sorted(values)
    pick = lambda p: s[min(len(s) - 1, int(p * len(s)))]  # noqa: E731
    return (f"p5 {pick(0.05) * 1e3:+.1f} p50 {pick(0.5) * 1e3:+.1f} p95 {pick(0.95) * 1e3:+.1f} "
            f"max|.| {max(abs(v) for v in s) * 1e3:.1f} mm (n {len(s)})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--param", action="append", default=[])
    ap.add_argument("--zero-velocity", action="store_true")
    ap.add_argument("--mocap-hz", type=int, default=fly.MOCAP_RATE_HZ)
    args = ap.parse_args()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    work.mkdir(exist_ok=True)
    fly.MOCAP_RATE_HZ = args.mocap_hz
    for kv in args.param:
        k, v = kv.split("=", 1)
        fly.PX4_EXTERNAL_VISION[k] = v
    procs = []
    log = lambda text: print(f"[{time.strftime('%H:%M:%S')}] probe: {text}", flush=True)  # noqa: E731
    try:
        m = fly.px4_start(work, out, procs)
        # the truth on the pilot's link too
        subprocess.run([fly.px4_build(work) / "bin/px4-mavlink", "stream", "-r", "50", "-s",
                        "HIL_STATE_QUATERNION", "-u", "18570"], cwd=work, timeout=10,
                       capture_output=True)
        fly.request_interval(m, mavutil.mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
                             fly.MSG_INTERVAL_US)
        if not fly.px4_takeoff(m, log):
            log("takeoff failed")
            return 1
        p = fly.wait_msg(m, "LOCAL_POSITION_NED", 5)
        hold = (p.x, p.y, p.z)
        log(f"holding north {hold[0]:.3f} east {hold[1]:.3f} down {hold[2]:.3f}")
        mask = 0b0000_1001_1100_0000 if args.zero_velocity else 0b0000_1001_1111_1000
        boot0 = time.monotonic()

        def send():
            m.mav.set_position_target_local_ned_send(
                int((time.monotonic() - boot0) * 1e3), 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                mask, *hold, 0, 0, 0, 0, 0, 0, 0, 0)

        for _ in range(50):
            send()
            time.sleep(0.02)
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        rows = open(out / "hover.csv", "w")
        rows.write("time_s,kind,north,east,down\n")
        origin = None
        truth, est, target, speeds = [], [], [], []
        last_truth = None
        smooth = TruthFilter()  # degE7 fixes are 11 mm steps (mocap.py)
        t0 = time.monotonic()
        next_send = t0
        while time.monotonic() - t0 < args.seconds:
            if time.monotonic() >= next_send:
                send()
                next_send += 0.02
            msg = m.recv_match(blocking=True, timeout=0.01)
            if msg is None:
                continue
            t = time.monotonic() - t0
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                if origin is None:
                    # the rig's origin is its first true fix (on the ground); the vehicle took off
                    # vertically, so the offset is the estimate's, taken once here
                    origin = (msg.lat, msg.lon, msg.alt)
                lat0 = math.radians(origin[0] * 1e-7)
                n = math.radians((msg.lat - origin[0]) * 1e-7) * EARTH_RADIUS_M
                e = math.radians((msg.lon - origin[1]) * 1e-7) * EARTH_RADIUS_M * math.cos(lat0)
                n, e = smooth.update(time.monotonic(), (n, e), (msg.vx * 0.01, msg.vy * 0.01))
                last_truth = (n, e, t)
                truth.append((t, n, e))
                speeds.append(math.hypot(msg.vx, msg.vy) * 0.01)
                rows.write(f"{t:.3f},truth,{n:.4f},{e:.4f},\n")
            elif kind == "LOCAL_POSITION_NED":
                rows.write(f"{t:.3f},estimate,{msg.x:.4f},{msg.y:.4f},{msg.z:.4f}\n")
                if last_truth is not None and t - last_truth[2] < 0.03:
                    est.append((t, msg.x, msg.y, last_truth[0], last_truth[1]))
            elif kind == "POSITION_TARGET_LOCAL_NED":
                rows.write(f"{t:.3f},target,{msg.x:.4f},{msg.y:.4f},{msg.z:.4f}\n")
                target.append((t, msg.x, msg.y))
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.type != 6:
                rows.write(f"{t:.3f},mode,{fly.px4_main_sub(msg.custom_mode)},,\n")
        rows.close()
        # the estimate-truth frame offset (the origins differ by where the rig's first fix was)
        settle = 5.0
        pairs = [r for r in est if r[0] > settle]
        off_n = sorted(r[1] - r[3] for r in pairs)[len(pairs) // 2] if pairs else 0.0
        log(f"estimate - truth north offset (median) {off_n * 1e3:.1f} mm")
        log("estimate - truth north (offset removed): "
            + percentiles([r[1] - r[3] - off_n for r in pairs]))
        log("truth - target north (in the estimate's frame): "
            + percentiles([n + off_n - hold[0] for (t, n, _) in truth if t > settle]))
        log("estimate - target north: "
            + percentiles([r[1] - hold[0] for r in pairs]))
        log("truth - target east: "
            + percentiles([e - hold[1] for (t, _, e) in truth if t > settle]))
        log("true horizontal speed (HIL_STATE_QUATERNION, what the simulated sensor's actuator "
            "noise grows with): " + percentiles(speeds[len(speeds) // 6:]).replace("mm", "mm/s"))
        log(f"targets PX4 reports: north {percentiles([x - hold[0] for (t, x, _) in target if t > settle])}")
        log(f"load {' '.join(f'{x:.2f}' for x in __import__('os').getloadavg())}")
        return 0
    finally:
        fly.stop_all(procs, "px4", work)


if __name__ == "__main__":
    sys.exit(main())
