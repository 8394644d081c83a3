"""A motion-capture rig for PX4 SIH: the simulator's true state, as external vision, into EKF2.

PX4 SIH's EKF2 runs on simulated GPS by default, and its local position wanders by tens of
centimetres in a hover (0.65 m in 2 s once). A wall hold at centimetres needs a position estimate
that does not wander: indoors, a real vehicle gets it from motion capture or VIO. This process is
that rig: it reads SIH's true state (HIL_STATE_QUATERNION, on a MAVLink instance of its own) and
sends it back as ODOMETRY (frame LOCAL_NED, estimator VISION; the position smoothed from its
1.1 cm degE7 steps (TruthFilter) with 1 mm of noise, the true velocity in the body frame) with
the local frame's origin as SET_GPS_GLOBAL_ORIGIN, for EKF2 with EKF2_EV_CTRL 7 (position and velocity), EKF2_HGT_REF 3 (vision) and EKF2_GPS_CTRL 0 (see
fly.py's PX4_EXTERNAL_VISION).

The local frame is north/east/down from the first true fix, on the equirectangular projection
`propsonar sitl --sensor-only` also uses (sitl/src/true_state.rs), so both place the truth alike.

It also asks the same link for LOCAL_POSITION_NED and reports, every 10 s, how far EKF2's
north/east estimate is from the truth it was given (largest, mean and median error over the last
10 s, against a truth 20 ms old at most); MOCAP_DUMP=FILE writes every estimate and true fix with
its arrival time, for a lag analysis; MOCAP_RAW_FIXES=1 sends the fixes unsmoothed (the 1.1 cm
staircase EKF2 then tracks, for comparison).

Usage: mocap.py --port LOCAL (PX4's instance sends to it); runs until killed (SIGINT is quiet).
"""

import argparse
import math
import os
import random
import time

from pymavlink import mavutil

EARTH_RADIUS_M = 6_378_137.0
NOISE_M = 0.001  # a good mocap system's position noise
ORIGIN_REPEATS = 3  # SET_GPS_GLOBAL_ORIGIN sent this many times, once a second, from the start
MAV_ESTIMATOR_TYPE_VISION = 3


def body_from_ned(q, v):
    """v (NED) in the body frame of attitude q = (w, x, y, z), body to NED: R(q)^T v."""
    w, x, y, z = q
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return tuple(sum(r[i][j] * v[i] for i in range(3)) for j in range(3))


class TruthFilter:
    """HIL_STATE_QUATERNION's latitude/longitude come in degE7: 11 mm steps north, 9 mm east here.
    Fed as they are, EKF2 tracks the staircase (its estimate then sways +-7 mm around the truth
    and the position loop chases that). As `propsonar sitl --sensor-only` does
    (sitl/src/true_state.rs), the true velocity is integrated between fixes and pulled to each
    fix with a 1 s time constant, which averages the steps down to millimetres."""

    TIME_CONSTANT_S = 1.0
    MAX_GAP_S = 0.5

    def __init__(self):
        self.t = None
        self.ne = None
        self.v = (0.0, 0.0)

    def update(self, now: float, measured_ne, velocity_ne):
        if self.t is None or not 0.0 <= now - self.t <= self.MAX_GAP_S:
            self.ne = tuple(measured_ne)
        else:
            dt = now - self.t
            gain = 1.0 - math.exp(-dt / self.TIME_CONSTANT_S)
            predicted = [self.ne[i] + 0.5 * (self.v[i] + velocity_ne[i]) * dt for i in range(2)]
            self.ne = tuple(predicted[i] + gain * (measured_ne[i] - predicted[i])
                            for i in range(2))
        self.t, self.v = now, tuple(velocity_ne)
        return self.ne


def median(values):
    return sorted(values)[len(values) // 2] if values else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    dump = open(os.environ["MOCAP_DUMP"], "w") if os.environ.get("MOCAP_DUMP") else None
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{args.port}", source_system=255,
                                   source_component=mavutil.mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY)
    origin = None
    origin_sent, next_origin = 0, 0.0
    sent, next_report = 0, time.monotonic() + 10.0
    truth_ne, worst_m, asked = None, 0.0, 0.0
    sums = [0.0, 0.0, 0]  # north and east error sums, count: the mean error (a frame offset)
    errors = []
    last_q, fresh = None, 0  # true states that differ from the one before (the truth's own rate)
    smooth = TruthFilter() if not os.environ.get("MOCAP_RAW_FIXES") else None
    while True:
        msg = m.recv_match(type=["HIL_STATE_QUATERNION", "LOCAL_POSITION_NED"], blocking=True,
                           timeout=1.0)
        if msg is None:
            continue
        if time.monotonic() >= asked:
            asked = time.monotonic() + 5.0
            m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                    mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000,
                                    0, 0, 0, 0, 0)
        if dump is not None:
            if msg.get_type() == "LOCAL_POSITION_NED":
                dump.write(f"{time.monotonic():.4f},ekf,{msg.x:.4f},{msg.y:.4f}\n")
            else:
                dump.write(f"{time.monotonic():.4f},truth,{msg.lat},{msg.lon}\n")
        if msg.get_type() == "LOCAL_POSITION_NED":
            if truth_ne is not None and time.monotonic() - truth_ne[2] <= 0.02:
                error_m = math.hypot(msg.x - truth_ne[0], msg.y - truth_ne[1])
                worst_m = max(worst_m, error_m)
                errors.append(error_m)
                sums = [sums[0] + msg.x - truth_ne[0], sums[1] + msg.y - truth_ne[1], sums[2] + 1]
            continue
        if origin is None:
            origin = (msg.lat, msg.lon, msg.alt)
            print(f"mocap: origin lat {msg.lat * 1e-7:.7f} lon {msg.lon * 1e-7:.7f} "
                  f"alt {msg.alt * 1e-3:.3f} m", flush=True)
        now = time.monotonic()
        if origin_sent < ORIGIN_REPEATS and now >= next_origin:
            # altitude 0: EKF2 keeps its global altitude continuous when an origin is set, so an
            # origin at the true 489 m AMSL would move its local z by 489 m; a mocap frame has
            # no AMSL anyway, and north/east are what the sensor places the truth by
            m.mav.set_gps_global_origin_send(1, origin[0], origin[1], 0, int(time.time() * 1e6))
            origin_sent, next_origin = origin_sent + 1, now + 1.0
        lat0 = math.radians(origin[0] * 1e-7)
        north = math.radians((msg.lat - origin[0]) * 1e-7) * EARTH_RADIUS_M
        east = math.radians((msg.lon - origin[1]) * 1e-7) * EARTH_RADIUS_M * math.cos(lat0)
        down = -(msg.alt - origin[2]) * 1e-3
        if smooth is not None:
            north, east = smooth.update(now, (north, east), (msg.vx * 0.01, msg.vy * 0.01))
        truth_ne = (north, east, now)
        fresh += tuple(msg.attitude_quaternion) != last_q
        last_q = tuple(msg.attitude_quaternion)
        x, y, z = (v + rng.gauss(0.0, NOISE_M) for v in (north, east, down))
        nan = float("nan")
        covariance = [nan] + [0.0] * 20  # unknown: EKF2_EVP_NOISE / EKF2_EVV_NOISE apply
        q = list(msg.attitude_quaternion)
        vx, vy, vz = body_from_ned(q, (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01))
        # time_usec 0: PX4 stamps it on arrival (no timesync with this rig)
        m.mav.odometry_send(0, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                            mavutil.mavlink.MAV_FRAME_BODY_FRD, x, y, z, q, vx, vy, vz,
                            nan, nan, nan, covariance, covariance, 0, MAV_ESTIMATOR_TYPE_VISION,
                            100)
        sent += 1
        if now >= next_report:
            print(f"mocap: {sent} ODOMETRY sent; now north {north:.3f} east {east:.3f} "
                  f"down {down:.3f}; EKF2's largest north/east error {worst_m * 1e3:.1f} mm, "
                  f"mean {sums[0] / max(sums[2], 1) * 1e3:.1f} / {sums[1] / max(sums[2], 1) * 1e3:.1f} mm "
                  f"({sums[2]} pairs), median {median(errors) * 1e3:.1f} mm; {fresh} fresh true states",
                  flush=True)
            fresh = 0
            next_report, worst_m, sums, errors = now + 10.0, 0.0, [0.0, 0.0, 0], []


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        pass
