"""propsonar-dialect against pymavlink: bindings generated with mavgen from the same XML decode the
frames the Rust crate wrote, and the Rust decoder reads frames pymavlink wrote (with garbage, a
corrupted frame and a signed frame in between).

The Rust side is mav-dialect/examples/frames.rs (PROPSONAR_DIALECT_FRAMES, built by 40-peers.sh).
"""

import json
import random
import struct

import pytest

from conftest import env_path, run

SEED = 20261214


def f32(x: float) -> float:
    """x rounded to the nearest f32, as a MAVLink float field carries it."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def same_value(rust, py) -> bool:
    if isinstance(py, float):
        return rust is not None and f32(float(rust)) == f32(py)
    if isinstance(py, (list, tuple)):
        return len(rust) == len(py) and all(same_value(r, p) for r, p in zip(rust, py))
    return rust == py


@pytest.fixture(scope="module")
def frames_bin():
    return env_path("PROPSONAR_DIALECT_FRAMES")


@pytest.fixture(scope="module")
def rust_frames(frames_bin, tmp_path_factory):
    """(raw bytes, expected messages as JSON) written by the Rust crate."""
    out = tmp_path_factory.mktemp("frames") / "rust.bin"
    lines = run([frames_bin, "encode", out]).decode().splitlines()
    return out.read_bytes(), [json.loads(line) for line in lines]


def parse_all(mav_module, data: bytes):
    mav = mav_module.MAVLink(None)
    mav.robust_parsing = True
    msgs = mav.parse_buffer(data) or []
    return mav, [m for m in msgs if m.get_type() != "BAD_DATA"]


def test_pymavlink_decodes_every_rust_frame_field_by_field(propsonar_mavlink, rust_frames):
    data, expected = rust_frames
    mav, msgs = parse_all(propsonar_mavlink, data)
    assert len(msgs) == len(expected), [m.get_type() for m in msgs]
    assert mav.total_receive_errors == 0
    for msg, want in zip(msgs, expected):
        assert msg.get_type() == want["name"]
        assert msg.get_msgId() == want["msg_id"]
        assert msg.crc_extra == want["crc_extra"], want["name"]
        assert msg.get_srcSystem() == want["sysid"]
        assert msg.get_srcComponent() == want["compid"]
        assert msg.get_seq() == want["seq"]
        magic = msg.get_msgbuf()[0]
        assert magic == (0xFD if want["version"] == 2 else 0xFE)
        assert want["fields"], f"{want['name']}: the Rust helper printed no fields"
        for name, value in want["fields"].items():
            got = getattr(msg, name)
            assert same_value(value, got), f"{want['name']}.{name}: rust {value} pymavlink {got}"


def test_delay_series_rebuilds_in_python_from_the_documented_rule(propsonar_mavlink, rust_frames):
    data, _ = rust_frames
    _, msgs = parse_all(propsonar_mavlink, data)
    slices = [m for m in msgs if m.get_type() == "PROPSONAR_DELAY_SERIES"]
    assert len(slices) == 3
    total = slices[0].total_len
    series = [None] * total
    for m in slices:
        assert (m.sequence, m.total_len, m.first_lag, m.lag_step) == (
            slices[0].sequence, total, slices[0].first_lag, slices[0].lag_step)
        for k in range(m.count):
            q = m.data[k]
            series[m.offset + k] = m.value_min + q * (m.value_max - m.value_min) / 255.0
    assert None not in series
    # frames.rs puts the echo peak at lag 170: element j covers lags first_lag + j*lag_step ...
    peak = max(range(total), key=lambda j: series[j])
    lags = range(slices[0].first_lag + peak * slices[0].lag_step,
                 slices[0].first_lag + (peak + 1) * slices[0].lag_step)
    assert 170 in lags
    assert max(series) == pytest.approx(slices[0].value_max)


def test_an_arrays_wall_reads_back_the_way_ardupilot_and_px4_read_it(propsonar_mavlink, rust_frames):
    """frames.rs sends a wall 0.74 m away whose normal is 23 deg right and 5 deg down, as an
    oriented DISTANCE_SENSOR and as OBSTACLE_DISTANCE. PX4 takes a CUSTOM sensor's yaw from the
    quaternion; ArduPilot's proximity backend takes element j at j * increment_f + angle_offset and
    keeps only values within [min_distance, max_distance]."""
    import math

    data, _ = rust_frames
    _, msgs = parse_all(propsonar_mavlink, data)
    custom = [m for m in msgs if m.get_type() == "DISTANCE_SENSOR"
              and m.orientation == propsonar_mavlink.MAV_SENSOR_ROTATION_CUSTOM]
    assert len(custom) == 1
    w, x, y, z = custom[0].quaternion
    yaw = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    pitch = math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))))
    assert yaw == pytest.approx(23.0, abs=1e-3)
    assert pitch == pytest.approx(-5.0, abs=1e-3)
    assert custom[0].current_distance == 74

    (obstacle,) = [m for m in msgs if m.get_type() == "OBSTACLE_DISTANCE"]
    assert obstacle.frame == propsonar_mavlink.MAV_FRAME_BODY_FRD
    count = min(int(360.0 / abs(obstacle.increment_f) + 0.5), 72)
    valid = [(j * obstacle.increment_f + obstacle.angle_offset, d)
             for j, d in enumerate(obstacle.distances[:count])
             if d not in (0, 65535) and obstacle.min_distance <= d <= obstacle.max_distance]
    assert len(valid) >= 10
    # Horizontal rays: the plane is d / (cos(el) cos(angle - az)) away, nearest about the normal
    # (within a sector: neighbours of the normal can round to the same centimetre).
    for angle, d in valid:
        want = 74 / (math.cos(math.radians(5.0)) * math.cos(math.radians(angle - 23.0)))
        assert d == round(want), (angle, d)
    angle, _ = min(valid, key=lambda v: v[1])
    assert abs(angle - 23.0) <= obstacle.increment_f


def test_rust_decodes_pymavlink_frames_among_garbage(propsonar_mavlink, frames_bin):
    mav_module = propsonar_mavlink
    sender = mav_module.MAVLink(None, srcSystem=1, srcComponent=190)
    data = [(i * 7) % 256 for i in range(100)] + [0] * 28
    messages = [
        sender.heartbeat_encode(mav_module.MAV_TYPE_GCS, mav_module.MAV_AUTOPILOT_INVALID, 0, 0,
                                mav_module.MAV_STATE_ACTIVE),
        sender.distance_sensor_encode(4321, 5, 200, 73, mav_module.MAV_DISTANCE_SENSOR_ULTRASOUND,
                                      1, mav_module.MAV_SENSOR_ROTATION_YAW_270, 9,
                                      horizontal_fov=0.5, vertical_fov=0.25,
                                      quaternion=[1.0, 0.0, 0.0, 0.0], signal_quality=64),
        sender.propsonar_status_encode(
            uptime_ms=777, sample_rate_hz=44100, estimate_rate_hz=21.5, frame_len=1024,
            method=mav_module.PROPSONAR_METHOD_CHANNEL,
            extraction=mav_module.PROPSONAR_EXTRACTION_PAPER,
            flags=mav_module.PROPSONAR_STATUS_FLAGS_CALIBRATED, delay_s=0.0021, distance_m=0.36,
            quality=55, peak_sidelobe_db=6.5, mic_level_dbfs=[-30.25, -31.0],
            clip_count=[0, 12], cpu_load=333, dma_overruns=0),
        sender.propsonar_delay_series_encode(
            time_boot_ms=888, sample_rate_hz=44100, value_min=-0.5, value_max=2.0, sequence=9,
            first_lag=10, lag_step=2, total_len=100, offset=0, count=100, data=data),
        sender.param_request_read_encode(1, 158, b"PSN_MAX_DIST", -1),
        sender.command_long_encode(1, 158, mav_module.MAV_CMD_PREFLIGHT_CALIBRATION, 0,
                                   0, 0, 1, 0, 0, 0, 0),
    ]
    rng = random.Random(SEED)
    stream = bytearray()
    for msg in messages:
        stream += bytes(rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(rng.randrange(60)))
        stream += msg.pack(sender)
    # a corrupted copy of the first frame, then a signed frame
    bad = bytearray(messages[0].pack(sender))
    bad[12] ^= 0xFF
    stream += bad
    signer = mav_module.MAVLink(None, srcSystem=1, srcComponent=191)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.link_id = 3
    signer.signing.timestamp = 1_000_000
    signer.signing.sign_outgoing = True
    signed_msg = signer.heartbeat_encode(mav_module.MAV_TYPE_ONBOARD_CONTROLLER,
                                         mav_module.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mav_module.MAV_STATE_STANDBY)
    stream += signed_msg.pack(signer)

    lines = [json.loads(line) for line in run([frames_bin, "decode"], input_bytes=bytes(stream))
             .decode().splitlines()]
    decoded = [line for line in lines if "name" in line]
    stats = lines[-1]["stats"]
    assert [d["name"] for d in decoded] == [m.get_type() for m in messages] + ["HEARTBEAT"], (
        f"seed {SEED}")
    assert stats["frames"] == len(messages) + 1
    assert stats["bad_crc"] >= 1, "the corrupted frame is counted"
    assert decoded[-1]["signed"] is True and decoded[-1]["compid"] == 191
    assert not any(d["signed"] for d in decoded[:-1])
    for msg, got in zip(messages, decoded):
        assert got["msg_id"] == msg.get_msgId()
        assert got["crc_extra"] == msg.crc_extra
        assert (got["sysid"], got["compid"], got["seq"]) == (1, 190, msg.get_seq())
        for name, value in got["fields"].items():
            want = getattr(msg, name)
            if isinstance(want, (bytes, str)):
                continue
            assert same_value(value, want), f"{msg.get_type()}.{name}: rust {value} sent {want}"
    assert decoded[3]["fields"]["data"][:100] == data[:100]
    assert decoded[1]["fields"]["signal_quality"] == 64
    assert decoded[1]["fields"]["orientation"] == 6


def test_ids_and_wire_sizes_match_the_rust_side(propsonar_mavlink):
    m = propsonar_mavlink
    assert m.MAVLINK_MSG_ID_PROPSONAR_STATUS == 53100
    assert m.MAVLINK_MSG_ID_PROPSONAR_DELAY_SERIES == 53101
    # full payload sizes: STATUS 52 bytes, DELAY_SERIES 26 fixed + data[128] (last on the wire,
    # so MAVLink 2 truncates unused elements), DISTANCE_SENSOR 39 with its extensions
    series = m.MAVLink_propsonar_delay_series_message
    assert series.unpacker.size == 26 + 128
    assert series.ordered_fieldnames[-1] == "data" and series.lengths[-1] == 128
    assert m.MAVLink_propsonar_status_message.unpacker.size == 52
    assert m.MAVLink_distance_sensor_message.unpacker.size == 39
