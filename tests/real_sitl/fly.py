"""Flies propsonar against a real autopilot SITL (ArduCopter or PX4 SIH) end to end.

The autopilot runs as a real SITL binary; `propsonar sitl --sensor-only` feeds it the simulated
acoustic sensor on one port; `propsonar mission` flies a wall-hold mission through GUIDED/OFFBOARD
on another; this script is the pilot on the ground-station port (takeoff, then the observer:
the autopilot's own DISTANCE_SENSOR and the simulator's true state). Writes a CSV of the truth,
the mission's CSV log and metrics, and a JSON summary that the checks assert on.

Usage: fly.py ardupilot|px4 --out DIR [--mission FILE] [--bin PROPSONAR] [--full-range]
ARDUPILOT_DIR / PX4_DIR point at the SITL builds (default: ../shared/sitl beside the repo).
"""

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

REPO = Path(__file__).resolve().parents[2]
SHARED_SITL = REPO.parent / "shared" / "sitl"
# The simulated wall is placed this far north of where the vehicle hovers after takeoff, so the
# mission starts at its initial distance.
TAKEOFF_ALT_M = 1.5
MSG_INTERVAL_US = 20_000  # 50 Hz for the observer's own streams
ARM_TIMEOUT_S = 120  # pre-arm checks (EKF, rangefinder data) may take this long to pass
# PX4 SIH flies on external vision from the simulator's truth (tests/real_sitl/mocap.py), as an
# indoor vehicle flies on motion capture or VIO: on SIH's simulated GPS its EKF2 position wanders
# tens of centimetres, and a wall hold needs a position estimate that does not (README, PX4 setup).
PX4_EXTERNAL_VISION = {
    "EKF2_EV_CTRL": "7",     # fuse external vision horizontal and vertical position, velocity
    "EKF2_HGT_REF": "3",     # height reference: vision
    "EKF2_GPS_CTRL": "0",    # no GPS fusion (the origin comes from SET_GPS_GLOBAL_ORIGIN)
    # the rig's position is good to a few mm (mocap.py: 1 mm noise on the smoothed truth), its
    # velocity is SIH's true one in cm/s steps; below the metadata minimums (0.01), which PX4
    # does not enforce
    "EKF2_EVP_NOISE": "0.005",
    "EKF2_EVV_NOISE": "0.01",
    # SIH's IMU noise is hard-coded, per 250 Hz sample, from a fixed-wing aerobatics paper: accel
    # 0.5/1.7/1.4 m/s^2 (x/y/z), gyro 0.14/0.07/0.03 rad/s while the motors run
    # (simulator_sih/sih.cpp). With EKF2_ACC_NOISE's 0.35 EKF2 trusts that accelerometer, and its
    # output predictor integrates it for EKF2_TAU_VEL (0.25 s): with PX4's defaults its velocity
    # was off by 106 mm/s east, 40 north (std, ulog against SIH's ground truth). The
    # accelerometer's real noise, and an output that follows the fused state within 15-30 ms:
    # 30 mm/s east, 11 north (docs/results/px4-hover.md, tests/real_sitl/hover_probe.py)
    "EKF2_ACC_NOISE": "2.0",
    "EKF2_TAU_POS": "0.03",
    "EKF2_TAU_VEL": "0.015",
    "EKF2_DELAY_MAX": "40",
    # PX4's default position loop (MPC_XY_P 0.95, velocity P/I/D 1.8/0.4/0.2) lets SIH's hover
    # sway about +-40 mm (north, p5-p95) around a steady OFFBOARD target on this rig; stiffer:
    # +-10 mm. No velocity D: on SIH's noisy velocity estimate it makes the acceleration setpoint,
    # and the vehicle, jitter
    "MPC_XY_P": "2.5",
    "MPC_XY_VEL_P_ACC": "5.0",
    "MPC_XY_VEL_I_ACC": "3.0",
    "MPC_XY_VEL_D_ACC": "0.0",
}
# PX4's MAVLink instance that streams the true state to the mocap rig, and the rig's port.
PX4_MOCAP_LINK_PORT, MOCAP_PORT = 19460, 19420
MOCAP_RATE_HZ = 200  # the true state to the rig, and so ODOMETRY back to EKF2


def ardupilot_dir() -> Path:
    return Path(os.environ.get("ARDUPILOT_DIR", SHARED_SITL / "ardupilot"))


def px4_dir() -> Path:
    return Path(os.environ.get("PX4_DIR", SHARED_SITL / "px4"))


def px4_build(work: Path) -> Path:
    """PX4's build folder with working `px4-*` command links. PX4 runs its startup script through
    those links (px4-param, px4-mavlink, ...); a tree copied without symbolic links has them as
    plain files holding the text "px4" (not executable: the script fails with "Permission
    denied"). Then a shadow bin/ in `work` gets the binary and real links; etc/ stays shared."""
    real = px4_dir() / "build/px4_sitl_default"
    links = [f for f in (real / "bin").glob("px4-*") if f.name != "px4-alias.sh"]
    if all(os.access(f, os.X_OK) for f in links):
        return real
    shadow = work / "px4_sitl_default"
    (shadow / "bin").mkdir(parents=True, exist_ok=True)
    # a copy, not a link: PX4 puts the folder of its resolved binary first on the PATH (made
    # once: a running px4 cannot be overwritten)
    if not (shadow / "bin/px4").exists():
        shutil.copy2(real / "bin/px4", shadow / "bin/px4")
    for f in (real / "bin").iterdir():
        target = shadow / "bin" / f.name
        if f.name == "px4" or target.exists() or target.is_symlink():
            continue
        if f.is_file() and f.read_bytes().strip() == b"px4":
            target.symlink_to("px4")
        else:
            shutil.copy2(f, target)
    if not (shadow / "etc").exists():
        (shadow / "etc").symlink_to(real / "etc")
    return shadow


def available(flavour: str) -> str | None:
    """None when the SITL is there, else why not."""
    if flavour == "ardupilot":
        exe = ardupilot_dir() / "build/sitl/bin/arducopter"
    else:
        exe = px4_dir() / "build/px4_sitl_default/bin/px4"
    return None if exe.exists() else f"{exe} not found (set {flavour.upper() if flavour == 'px4' else 'ARDUPILOT'}_DIR)"


def args_unless_absent(ap, flavour: str):
    """The probes' start: `ap` (given its own options) with --record, parsed; None, after
    saying why, when the SITL of `flavour` is not there (the probe then skips)."""
    ap.add_argument("--record", action="store_true")
    args = ap.parse_args()
    why = available(flavour)
    if why:
        print(f"skip: {why}")
        return None
    return args


class Proc:
    """A child process in its own process group, killed with the group."""

    def __init__(self, cmd, log: Path, cwd: Path, env=None):
        self.log = open(log, "wb")
        self.cmd = [str(c) for c in cmd]
        self.p = subprocess.Popen(self.cmd, stdout=self.log, stderr=subprocess.STDOUT, cwd=cwd,
                                  env=env, start_new_session=True)

    def signal(self, sig):
        if self.p.poll() is None:
            os.killpg(self.p.pid, sig)

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        self.signal(signal.SIGKILL)
        self.wait(5)
        self.log.close()


def request_interval(m, msg_id: int, interval_us: int):
    m.mav.command_long_send(m.target_system, m.target_component,
                            mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                            msg_id, interval_us, 0, 0, 0, 0, 0)


# The autopilot's STATUSTEXTs seen while waiting (pre-arm failures), for the log.
STATUSTEXTS: list[str] = []


def wait_msg(m, types, timeout_s, cond=lambda msg: True):
    types = [types] if isinstance(types, str) else list(types)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = m.recv_match(type=types + ["STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is not None and msg.get_type() == "STATUSTEXT" and "STATUSTEXT" not in types:
            if not STATUSTEXTS or STATUSTEXTS[-1] != msg.text:
                STATUSTEXTS.append(msg.text)
            continue
        if msg is not None and cond(msg):
            return msg
    return None


def local_north(m, timeout_s=5.0):
    msg = wait_msg(m, "LOCAL_POSITION_NED", timeout_s)
    return None if msg is None else msg.x


class Observer:
    """Records what the autopilot says on the pilot's link while the mission flies."""

    def __init__(self, m, out: Path):
        self.m = m
        self.rows = open(out / "observer.csv", "w")
        self.rows.write("time_s,msg,a,b,c\n")
        self.t0 = time.monotonic()
        self.ingested = 0          # the autopilot's own DISTANCE_SENSOR (its rangefinder reading)
        self.ingested_cm = []
        self.modes = []
        self.alt_m = None
        self.last = {}
        self.sticks_centred = False

    def pump(self, duration_s: float):
        deadline = time.monotonic() + duration_s
        next_sticks = 0.0
        while time.monotonic() < deadline:
            if self.sticks_centred and time.monotonic() >= next_sticks:
                # the pilot's sticks centred, as in a real hover: ArduPilot's LOITER flies them
                # (SITL's throttle input is otherwise at its minimum, and LOITER descends)
                next_sticks = time.monotonic() + 0.2
                self.m.mav.rc_channels_override_send(self.m.target_system, self.m.target_component,
                                                     1500, 1500, 1500, 1500, 0, 0, 0, 0)
            msg = self.m.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            t = time.monotonic() - self.t0
            kind = msg.get_type()
            self.last[kind] = msg
            if kind == "DISTANCE_SENSOR" and msg.get_srcSystem() == self.m.target_system \
                    and msg.get_srcComponent() == 1:
                self.ingested += 1
                self.ingested_cm.append(msg.current_distance)
                self.rows.write(f"{t:.3f},distance_sensor,{msg.current_distance},{msg.orientation},{msg.id}\n")
            elif kind == "LOCAL_POSITION_NED":
                self.rows.write(f"{t:.3f},local_position,{msg.x:.4f},{msg.y:.4f},{msg.z:.4f}\n")
                self.alt_m = -msg.z
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.type != 6:
                self.modes.append((t, msg.custom_mode, msg.base_mode))
            elif kind == "STATUSTEXT":
                self.rows.write(f"{t:.3f},statustext,{msg.text!r},,\n")

    def close(self):
        self.rows.close()


ARDUCOPTER_GUIDED = 4
ARDUCOPTER_LOITER = 5
ARDUCOPTER_BRAKE = 17
# PX4 custom_mode = main << 16 | sub << 24 (px4_custom_mode.h)
PX4_MAIN_AUTO, PX4_SUB_LOITER, PX4_SUB_TAKEOFF = 4, 3, 2
PX4_MAIN_POSCTL, PX4_MAIN_OFFBOARD = 3, 6


def px4_main_sub(custom_mode: int):
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def command(m, cmd, *params, timeout_s=3.0, tries=5):
    """COMMAND_LONG until it is ACCEPTED (returns True) or refused `tries` times."""
    p = list(params) + [0.0] * (7 - len(params))
    for _ in range(tries):
        m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
        ack = wait_msg(m, "COMMAND_ACK", timeout_s, lambda a: a.command == cmd)
        if ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED:
            return True
        time.sleep(1.0)
    return False


def arm_with_retries(attempt, log) -> bool:
    """Calls attempt() (a mode change and/or an arm command) until it succeeds: the autopilot
    refuses to arm until its pre-arm checks pass (EKF, rangefinder data). False after 120 s."""
    deadline = time.monotonic() + ARM_TIMEOUT_S
    while time.monotonic() < deadline:
        if attempt():
            return True
        time.sleep(2.0)
    log(f"arming: refused for {ARM_TIMEOUT_S} s; the autopilot said: {sorted(set(STATUSTEXTS))}")
    return False


def ardupilot_takeoff(m, log) -> bool:
    """GUIDED, arm (retrying through the pre-arm checks), take off to TAKEOFF_ALT_M, hover."""
    for mid in (mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                mavutil.mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,
                mavutil.mavlink.MAVLINK_MSG_ID_SIM_STATE):
        request_interval(m, mid, MSG_INTERVAL_US)
    def guided_then_arm():
        return (command(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, ARDUCOPTER_GUIDED, tries=1)
                and command(m, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, tries=1))
    if not arm_with_retries(guided_then_arm, log):
        return False
    if not command(m, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_ALT_M):
        log("takeoff refused")
        return False
    ok = wait_msg(m, "LOCAL_POSITION_NED", 40, lambda p: -p.z > 0.95 * TAKEOFF_ALT_M)
    time.sleep(4.0)  # settle in the hover
    return ok is not None


def px4_takeoff(m, log) -> bool:
    """MIS_TAKEOFF_ALT, arm, AUTO.TAKEOFF, wait for the AUTO.LOITER hover."""
    m.mav.param_set_send(m.target_system, m.target_component, b"MIS_TAKEOFF_ALT", TAKEOFF_ALT_M,
                         mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    for mid in (mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                mavutil.mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR):
        request_interval(m, mid, MSG_INTERVAL_US)
    if not arm_with_retries(
            lambda: command(m, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, tries=1), log):
        return False
    if not command(m, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, float("nan"), float("nan"),
                   float("nan"), float("nan")):
        log("takeoff refused")
        return False
    ok = wait_msg(m, "HEARTBEAT", 40, lambda h: h.get_srcComponent() == 1
                  and px4_main_sub(h.custom_mode) == (PX4_MAIN_AUTO, PX4_SUB_LOITER))
    time.sleep(4.0)
    return ok is not None


def hovering_in_hold(flavour, observer, since_s) -> bool:
    """After the mission: the autopilot reports a holding mode (LOITER/BRAKE, AUTO.LOITER)."""
    later = [mode for (t, mode, _) in observer.modes if t >= since_s]
    if not later:
        return False
    last = later[-1]
    if flavour == "ardupilot":
        return last in (ARDUCOPTER_LOITER, ARDUCOPTER_BRAKE)
    return px4_main_sub(last) == (PX4_MAIN_AUTO, PX4_SUB_LOITER)


def mission_initial_distance(path: Path) -> float:
    import tomllib
    with open(path, "rb") as f:
        return float(tomllib.load(f)["initial_distance_m"])


def connect(url: str, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        try:
            m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
            hb = m.wait_heartbeat(timeout=5)
            if hb is not None:
                return m
        except OSError as e:  # the SITL's TCP port is not up yet
            last = e
        time.sleep(0.5)
    raise RuntimeError(f"no heartbeat on {url} in {timeout_s} s ({last})")


def stop_all(procs, flavour: str, work: Path):
    """SIGINT to every process started (newest first), killed after 3 s; PX4 also shut down."""
    for p in reversed(procs):
        p.signal(signal.SIGINT)
        if p.wait(3) is None:
            p.kill()
    if flavour == "px4":
        subprocess.run([px4_build(work) / "bin/px4-shutdown"], cwd=work, timeout=10,
                       capture_output=True)


def px4_start(work: Path, out: Path, procs: list):
    """PX4 SIH on external vision (PX4_EXTERNAL_VISION, the mocap rig started beside it), the
    onboard link at a rate that carries position at tens of Hz; returns the pilot's connection."""
    px4 = px4_build(work)
    env = dict(os.environ, PX4_SYS_AUTOSTART="10040", PX4_SIM_MODEL="sihsim_quadx",
               PX4_SIMULATOR="sihsim", HEADLESS="1",
               **{f"PX4_PARAM_{k}": v for k, v in PX4_EXTERNAL_VISION.items()})
    procs.append(Proc([px4 / "bin/px4", "-d", "-w", work, px4 / "etc"], out / "autopilot.log",
                      work, env=env))
    pilot = connect("udpin:127.0.0.1:14550", 60)
    # The README's PX4 setup: the onboard link (14280 -> 14030) at a rate that carries
    # position at tens of Hz (its default is 4 kB/s).
    for cmd in (["stop", "-u", "14280"],
                ["start", "-x", "-u", "14280", "-r", "400000", "-f", "-m", "onboard",
                 "-o", "14030"],
                # the mocap rig: SIH's true state out on a link of its own, vision back in
                ["start", "-x", "-u", str(PX4_MOCAP_LINK_PORT), "-r", "400000", "-m", "custom",
                 "-o", str(MOCAP_PORT)],
                ["stream", "-r", str(MOCAP_RATE_HZ), "-s", "HIL_STATE_QUATERNION", "-u",
                 str(PX4_MOCAP_LINK_PORT)]):
        subprocess.run([px4 / "bin/px4-mavlink", *cmd], cwd=work, timeout=10, capture_output=True)
    procs.append(Proc([sys.executable, REPO / "tests/real_sitl/mocap.py", "--port",
                       str(MOCAP_PORT)], out / "mocap.log", work))
    return pilot


# The sensor's own link to the companion, for control on its full resolution (--full-range):
# ArduPilot does not forward PROPSONAR_RANGE (docs/results/ardupilot-forwarding.md).
# Experimental: on ArduCopter the plausibility test tripped on honest readings 1.7 s in, and the
# hand-back's COMMAND_ACK did not arrive (both routers also forward between their two links).
SENSOR_COMPANION_PORT = 14590


def fly(flavour: str, out: Path, mission: Path, propsonar: Path, full_range: bool = False) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    work = out / "work"
    work.mkdir(exist_ok=True)
    notes = open(out / "fly.log", "w")

    def log(text):
        line = f"[{time.strftime('%H:%M:%S')}] {flavour}: {text}"
        print(line, flush=True)
        notes.write(line + "\n")

    procs = []
    summary = {"flavour": flavour, "mission": mission.name}
    try:
        if flavour == "ardupilot":
            ap = ardupilot_dir()
            parm = work / "propsonar.parm"
            # The README's ArduPilot setup for a fresh vehicle, nothing more: the sensor on
            # SERIAL1, the companion on SERIAL2, the MAVLink rangefinder forward.
            parm.write_text((REPO / "docs" / "autopilot" / "ardupilot.parm").read_text())
            procs.append(Proc([ap / "build/sitl/bin/arducopter", "--model", "quad", "--speedup", "1",
                               "-I0", "-w", "--defaults",
                               f"{ap / 'Tools/autotest/default_params/copter.parm'},{parm}",
                               "--home", "-35.363261,149.165230,584,0"], out / "autopilot.log", work))
            pilot = connect("tcp:127.0.0.1:5760", 60)
            sensor_links = ["--link", "tcp-client:127.0.0.1:5762"]
            mission_links = ["--link", "tcp-client:127.0.0.1:5763"]
            takeoff = ardupilot_takeoff
        else:
            pilot = px4_start(work, out, procs)
            sensor_links = ["--link", "udp-server:127.0.0.1:14030",
                            "--link", "udp-server:127.0.0.1:19410"]
            mission_links = ["--link", "udp-server:127.0.0.1:14540"]
            takeoff = px4_takeoff
        # The sensor is powered with the vehicle: both autopilots refuse to arm while a configured
        # rangefinder has no data. The wall is placed d0 north of where the vehicle stands, so it
        # hovers at the mission's initial distance after a vertical takeoff.
        request_interval(pilot, mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, MSG_INTERVAL_US)
        n0 = local_north(pilot, 90.0)
        if n0 is None:
            log("no LOCAL_POSITION_NED from the autopilot in 90 s")
            return summary
        d0 = mission_initial_distance(mission)
        wall_north = n0 + d0
        log(f"on the ground at north {n0:.3f} m; the wall is at {wall_north:.3f} m ({d0} m ahead)")
        summary["wall_north_m"] = wall_north
        if full_range:
            sensor_links += ["--link", f"udp-client:127.0.0.1:{SENSOR_COMPANION_PORT}"]
            mission_links += ["--link", f"udp-server:127.0.0.1:{SENSOR_COMPANION_PORT}",
                              "--full-range"]
        summary["full_range"] = full_range
        procs.append(Proc([propsonar, "sitl", "--sensor-only", "--autopilot", flavour,
                           "--wall-north", f"{wall_north:.4f}", "--rangefinder", "false",
                           *sensor_links], out / "sensor.log", work))
        took_off = takeoff(pilot, log)
        summary["took_off"] = took_off
        if not took_off:
            return summary
        obs = Observer(pilot, out)
        obs.sticks_centred = flavour == "ardupilot"
        obs.pump(3.0)
        summary["ingested_before_mission"] = obs.ingested
        run = Proc([propsonar, "mission", mission, *mission_links,
                    "--no-arm", "--log", out / "mission.csv", "--metrics", out / "metrics.json",
                    "--force"], out / "mission.log", work)
        procs.append(run)
        deadline = time.monotonic() + 400
        while run.p.poll() is None and time.monotonic() < deadline:
            obs.pump(1.0)
        summary["mission_exit"] = run.p.poll()
        end_t = time.monotonic() - obs.t0
        summary["alt_at_hand_back_m"] = obs.alt_m
        obs.pump(10.0)  # 10 s after the hand-back: still hovering where it was handed back
        summary["ingested"] = obs.ingested
        summary["hold_after"] = hovering_in_hold(flavour, obs, end_t)
        summary["alt_after_m"] = obs.alt_m
        summary["load"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
        obs.close()
        if (out / "metrics.json").exists():
            summary["metrics"] = json.loads((out / "metrics.json").read_text())
        return summary
    finally:
        stop_all(procs, flavour, work)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        notes.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("flavour", choices=["ardupilot", "px4"])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--mission", type=Path, default=REPO / "examples/missions/sitl-square.toml")
    ap.add_argument("--bin", type=Path, default=REPO / "target/release/propsonar")
    ap.add_argument("--full-range", action="store_true",
                    help="experimental: the sensor also on a link of its own to the companion, "
                         "which controls on its PROPSONAR_RANGE (mission --full-range)")
    args = ap.parse_args()
    why = available(args.flavour)
    if why:
        print(f"skip: {why}")
        return 0
    summary = fly(args.flavour, args.out.resolve(), args.mission.resolve(), args.bin.resolve(),
                  args.full_range)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
