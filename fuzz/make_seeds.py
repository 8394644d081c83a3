#!/usr/bin/env python3
"""Writes the committed seed corpora of fuzz/corpus/ (run from anywhere; overwrites the seed_*
files it owns). Script targets (scanner, router_core, firmware_input) read the format of
fuzz/src/lib.rs (Forge::script): an op byte per piece, forged frames get their checksum there.
config_loaders seeds are a selector byte (0 run config, 1 mission, 2 estimator config, 3
geometry) and a TOML file, including extreme numbers."""

import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent
REPO = ROOT.parent

HEARTBEAT, PARAM_REQUEST_READ, PARAM_REQUEST_LIST, PARAM_SET = 0, 20, 21, 23
COMMAND_LONG, DISTANCE_SENSOR, STATUSTEXT = 76, 132, 253


def raw(data, meta=0):
    """Raw bytes, in pieces of at most 57 (8 n + 1) bytes, padded to the length class."""
    out = b""
    for i in range(0, len(data), 57):
        chunk = data[i:i + 57]
        code = (len(chunk) - 1 + 7) // 8
        chunk = chunk + bytes(code * 8 + 1 - len(chunk))
        out += bytes([(meta << 5) | (code << 2)]) + chunk
    return out


def frame(msg_id, sysid, compid, payload, meta=0, seq=0, v1=False, signed=False, corrupt=None):
    kind = 2 if corrupt else 1
    op = (meta << 5) | (4 if v1 else 0) | kind
    out = bytes([op]) + struct.pack("<H", msg_id) + bytes([sysid, compid, seq, 1 if signed else 0])
    out += bytes([len(payload)]) + payload
    if signed:
        out += bytes([1]) + struct.pack("<Q", 1 << 41)[:6] + bytes(6)
    if corrupt:
        out += bytes(corrupt)
    return out


def replay(meta=0):
    return bytes([(meta << 5) | 3])


def heartbeat(vehicle_type=2):
    return struct.pack("<IBBBBB", 0, vehicle_type, 3, 0x51, 4, 3)


def command_long(command, target, params=(0.0,) * 7):
    return struct.pack("<7fHBBB", *params, command, target[0], target[1], 0)


def distance_sensor(cm):
    return struct.pack("<IHHHBBBB", 1000, 4, 400, cm, 1, 0, 0, 0)


def param_name(name):
    return name.encode().ljust(16, b"\0")


def param_set(name, value, target=(1, 158)):
    return struct.pack("<fBB", value, *target) + param_name(name) + bytes([9])


def param_read(name, target=(1, 158)):
    return struct.pack("<hBB", -1, *target) + param_name(name)


def statustext(text):
    return bytes([4]) + text.encode().ljust(50, b"\0")


# router_core links by meta & 3: 0 plain (autopilot), 1 ground station, 2 local, 3 signing
# required; meta & 4 ends a datagram; time step 20 ms * meta^3.
PLAIN, GCS, LOCAL, SIGNED = 0, 1, 2, 3
ARM = 400

ROUTER = {
    "seed_traffic": b"".join([
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=PLAIN | 4),
        frame(HEARTBEAT, 255, 190, heartbeat(6), meta=GCS | 4),
        frame(HEARTBEAT, 1, 191, heartbeat(18), meta=LOCAL),
        frame(DISTANCE_SENSOR, 1, 158, distance_sensor(42), meta=LOCAL | 4),
        frame(COMMAND_LONG, 255, 190, command_long(ARM, (1, 1), (1.0,) + (0.0,) * 6), meta=GCS | 4),
        frame(STATUSTEXT, 1, 1, statustext("hello"), meta=PLAIN | 4),
        replay(meta=PLAIN | 4),
    ]),
    "seed_hostile": b"".join([
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=PLAIN | 4),
        frame(HEARTBEAT, 255, 190, heartbeat(6), meta=GCS | 4),
        # An impostor of the autopilot, a rogue ARM, a stranger's distance report.
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=GCS | 4),
        frame(COMMAND_LONG, 42, 190, command_long(ARM, (1, 1), (1.0,) + (0.0,) * 6), meta=GCS | 4),
        frame(DISTANCE_SENSOR, 1, 42, distance_sensor(30), meta=PLAIN | 4),
        # Unsigned and badly signed on the signing link.
        frame(HEARTBEAT, 255, 191, heartbeat(6), meta=SIGNED | 4),
        frame(HEARTBEAT, 255, 191, heartbeat(6), meta=SIGNED | 4, signed=True),
        # 0xFE / 0xFD runs, a corrupted frame, a MAVLink 1 frame, a long silence.
        raw(b"\xfe" * 120, meta=PLAIN),
        raw(b"\xfd\xfe" * 40, meta=GCS),
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=PLAIN | 4, corrupt=(3, 0x40)),
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=PLAIN | 4, v1=True),
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=7),
    ]),
}

# firmware_input: meta & 1 the port (Telem, USB), time step 150 ms * (meta >> 1).
FIRMWARE = {
    "seed_params": b"".join([
        frame(PARAM_REQUEST_LIST, 255, 190, bytes([1, 158]), meta=0),
        frame(PARAM_REQUEST_READ, 255, 190, param_read("PSN_METHOD"), meta=1),
        frame(PARAM_SET, 255, 190, param_set("PSN_RATE_HZ", 25.0), meta=2),
        frame(PARAM_SET, 255, 190, param_set("PSN_FRAME_LEN", 1e30), meta=3),
        frame(PARAM_SET, 255, 190, param_set("PSN_SYSID", float("nan")), meta=4),
        frame(PARAM_SET, 255, 190, param_set("PSN_LOOK_WALL", -1e-30), meta=6),
        frame(HEARTBEAT, 255, 190, heartbeat(6), meta=7),
    ]),
    "seed_commands": b"".join([
        # MAV_CMD_REQUEST_MESSAGE AUTOPILOT_VERSION, PREFLIGHT_CALIBRATION, STORAGE, REBOOT.
        frame(COMMAND_LONG, 255, 190, command_long(512, (1, 158), (148.0,) + (0.0,) * 6), meta=0),
        frame(COMMAND_LONG, 255, 190, command_long(241, (1, 158), (0.0, 0.0, 1.0) + (0.0,) * 4), meta=1),
        frame(COMMAND_LONG, 255, 190, command_long(245, (1, 158), (1.0,) + (0.0,) * 6), meta=6),
        frame(COMMAND_LONG, 255, 190, command_long(246, (1, 158), (0.0, 1.0) + (0.0,) * 5), meta=7),
        raw(b"\xfe" * 60 + b"\xfd" * 60, meta=1),
        frame(COMMAND_LONG, 255, 190, command_long(ARM, (1, 158)), meta=0, corrupt=(9, 1)),
    ]),
}

SCANNER = {
    "seed_mixed": b"".join([
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=3),
        raw(b"\xfd\x09\x00\x00\x00\x01\x01", meta=0),
        frame(DISTANCE_SENSOR, 1, 158, distance_sensor(100), meta=5),
        frame(HEARTBEAT, 1, 1, heartbeat(), v1=True, meta=1),
        frame(STATUSTEXT, 1, 1, statustext("x" * 50), meta=7, signed=True),
        frame(COMMAND_LONG, 255, 190, command_long(ARM, (1, 1)), corrupt=(4, 0x80), meta=2),
        raw(b"\xfe" * 57 + b"\xfd" * 57, meta=4),
        replay(meta=6),
    ]),
    # An id the dialect lacks (65535 wraps to the first), unknown-id framing handled by the
    # router policy: raw v2 headers with ids outside the dialect.
    "seed_unknown": b"".join([
        raw(b"\xfd\x02\x00\x00\x00\x01\x01\x39\x30\x00\xaa\xbb\x12\x34\xfd", meta=1),
        frame(HEARTBEAT, 1, 1, heartbeat(), meta=0),
        raw(b"\xfd\x05\x00\x00\x00\x01\x01\x39\x30\x00", meta=2),
        frame(HEARTBEAT, 2, 1, heartbeat(), meta=4),
    ]),
}

EXTREMES = ["0", "-1", "nan", "inf", "-inf", "1e20", "1e-20", "-0.0", "18446744073709551615",
            "9223372036854775807", "1e308"]


def run_configs():
    yield "seed_trusted", (REPO / "examples/run/trusted.toml").read_text()
    yield "seed_packaged", (REPO / "packaging/propsonar.toml").read_text()
    fields = ["[router]\nstatus_interval_s = {}", "[router]\ndedup_window_ms = {}",
              "[heartbeat]\nrate_hz = {}", "[router.trust]\ntakeover_after_s = {}",
              "[[link]]\nspec = \"udp-server:127.0.0.1:14550\"\npeer_timeout_s = {}"]
    for i, field in enumerate(fields):
        yield f"seed_extreme_{i}", "\n".join(field.format(x) + "\n" for x in EXTREMES[3:7])


def missions():
    for path in sorted((REPO / "examples/missions").glob("*.toml")):
        yield "seed_" + path.stem, path.read_text()
    yield "seed_extreme", (
        'name = "extreme"\ninitial_distance_m = 1e20\n'
        '[[segment]]\nkind = "hold"\ndistance_m = 1e-20\nduration_s = 1e20\n'
        '[[segment]]\nkind = "sine"\ncentre_m = 0.5\namplitude_m = -1e20\nperiod_s = 1e-20\ncycles = 1e20\n'
        '[[segment]]\nkind = "square"\nlow_m = 0.1\nhigh_m = inf\nhalf_period_s = 0\nhalf_periods = 4294967295\n')


def estimator_configs():
    yield "seed_valid", ('method = "beam"\nextraction = "tracked"\nframe_len = 2048\nhop_len = 1024\n'
                         'csd_frames = 6\nband_low_hz = 1000.0\nband_high_hz = 8000.0\n'
                         'min_distance_m = 0.04\nmax_distance_m = 2.0\nmax_speed_m_s = 2.0\n'
                         'wall_direction = [1.0, 0.0, 0.0]\npropeller_direction = [-1.0, 0.0, 0.0]\n'
                         'max_compensation_gain_db = 20.0\ndetect_quality = 10\n')
    yield "seed_extreme", ('frame_len = 18446744073709551615\nhop_len = 0\ncsd_frames = 9223372036854775807\n'
                           'band_low_hz = -1e20\nband_high_hz = 1e20\nmin_distance_m = 1e-20\n'
                           'max_distance_m = 1e38\nwall_direction = [0.0, 0.0, 1e-20]\n')
    yield "seed_tiny_band", ('frame_len = 4096\nsample_rate_hz = 1e-20\nband_low_hz = 1e-20\n'
                             'band_high_hz = 2e-20\nmax_distance_m = 1e20\nmax_speed_m_s = inf\n')


def geometries():
    paper = ('sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]\n'
             '[[propeller]]\nposition = [-0.3, 0.1, 0.0]\n[[propeller]]\nposition = [-0.3, -0.1, 0.0]\n')
    yield "seed_paper", paper
    yield "seed_extreme", ('sound_speed_m_s = 1e20\nmics = [[1e-20, 0.0, 0.0], [-1e-20, 0.0, 0.0]]\n'
                           '[[propeller]]\nposition = [1e20, nan, -inf]\n')
    yield "seed_close", ('sound_speed_m_s = 343.0\nmics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]\n'
                         '[[propeller]]\nposition = [0.0075, 0.0, 0.0]\n')


def write(target, name, data):
    directory = ROOT / "corpus" / target
    directory.mkdir(parents=True, exist_ok=True)
    (directory / name).write_bytes(data)


def main():
    for target, seeds in (("router_core", ROUTER), ("firmware_input", FIRMWARE),
                          ("scanner", SCANNER)):
        for name, data in seeds.items():
            write(target, name, data)
    for selector, seeds in enumerate((run_configs(), missions(), estimator_configs(), geometries())):
        for name, text in seeds:
            write("config_loaders", f"{name}_{selector}", bytes([selector]) + text.encode())


if __name__ == "__main__":
    main()
