"""MAVLink 2 signing end to end through the real `propsonar run` binary on UDP loopback, against
pymavlink's signing (its setup_signing):

- a ground-station link with `signing = { key_file, mode = "require" }` forwards well-signed
  commands to the autopilot and drops unsigned, badly signed (flipped byte, other key) and
  replayed ones, each counted on the link's status line;
- on a `sign-outgoing` link the companion's own frames (its heartbeat) arrive signed with the
  link's id and verify in pymavlink; frames it forwards from others are passed on unsigned.

Every port is a free port on 127.0.0.1, every wait is bounded.
"""

import os

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: MAVLink 2 everywhere

import random  # noqa: E402

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from test_router import (  # noqa: E402
    AUTOPILOT,
    COMPANION,
    QGC,
    USER_COMMAND,
    Peer,
    free_port,
    heartbeat,
    poll_all,
    start_router,  # noqa: F401 (the fixture)
    tag_of,
    wait_until,
)

SEED = 20261218
# Link ids the router writes into its signatures on each signing link.
GCS_LINK_ID, OUTGOING_LINK_ID = 1, 2
LISTENER = (255, 191)


def accept_unsigned(_mav, _msg_id) -> bool:
    """pymavlink's allow_unsigned_callback letting every unsigned frame in."""
    return True


class _Conn:
    """The part of a mavutil connection setup_signing touches (no socket needed)."""

    def __init__(self, mav):
        self.mav = mav


def signer(key: bytes, link_id: int) -> mavlink.MAVLink:
    """A pymavlink encoder for QGC's ids signing with `key` (timestamps from the wall clock, as a
    ground station's)."""
    mav = mavlink.MAVLink(None, srcSystem=QGC[0], srcComponent=QGC[1])
    mavutil.mavfile.setup_signing(_Conn(mav), key, sign_outgoing=True, link_id=link_id)
    return mav


def command_frame(mav: mavlink.MAVLink, tag: int) -> bytes:
    msg = mav.command_long_encode(*AUTOPILOT, USER_COMMAND, 0, tag, 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def write_config(tmp_path, key: bytes, ports) -> str:
    key_file = tmp_path / "link.key"
    key_file.write_bytes(key)
    config = tmp_path / "signed.toml"
    config.write_text(
        f"""
[[link]]
name = "autopilot"
spec = "udp-server:127.0.0.1:{ports['autopilot']}"

[[link]]
name = "gcs"
spec = "udp-server:127.0.0.1:{ports['gcs']}"
ground_station = true
signing = {{ key_file = "{key_file}", mode = "require", link_id = {GCS_LINK_ID} }}

[[link]]
name = "outgoing"
spec = "udp-server:127.0.0.1:{ports['outgoing']}"
signing = {{ key_file = "{key_file}", mode = "sign-outgoing", link_id = {OUTGOING_LINK_ID} }}
"""
    )
    return str(config)


def test_signed_links_through_propsonar_run(start_router, tmp_path):
    rng = random.Random(SEED)
    key = bytes(rng.getrandbits(8) for _ in range(32))
    ports = {name: free_port() for name in ("autopilot", "gcs", "outgoing")}
    router = start_router("--config", write_config(tmp_path, key, ports))
    autopilot = Peer("autopilot", f"udpout:127.0.0.1:{ports['autopilot']}", AUTOPILOT)
    gcs = Peer("gcs", f"udpout:127.0.0.1:{ports['gcs']}", QGC)
    listener = Peer("outgoing", f"udpout:127.0.0.1:{ports['outgoing']}", LISTENER)
    # Both verify signatures; forwarded frames are unsigned (a router never re-signs), so they
    # let those in (their counters still tell a good signature from a bad one).
    gcs.conn.setup_signing(key, sign_outgoing=True, link_id=5, allow_unsigned_callback=accept_unsigned)
    listener.conn.setup_signing(key, sign_outgoing=False, allow_unsigned_callback=accept_unsigned)
    peers = [autopilot, gcs, listener]
    try:
        def hello():
            heartbeat(autopilot, mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
            heartbeat(gcs, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)
            # Unsigned: a sign-outgoing link lets unsigned frames in.
            heartbeat(listener, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)

        wait_until(
            peers,
            lambda: gcs.heard(AUTOPILOT) and autopilot.heard(QGC) and listener.heard(COMPANION)
            and listener.heard(AUTOPILOT),
            "the signed ground station and the autopilot to hear each other",
            tick=hello,
        )

        good = signer(key, GCS_LINK_ID)
        plain = mavlink.MAVLink(None, srcSystem=QGC[0], srcComponent=QGC[1])
        # Its own stream (link id): on the good stream its older timestamps would count as replays.
        forger = signer(bytes(32), 9)
        sent_good, replays = [], []
        for tag in range(1, 31):
            kind = tag % 5
            if kind == 0:
                frame = command_frame(plain, tag)  # unsigned
            elif kind == 1:
                frame = bytearray(command_frame(good, tag))
                frame[-1] ^= 0x5A  # flipped signature byte
                frame = bytes(frame)
            elif kind == 2:
                frame = command_frame(forger, tag)  # another key
            else:
                frame = command_frame(good, tag)
                sent_good.append(tag)
                if kind == 3:
                    replays.append(frame)
            gcs.conn.write(frame)
        for frame in replays:
            gcs.conn.write(frame)
        expected = 6, 12, len(replays)  # unsigned, bad signature, replayed
        router.wait_for_log("unsigned/badsig/replay {}/{}/{}".format(*expected))
        poll_all(peers, 0.3)

        tags = [tag_of(m) for m in autopilot.received if tag_of(m)]
        assert tags == [("COMMAND_LONG", t) for t in sent_good], tags

        # The companion's heartbeat on the sign-outgoing link: signed, with the link's id,
        # verified by pymavlink; the autopilot's forwarded heartbeat: unsigned, as it was sent.
        own = [m for m in listener.received if (m.get_srcSystem(), m.get_srcComponent()) == COMPANION]
        forwarded = [m for m in listener.received if (m.get_srcSystem(), m.get_srcComponent()) == AUTOPILOT]
        assert own and all(m.get_signed() and m.get_link_id() == OUTGOING_LINK_ID for m in own)
        assert forwarded and not any(m.get_signed() for m in forwarded)
        signing = listener.conn.mav.signing
        assert signing.goodsig_count >= len(own) and signing.badsig_count == 0
        # And on the required link the companion's frames are signed too (with that link's id).
        own_at_gcs = [m for m in gcs.received if (m.get_srcSystem(), m.get_srcComponent()) == COMPANION]
        assert own_at_gcs and all(m.get_signed() and m.get_link_id() == GCS_LINK_ID for m in own_at_gcs)
        assert gcs.conn.mav.signing.badsig_count == 0
    finally:
        for peer in peers:
            peer.close()
