"""Step tests on the real autopilot SITLs and a fit of the mock autopilots' position response.

Flies position steps along north (GUIDED / OFFBOARD LOCAL_NED position targets) on ArduCopter and
PX4 SIH, records the autopilot's own position (LOCAL_POSITION_NED: the frame its position loop
flies targets in, as the mock's does) and the simulator's true north (SIM_STATE /
HIL_STATE_QUATERNION, plotted beside it), and fits the parameters of the sitl crate's vehicle
model (sitl/src/vehicle.rs: P on position with gain Kp, first-order velocity response with time
constant tau, speed and acceleration limits; plus a target delay) by grid least squares. Writes
mock-fit.md (the fitted parameters, residuals), mock-fit.json and mock-fit.png (measured vs
fitted vs the mock's current defaults) to --out.

Usage: step_fit.py [--flavours ardupilot,px4] [--out DIR] [--record]
(--record also copies mock-fit.md, mock-fit.json and mock-fit.png to docs/results/.)
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from pymavlink import mavutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fly  # noqa: E402  (the SITL launchers, connection and takeoff helpers)

REPO = Path(__file__).resolve().parents[2]
# Steps (m north, relative to the hover), each held this long (s): the sizes the square mission
# moves by (80 mm) and a larger one.
STEPS_M = [0.08, -0.08, 0.20, -0.20]
HOLD_S = 8.0
TRUTH_HZ = 50
# The mock's defaults (sitl/src/vehicle.rs VehicleParams::default), for the comparison.
MOCK_DEFAULT = {"kp": 1.0, "tau": 0.25, "max_speed": 1.0, "max_accel": 2.0}
KP_GRID = np.round(np.arange(0.3, 6.01, 0.05), 3)  # PX4 on the tier's MPC gains fits above 5
TAU_GRID = np.round(np.arange(0.05, 1.501, 0.025), 3)
DELAY_GRID = np.round(np.arange(0.0, 0.801, 0.02), 3)


def simulate(t, target, kp, tau, delay, max_speed=1.0, max_accel=2.0, dt=0.005):
    """The mock's vehicle model (no noise, no push) on the target track `target(t)` (sampled at
    `t`), the target seen `delay` s late; returns the north position at `t`."""
    t0, t1 = t[0], t[-1]
    grid = np.arange(t0, t1 + dt, dt)
    tgt = np.interp(grid - delay, t, target, left=target[0])
    p, v = target[0], 0.0
    out = np.empty_like(grid)
    for i, g in enumerate(tgt):
        vc = max(-max_speed, min(max_speed, kp * (g - p)))
        a = max(-max_accel, min(max_accel, (vc - v) / tau))
        v += a * dt
        p += v * dt
        out[i] = p
    return np.interp(t, grid, out)


def fit(t, target, north):
    """Least-squares (Kp, tau, delay) on the grid, coarse to fine."""
    best = None
    for kp in KP_GRID[::4]:
        for tau in TAU_GRID[::4]:
            for delay in DELAY_GRID[::10]:
                r = simulate(t, target, kp, tau, delay) - north
                e = float(np.sqrt(np.mean(r * r)))
                if best is None or e < best[0]:
                    best = (e, kp, tau, delay)
    _, kp0, tau0, delay0 = best
    for kp in KP_GRID[np.abs(KP_GRID - kp0) <= 0.2]:
        for tau in TAU_GRID[np.abs(TAU_GRID - tau0) <= 0.1]:
            for delay in DELAY_GRID[np.abs(DELAY_GRID - delay0) <= 0.2]:
                r = simulate(t, target, kp, tau, delay) - north
                e = float(np.sqrt(np.mean(r * r)))
                if e < best[0]:
                    best = (e, kp, tau, delay)
    return {"rms_m": best[0], "kp": float(best[1]), "tau": float(best[2]), "delay": float(best[3])}


def record_truth(m, rows, duration_s, t0, est, on_tick=None):
    """Appends (t, true lat degE7, true north velocity m/s, estimated north m) for each true-state
    message while pumping `duration_s`, calling `on_tick` every 50 ms. `est` ([north]) holds the
    latest estimate (updated here from `m`, or by `on_tick` where it comes on another link)."""
    deadline = time.monotonic() + duration_s
    next_tick = time.monotonic()
    while time.monotonic() < deadline:
        if on_tick and time.monotonic() >= next_tick:
            on_tick()
            next_tick += 0.05
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            est[0] = msg.x
        elif kind == "SIM_STATE" and msg.lat_int:
            rows.append((time.monotonic() - t0, msg.lat_int, msg.vn, est[0]))
        elif kind == "HIL_STATE_QUATERNION" and msg.lat:
            rows.append((time.monotonic() - t0, msg.lat, msg.vx / 100.0, est[0]))


def true_north(t, lat_e7, vn, time_constant_s=1.0):
    """The true north position at millimetres from the 1.1 cm degE7 fixes and the true velocity:
    the velocity integrated and pulled to the fixes (sitl/src/true_state.rs's filter)."""
    fixes = lat_to_north_m(lat_e7, lat_e7[0])
    out = np.empty_like(fixes)
    p = fixes[0]
    for i in range(len(t)):
        if i:
            dt = t[i] - t[i - 1]
            p += 0.5 * (vn[i] + vn[i - 1]) * dt
            p += (1.0 - math.exp(-dt / time_constant_s)) * (fixes[i] - p)
        out[i] = p
    return out


def lat_to_north_m(lat_e7, ref_e7):
    return (lat_e7 - ref_e7) * 1e-7 * math.pi / 180.0 * 6_378_137.0


def run_flavour(flavour: str, out: Path) -> dict:
    work = out / f"step-{flavour}"
    work.mkdir(parents=True, exist_ok=True)
    procs = []
    result = {"flavour": flavour}
    try:
        if flavour == "ardupilot":
            ap = fly.ardupilot_dir()
            procs.append(fly.Proc([ap / "build/sitl/bin/arducopter", "--model", "quad",
                                   "--speedup", "1", "-I0", "-w", "--defaults",
                                   ap / "Tools/autotest/default_params/copter.parm",
                                   "--home", "-35.363261,149.165230,584,0"],
                                  work / "autopilot.log", work))
            m = fly.connect("tcp:127.0.0.1:5760", 60)
            truth = [m]
        else:
            # on external vision, as the tier flies (fly.PX4_EXTERNAL_VISION)
            m = fly.px4_start(work, work, procs)
            # SIH's true state on its display link
            truth = [mavutil.mavlink_connection("udpin:127.0.0.1:19410", source_system=255,
                                                source_component=191)]
        for mid in (mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                    mavutil.mavlink.MAVLINK_MSG_ID_SIM_STATE):
            fly.request_interval(m, mid, 1_000_000 // TRUTH_HZ)
        if not (fly.ardupilot_takeoff if flavour == "ardupilot" else fly.px4_takeoff)(m, print):
            result["error"] = "takeoff failed"
            return result
        hover = fly.wait_msg(m, "LOCAL_POSITION_NED", 5)
        n0, e0, d0 = hover.x, hover.y, hover.z
        target_n = [n0]
        mask_pos = 0x0DF8  # position only: velocity, acceleration, yaw and yaw rate ignored

        def send_target():
            frame = mavutil.mavlink.MAV_FRAME_LOCAL_NED
            m.mav.set_position_target_local_ned_send(0, m.target_system, m.target_component, frame,
                                                    mask_pos, target_n[0], e0, d0,
                                                    0, 0, 0, 0, 0, 0, 0, 0)

        rows, targets = [], []
        t0 = time.monotonic()
        src = truth[0] if flavour == "px4" else m
        if flavour == "px4":
            for _ in range(30):
                send_target()
                time.sleep(0.05)
            fly.command(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, fly.PX4_MAIN_OFFBOARD, 0)

        est_now = [n0]

        def tick():
            send_target()  # PX4 needs the stream; ArduPilot holds the last one either way
            if flavour == "px4":  # the estimate comes on the pilot link, the truth on SIH's
                while (msg := m.recv_match(type="LOCAL_POSITION_NED", blocking=False)) is not None:
                    est_now[0] = msg.x

        targets.append((0.0, n0))
        record_truth(src, rows, 3.0, t0, est_now, tick)
        for step in STEPS_M:
            target_n[0] = target_n[0] + step
            targets.append((time.monotonic() - t0, target_n[0]))
            send_target()
            record_truth(src, rows, HOLD_S, t0, est_now, tick)
        tr = np.array([r[0] for r in rows])
        lat = np.array([r[1] for r in rows], dtype=float)
        vn = np.array([r[2] for r in rows], dtype=float)
        est = np.array([r[3] for r in rows], dtype=float)
        # the true north in the estimate's frame, aligned over the first 3 s (before any step);
        # the fit is on the estimate: the autopilot's position loop flies targets in its frame,
        # as the mock's does, and the truth wanders from it by the estimator's error
        north = true_north(tr, lat, vn)
        pre = tr < 3.0
        north = north - np.mean(north[pre]) + np.nanmean(est[pre])
        est = np.where(np.isnan(est), np.interp(tr, tr[~np.isnan(est)], est[~np.isnan(est)]), est)
        tt = np.array([t for t, _ in targets])
        tv = np.array([v for _, v in targets])
        target = tv[np.searchsorted(tt, tr, side="right") - 1]
        result.update(fit(tr, target, est))
        result["truth_vs_estimate_rms_m"] = float(np.sqrt(np.mean((north - est) ** 2)))
        default_r = simulate(tr, target, MOCK_DEFAULT["kp"], MOCK_DEFAULT["tau"], 0.0) - est
        result["default_rms_m"] = float(np.sqrt(np.mean(default_r ** 2)))
        np.savetxt(out / f"step-{flavour}.csv", np.column_stack([tr, target, north, est]),
                   delimiter=",", header="time_s,target_north_m,true_north_m,estimated_north_m",
                   comments="", fmt="%.4f")
        return result
    finally:
        fly.stop_all(procs, flavour, work)


def plot(out: Path, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(results), 1, figsize=(10, 3.6 * len(results)), squeeze=False)
    for ax, r in zip(axes[:, 0], results):
        data = np.loadtxt(out / f"step-{r['flavour']}.csv", delimiter=",", skiprows=1)
        t, target, north, est = data[:, 0], data[:, 1], data[:, 2], data[:, 3]
        ax.plot(t, target, "k--", lw=1, label="position target")
        ax.plot(t, est, lw=1.5, label="real SITL: its estimate (LOCAL_POSITION_NED), fitted")
        ax.plot(t, north, lw=1, alpha=0.6, label="real SITL: true north (simulator)")
        ax.plot(t, simulate(t, target, r["kp"], r["tau"], r["delay"]), lw=1,
                label=f"mock fitted: Kp {r['kp']:.2f}/s, tau {r['tau']:.3f} s, delay {r['delay']:.2f} s")
        ax.plot(t, simulate(t, target, MOCK_DEFAULT["kp"], MOCK_DEFAULT["tau"], 0.0), lw=1, alpha=0.7,
                label="mock default: Kp 1.0/s, tau 0.25 s")
        ax.set_title(r["flavour"])
        ax.set_xlabel("time (s)")
        ax.set_ylabel("north (m)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "mock-fit.png", dpi=90)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flavours", default="ardupilot,px4")
    ap.add_argument("--out", type=Path, default=REPO / "target/mock-fit")
    ap.add_argument("--record", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for flavour in args.flavours.split(","):
        why = fly.available(flavour)
        if why:
            print(f"skip {flavour}: {why}")
            continue
        r = run_flavour(flavour, args.out)
        print(json.dumps(r))
        if "error" not in r:
            results.append(r)
    if not results:
        return 1
    plot(args.out, results)
    (args.out / "mock-fit.json").write_text(json.dumps(results, indent=2))
    lines = ["# Mock autopilot position response fitted to the real SITLs", "",
             f"Command: `python3 tests/real_sitl/step_fit.py --flavours {args.flavours} --record` (steps of "
             f"{', '.join(f'{s * 1000:+.0f}' for s in STEPS_M)} mm north, {HOLD_S:.0f} s each, as "
             "GUIDED / OFFBOARD LOCAL_NED position targets; the response fitted is the autopilot's "
             "LOCAL_POSITION_NED north, the frame its position loop flies targets in, as the mock's "
             "does; the simulator's true north is plotted beside it). The model is sitl/src/vehicle.rs's (P on position, first-order "
             "velocity response, 1 m/s and 2 m/s^2 limits) with a target delay; grid least squares.",
             "", "| autopilot | Kp (1/s) | tau (s) | delay (s) | rms (mm) | rms of the mock's "
             "default Kp 1.0, tau 0.25 (mm) | truth vs estimate rms (mm) |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['flavour']} | {r['kp']:.2f} | {r['tau']:.3f} | {r['delay']:.2f} | "
                     f"{r['rms_m'] * 1000:.1f} | {r['default_rms_m'] * 1000:.1f} | "
                     f"{r['truth_vs_estimate_rms_m'] * 1000:.1f} |")
    lines += ["", "Load average at the end: " + " ".join(f"{x:.2f}" for x in __import__("os").getloadavg()),
              "", "![step responses](mock-fit.png)", ""]
    (args.out / "mock-fit.md").write_text("\n".join(lines))
    print("\n".join(lines))
    if args.record:
        import shutil
        for name in ("mock-fit.md", "mock-fit.json", "mock-fit.png"):
            shutil.copy2(args.out / name, REPO / "docs/results" / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
