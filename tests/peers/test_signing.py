"""MAVLink 2 signing, propsonar-dialect against pymavlink both ways: frames pymavlink signed (its
setup_signing) verify in Rust, frames Rust signed verify in pymavlink, and both refuse the same
forgeries and replays.

The Rust side is mav-dialect/examples/frames.rs `sign` / `verify` (PROPSONAR_DIALECT_FRAMES).
"""

import json
import random
import subprocess

import pytest
from pymavlink import mavutil

from conftest import env_path, run

SEED = 20260112
LINK_ID = 7
# 2026-01-01 00:00 UTC in signing units (10 us since 2015-01-01): fixed, so runs are repeatable.
CLOCK = (11 * 365 + 3) * 86_400 * 100_000
ONE_MINUTE = 60 * 100_000


@pytest.fixture(scope="module")
def frames_bin():
    return env_path("PROPSONAR_DIALECT_FRAMES")


@pytest.fixture(scope="module")
def key() -> bytes:
    rng = random.Random(SEED)
    return bytes(rng.getrandbits(8) for _ in range(32))


class _Conn:
    """The part of a mavutil connection setup_signing touches (no socket needed)."""

    def __init__(self, mav):
        self.mav = mav


def pymav(module, key: bytes | None, *, sign: bool, timestamp: int = CLOCK, link_id: int = LINK_ID):
    """A pymavlink MAVLink object with signing set up exactly as mavutil's setup_signing does."""
    mav = module.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.robust_parsing = True
    if key is not None:
        mavutil.mavfile.setup_signing(
            _Conn(mav), key, sign_outgoing=sign, initial_timestamp=timestamp, link_id=link_id
        )
    return mav


def sample_messages(module, count: int):
    """A mix of messages with payloads of different lengths (trailing zeros trimmed)."""
    rng = random.Random(SEED)
    msgs = []
    for i in range(count):
        kind = i % 3
        if kind == 0:
            msgs.append(module.MAVLink_heartbeat_message(6, 8, 0, rng.getrandbits(16), 4, 3))
        elif kind == 1:
            msgs.append(
                module.MAVLink_command_long_message(
                    1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, rng.random()
                )
            )
        else:
            msgs.append(
                module.MAVLink_distance_sensor_message(
                    rng.getrandbits(31), 10, 500, rng.randrange(10, 500), 1, 0, 0, 255,
                    0.0, 0.0, [0.0, 0.0, 0.0, 0.0], 80,
                )
            )
    return msgs


def pack_all(mav, msgs) -> bytes:
    return b"".join(bytes(m.pack(mav)) for m in msgs)


def verify_in_rust(frames_bin, key: bytes, data: bytes, clock: int = CLOCK):
    out = run([frames_bin, "verify", key.hex(), str(clock)], input_bytes=data)
    return [json.loads(line) for line in out.decode().splitlines()]


def parse_in_pymavlink(mav, data: bytes):
    """(messages accepted, reasons of the rejected) as pymavlink's robust parser reports them."""
    good, bad = [], []
    for byte in data:
        msg = mav.parse_char(bytes([byte]))
        if msg is None:
            continue
        if msg.get_type() == "BAD_DATA":
            bad.append(msg.reason)
        else:
            good.append(msg)
    return good, bad


def test_rust_verifies_frames_pymavlink_signed(propsonar_mavlink, frames_bin, key):
    mav = pymav(propsonar_mavlink, key, sign=True)
    msgs = sample_messages(propsonar_mavlink, 30)
    results = verify_in_rust(frames_bin, key, pack_all(mav, msgs))
    assert [r["ok"] for r in results] == [True] * 30, results
    assert [r["timestamp"] for r in results] == [CLOCK + i for i in range(30)]
    assert {(r["sysid"], r["compid"], r["link_id"]) for r in results} == {(255, 190, LINK_ID)}


def test_pymavlink_verifies_frames_rust_signed(propsonar_mavlink, frames_bin, key):
    plain = pymav(propsonar_mavlink, None, sign=False)
    msgs = sample_messages(propsonar_mavlink, 30)
    unsigned = pack_all(plain, msgs)
    signed = run([frames_bin, "sign", key.hex(), str(LINK_ID), str(CLOCK)], input_bytes=unsigned)
    assert len(signed) == len(unsigned) + 13 * 30
    receiver = pymav(propsonar_mavlink, key, sign=False, timestamp=CLOCK)
    good, bad = parse_in_pymavlink(receiver, signed)
    assert not bad, bad[:3]
    assert [m.get_type() for m in good] == [m.get_type() for m in msgs]
    assert receiver.signing.goodsig_count == 30 and receiver.signing.badsig_count == 0
    # Byte for byte what pymavlink itself writes with the same key, link id and timestamps.
    assert signed == pack_all(pymav(propsonar_mavlink, key, sign=True), msgs)


def test_both_refuse_a_forged_signature(propsonar_mavlink, frames_bin, key):
    mav = pymav(propsonar_mavlink, key, sign=True)
    frame = bytearray(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav))
    frame[-1] ^= 0x5A
    results = verify_in_rust(frames_bin, key, bytes(frame))
    assert results == [{"ok": False, "seq": frame[4], "error": "signature does not match the key"}]
    _, bad = parse_in_pymavlink(pymav(propsonar_mavlink, key, sign=False), bytes(frame))
    assert bad and "signature" in bad[0].lower()
    # The right frame signed with another key is refused too.
    other = bytes(32)
    assert not verify_in_rust(frames_bin, other, bytes(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav)))[0]["ok"]


def test_both_refuse_replays_and_stale_streams(propsonar_mavlink, frames_bin, key):
    mav = pymav(propsonar_mavlink, key, sign=True)
    first = bytes(mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav))
    second = bytes(mav.heartbeat_encode(6, 8, 0, 1, 4).pack(mav))
    results = verify_in_rust(frames_bin, key, first + second + first)
    assert [r["ok"] for r in results] == [True, True, False]
    assert "replayed" in results[2]["error"]
    receiver = pymav(propsonar_mavlink, key, sign=False)
    good, bad = parse_in_pymavlink(receiver, first + second + first)
    assert (len(good), len(bad)) == (2, 1)
    # A new stream more than a minute behind the local clock: stale for both.
    old = pymav(propsonar_mavlink, key, sign=True, timestamp=CLOCK - ONE_MINUTE - 1, link_id=3)
    stale = bytes(old.heartbeat_encode(6, 8, 0, 0, 4).pack(old))
    assert not verify_in_rust(frames_bin, key, stale, clock=CLOCK)[0]["ok"]
    _, bad = parse_in_pymavlink(pymav(propsonar_mavlink, key, sign=False), stale)
    assert bad


@pytest.mark.parametrize(
    "args",
    [["sign", "00" * 31, "1", "0"], ["sign", "zz" * 32, "1", "0"], ["sign", "00" * 32, "256", "0"],
     ["verify", "00" * 32, "-1"], ["sign"]],
)
def test_bad_arguments_exit_2_with_one_line(frames_bin, args):
    proc = subprocess.run([str(frames_bin), *args], input=b"", capture_output=True, timeout=30)
    assert proc.returncode == 2
    assert len(proc.stderr.decode().strip().splitlines()) == 1
