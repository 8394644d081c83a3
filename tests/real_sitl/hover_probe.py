"""Measures PX4 SIH's hover around a steady OFFBOARD position target, with no wall controller.

PX4 SIH runs on the mocap rig as the tier flies it (fly.py's px4_start: external vision from the
simulator's truth); after AUTO.TAKEOFF this script streams one fixed SET_POSITION_TARGET_LOCAL_NED
(where the vehicle hovers) at 50 Hz, switches to OFFBOARD and logs, for `--seconds`, SIH's truth
(HIL_STATE_QUATERNION, smoothed from its degE7 steps as mocap.py does), EKF2's estimate
(LOCAL_POSITION_NED) and the target PX4 tracks to DIR/hover.csv, then reports the north sway
(truth - target, estimate - truth) as percentiles. Where pyulog is installed it also reads PX4's
own log of the flight against SIH's ground truth (vehicle_local_position_groundtruth): the true
horizontal speed (what the simulated acoustic sensor's actuator noise grows with) and EKF2's
velocity error per axis.

`--param NAME=VALUE` (repeatable) sets PX4 parameters on top of the tier's (fly.py's
PX4_EXTERNAL_VISION). `--record` flies twice, with PX4's defaults for every parameter the tier
tunes (the rig's EKF2_EV_CTRL / EKF2_HGT_REF / EKF2_GPS_CTRL kept) and with the tier's, and
writes docs/results/px4-hover.md.

Usage: hover_probe.py [--out DIR] [--seconds 25] [--param MPC_XY_P=1.2 ...] [--record]
"""

import argparse
import glob
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fly  # noqa: E402
from mocap import TruthFilter  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
EARTH_RADIUS_M = 6_378_137.0
SETTLE_S = 5.0  # the first seconds in OFFBOARD are not measured
# PX4 v1.16's defaults for what the tier tunes (fly.py's PX4_EXTERNAL_VISION), and its mocap rate.
PX4_DEFAULTS = {
    "EKF2_EVP_NOISE": "0.1", "EKF2_EVV_NOISE": "0.1", "EKF2_ACC_NOISE": "0.35",
    "EKF2_TAU_POS": "0.25", "EKF2_TAU_VEL": "0.25", "EKF2_DELAY_MAX": "200",
    "MPC_XY_P": "0.95", "MPC_XY_VEL_P_ACC": "1.8", "MPC_XY_VEL_I_ACC": "0.4",
    "MPC_XY_VEL_D_ACC": "0.2",
}


def pick(values, p):
    s = sorted(values)
    return s[min(len(s) - 1, int(p * len(s)))]


def spread(values):
    """p5 / p50 / p95 in mm, or None."""
    if not values:
        return None
    return tuple(round(pick(values, p) * 1e3, 1) for p in (0.05, 0.5, 0.95))


def ulog_stats(work: Path) -> dict:
    """PX4's own log against SIH's ground truth (the last SETTLE_S..3 s cut off); {} without
    pyulog or a log."""
    try:
        import numpy as np
        from pyulog import ULog
    except ImportError:
        return {}
    logs = sorted(glob.glob(str(work / "log/*/*.ulg")))
    if not logs:
        return {}
    u = ULog(logs[-1], ["vehicle_local_position", "vehicle_local_position_groundtruth"])
    d = {x.name: x.data for x in u.data_list}
    g, e = d["vehicle_local_position_groundtruth"], d["vehicle_local_position"]
    t = g["timestamp"]
    s = (t > t[-1] - 20e6) & (t < t[-1] - 3e6)
    speed = np.hypot(g["vx"][s], g["vy"][s])
    out = {"true_speed_p50_mm_s": float(np.median(speed) * 1e3),
           "true_speed_p95_mm_s": float(np.percentile(speed, 95) * 1e3)}
    for k in ("vx", "vy"):
        est = np.interp(t[s], e["timestamp"], e[k])
        out[f"ekf_{k}_error_std_mm_s"] = float(np.std(est - g[k][s]) * 1e3)
    return out


def hover(out: Path, overrides: dict, seconds: float) -> dict:
    """One flight: takeoff, OFFBOARD on one fixed target, `seconds` measured."""
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    work.mkdir(exist_ok=True)
    saved = dict(fly.PX4_EXTERNAL_VISION)
    fly.PX4_EXTERNAL_VISION.update(overrides)
    procs = []
    log = lambda text: print(f"[{time.strftime('%H:%M:%S')}] probe: {text}", flush=True)  # noqa: E731
    try:
        m = fly.px4_start(work, out, procs)
        # the truth on the pilot's link too
        subprocess.run([fly.px4_build(work) / "bin/px4-mavlink", "stream", "-r", "50", "-s",
                        "HIL_STATE_QUATERNION", "-u", "18570"], cwd=work, timeout=10,
                       capture_output=True)
        if not fly.px4_takeoff(m, log):
            return {"error": "takeoff failed"}
        p = fly.wait_msg(m, "LOCAL_POSITION_NED", 5)
        hold = (p.x, p.y, p.z)
        mask = 0b0000_1001_1111_1000  # position only, yaw held at 0
        boot0 = time.monotonic()

        def send():
            m.mav.set_position_target_local_ned_send(
                int((time.monotonic() - boot0) * 1e3), 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                mask, *hold, 0, 0, 0, 0, 0, 0, 0, 0)

        for _ in range(50):
            send()
            time.sleep(0.02)
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1,
                                fly.PX4_MAIN_OFFBOARD, 0, 0, 0, 0, 0)
        rows = open(out / "hover.csv", "w")
        rows.write("time_s,kind,north,east,down\n")
        origin, last_truth, smooth = None, None, TruthFilter()
        truth, pairs = [], []
        t0 = time.monotonic()
        next_send = t0
        while time.monotonic() - t0 < seconds + SETTLE_S:
            if time.monotonic() >= next_send:
                send()
                next_send += 0.02
            msg = m.recv_match(blocking=True, timeout=0.01)
            if msg is None:
                continue
            t = time.monotonic() - t0
            kind = msg.get_type()
            if kind == "HIL_STATE_QUATERNION":
                origin = origin or (msg.lat, msg.lon)
                lat0 = math.radians(origin[0] * 1e-7)
                n = math.radians((msg.lat - origin[0]) * 1e-7) * EARTH_RADIUS_M
                e = math.radians((msg.lon - origin[1]) * 1e-7) * EARTH_RADIUS_M * math.cos(lat0)
                n, e = smooth.update(time.monotonic(), (n, e), (msg.vx * 0.01, msg.vy * 0.01))
                last_truth = (t, n)
                truth.append((t, n))
                rows.write(f"{t:.3f},truth,{n:.4f},{e:.4f},\n")
            elif kind == "LOCAL_POSITION_NED":
                rows.write(f"{t:.3f},estimate,{msg.x:.4f},{msg.y:.4f},{msg.z:.4f}\n")
                if last_truth is not None and t - last_truth[0] < 0.03:
                    pairs.append((t, msg.x, last_truth[1]))
        rows.close()
        pairs = [r for r in pairs if r[0] > SETTLE_S]
        if not pairs:
            return {"error": "no estimate/truth pairs"}
        # the truth's frame is the rig's first fix: the offset to the estimate's, taken as the median
        offset = pick([x - n for (_, x, n) in pairs], 0.5)
        result = {
            "truth_minus_target_north_mm": spread([n + offset - hold[0] for (t, n) in truth
                                                   if t > SETTLE_S]),
            "estimate_minus_truth_north_mm": spread([x - n - offset for (_, x, n) in pairs]),
            "load": " ".join(f"{x:.2f}" for x in os.getloadavg()),
        }
    finally:
        fly.stop_all(procs, "px4", work)
        fly.PX4_EXTERNAL_VISION.clear()
        fly.PX4_EXTERNAL_VISION.update(saved)
    result.update(ulog_stats(work))
    return result


def row(name, r):
    if "error" in r:
        return f"| {name} | {r['error']} | | | | | | |"
    fmt = lambda s: f"{s[0]:+.1f} / {s[2]:+.1f}"  # noqa: E731
    u = lambda k: f"{r[k]:.0f}" if k in r else "n/a"  # noqa: E731
    return (f"| {name} | {fmt(r['truth_minus_target_north_mm'])} | "
            f"{fmt(r['estimate_minus_truth_north_mm'])} | {u('true_speed_p50_mm_s')} | "
            f"{u('true_speed_p95_mm_s')} | {u('ekf_vx_error_std_mm_s')} | "
            f"{u('ekf_vy_error_std_mm_s')} | {r['load']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "target/hover-probe")
    ap.add_argument("--seconds", type=float, default=25.0)
    ap.add_argument("--param", action="append", default=[])
    args = fly.args_unless_absent(ap, "px4")
    if args is None:
        return 0
    overrides = dict(kv.split("=", 1) for kv in args.param)
    runs = [("PX4 defaults (the rig's EV parameters only)", {**PX4_DEFAULTS, **overrides}),
            ("the tier's parameters (fly.py)", overrides)] if args.record \
        else [("the tier's parameters" + (f" + {overrides}" if overrides else ""), overrides)]
    lines = []
    for i, (name, params) in enumerate(runs):
        r = hover(args.out.resolve() / f"run{i}", params, args.seconds)
        print(name, r, flush=True)
        lines.append(row(name, r))
    table = ["| parameters | truth - target north p5 / p95 (mm) | estimate - truth north p5 / p95 "
             "(mm) | true speed p50 (mm/s) | p95 | EKF2 north velocity error std (mm/s) | east | "
             "load |", "|---|---|---|---|---|---|---|---|"] + lines
    print("\n".join(table))
    if args.record:
        text = ["# PX4 SIH hovering on one steady OFFBOARD target", "",
                f"Command: `python3 tests/real_sitl/hover_probe.py --record` ({args.seconds:.0f} s "
                "measured per flight after 5 s in OFFBOARD; no wall controller). SIH on the mocap "
                "rig (tests/real_sitl/mocap.py); the truth is SIH's HIL_STATE_QUATERNION smoothed "
                "from its degE7 steps; speed and EKF2's velocity error from PX4's own log against "
                "SIH's ground truth. SIH's IMU noise is hard-coded (accelerometer 0.5/1.7/1.4 m/s^2 "
                "x/y/z, gyro 0.14/0.07/0.03 rad/s per 250 Hz sample): east (body y, heading north) "
                "is the noisy axis. The simulated acoustic sensor's actuator noise grows with the "
                "true speed. The parameters: README's PX4 section.", ""] + table + [""]
        (REPO / "docs/results/px4-hover.md").write_text("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
