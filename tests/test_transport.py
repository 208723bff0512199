"""The project's MAVLink transport: per-datagram parsing, signing checked before any state
changes, device strings, and the rule that only pymavlink's public API is used."""

import re
import select
from pathlib import Path

import pytest

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import transport as tp

ROOT = Path(__file__).resolve().parent.parent
KEY = tp.signing_key("correct horse")


class FakeTransport(tp.Transport):
    """A transport without a socket: datagrams in, bytes out."""

    def __init__(self, stream=False):
        self.stream = stream
        self.inbox: list[tp.Datagram] = []
        self.sent: list[bytes] = []

    def fds(self):
        return []

    def recv(self):
        out, self.inbox = self.inbox, []
        return out

    def send(self, data):
        self.sent.append(data)
        return True


def frame(msg, src=1, comp=1, signing=None) -> bytes:
    link = tp.MavlinkLink(FakeTransport(), src, comp, signing)
    return link.pack(msg)


def hb():
    return d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3)


def test_each_datagram_is_parsed_on_its_own():
    link = tp.MavlinkLink(FakeTransport(), 1, 191)
    good = frame(hb())
    # a frame cut short at the end of a datagram cannot swallow the next datagram's frame
    out = link.parse(good + good[:7]) + link.parse(good)
    assert [m.get_type() for m in out] == ["HEARTBEAT", "BAD_DATA", "HEARTBEAT"]
    assert "truncated" in out[1].reason


def test_a_byte_stream_joins_chunks():
    link = tp.MavlinkLink(FakeTransport(stream=True), 1, 191)
    good = frame(hb())
    assert link.parse(good[:5], datagram=False) == []
    assert [m.get_type() for m in link.parse(good[5:], datagram=False)] == ["HEARTBEAT"]


def test_each_source_system_has_its_own_sequence():
    link = tp.MavlinkLink(FakeTransport(), 1, 191)
    a, b, c = link.pack(hb()), link.pack(hb(), source_system=255), link.pack(hb())
    assert (a[4], a[5]) == (0, 1) and (b[4], b[5]) == (0, 255) and (c[4], c[5]) == (1, 1)
    with pytest.raises(ValueError):
        link.pack(hb(), source_system=300)


def test_signed_frames_pass_and_unsigned_or_forged_ones_do_not():
    rx = tp.MavlinkLink(FakeTransport(), 1, 191, tp.Signing(KEY))
    genuine = frame(hb(), signing=tp.Signing(KEY))
    assert rx.parse(genuine)[0].get_type() == "HEARTBEAT"
    unsigned = rx.parse(frame(hb()))[0]
    forged = rx.parse(frame(hb(), signing=tp.Signing(tp.signing_key("wrong"))))[0]
    assert unsigned.get_type() == forged.get_type() == "BAD_DATA"
    assert "signature" in unsigned.reason and "signature" in forged.reason
    assert rx.parse(genuine)[0].get_type() == "BAD_DATA"                 # a replay


def test_a_forged_frame_with_a_future_timestamp_does_not_lock_out_the_genuine_stream():
    """pymavlink's check_signature stores the forged frame's timestamp before it compares the
    signature; here nothing changes until the signature is verified."""
    rx = tp.MavlinkLink(FakeTransport(), 1, 191, tp.Signing(KEY))
    tx = tp.MavlinkLink(FakeTransport(), 1, 1, tp.Signing(KEY))
    assert rx.parse(tx.pack(hb()))[0].get_type() == "HEARTBEAT"
    liar = tp.Signing(tp.signing_key("wrong"))
    liar.timestamp += 10 ** 9                                           # ~3 hours ahead
    assert rx.parse(frame(hb(), signing=liar))[0].get_type() == "BAD_DATA"
    assert rx.parse(tx.pack(hb()))[0].get_type() == "HEARTBEAT"          # still accepted


def test_pymavlinks_own_check_has_the_lockout():
    """The upstream behaviour the transport works around, so the note in the report stays true."""
    rx = d.MAVLink(None)
    rx.signing.secret_key = KEY
    tx = d.MAVLink(None, 1, 1)
    tx.signing.secret_key, tx.signing.sign_outgoing = KEY, True
    tx.signing.timestamp = tp.signing_timestamp()
    rx.signing.timestamp = tx.signing.timestamp
    assert rx.parse_buffer(hb().pack(tx))[0].get_type() == "HEARTBEAT"
    liar = d.MAVLink(None, 1, 1)
    liar.signing.secret_key, liar.signing.sign_outgoing = tp.signing_key("wrong"), True
    liar.signing.timestamp = tx.signing.timestamp + 10 ** 9
    rx.robust_parsing = True
    assert rx.parse_buffer(hb().pack(liar))[0].get_type() == "BAD_DATA"
    assert rx.parse_buffer(hb().pack(tx))[0].get_type() == "BAD_DATA"   # genuine, yet refused


def test_allow_unsigned_accepts_unsigned_but_never_a_bad_signature():
    rx = tp.MavlinkLink(FakeTransport(), 1, 191, tp.Signing(KEY, allow_unsigned=True))
    assert rx.parse(frame(hb()))[0].get_type() == "HEARTBEAT"
    assert rx.parse(frame(hb(), signing=tp.Signing(tp.signing_key("x"))))[0].get_type() == "BAD_DATA"


def test_signing_keys(tmp_path, monkeypatch):
    assert tp.signing_key("ab" * 32) == bytes([0xAB] * 32)
    assert len(tp.signing_key("a passphrase")) == 32
    empty = tmp_path / "empty.key"
    empty.write_text("  \n")
    with pytest.raises(tp.SigningKeyError, match="empty"):
        tp.load_signing_key(str(empty))
    with pytest.raises(tp.SigningKeyError, match="cannot read"):
        tp.load_signing_key(str(tmp_path / "missing.key"))
    monkeypatch.setenv("K", " ")
    assert tp.load_signing_key(None, "K") is None
    monkeypatch.setenv("K", "secret")
    assert tp.load_signing_key(None, "K") == tp.signing_key("secret")


def test_device_strings():
    for bad in ("udpin:nohost", "bogus:1.2.3.4:5", "nonsense", "/dev/tty:fast"):
        with pytest.raises(tp.LinkError):
            tp.open_transport(bad)
    t = tp.open_transport("udp:127.0.0.1:9", udp="udpout")
    assert isinstance(t, tp.UdpOut)
    t.close()


def test_udp_loopback_with_kernel_arrival_times():
    rx = tp.open_link(f"udpin:127.0.0.1:{tp.free_udp_port()}", 1, 191, follow_sender=False)
    port = rx.transport.sock.getsockname()[1]
    tx = tp.open_link(f"udpout:127.0.0.1:{port}", 1, 1)
    try:
        tx.send(hb())
        got = []
        for _ in range(50):                                    # bounded polling
            select.select(rx.fds(), [], [], 0.1)
            got += rx.receive()
            if got:
                break
        assert got and got[0].msg.get_type() == "HEARTBEAT" and got[0].addr is not None
        assert got[0].rx_time > 0
        assert rx.send(hb()) and rx.counters["send_failed"] == 1    # no peer yet: nothing sent
        rx.transport.peer = got[0].addr
        rx.send(hb())
        assert rx.counters["send_failed"] == 1
    finally:
        rx.close()
        tx.close()


PRIVATE = [r"conn\.clients\s*=", r"conn\.fd\s*=", r"port\.recvfrom", r"\.buf\s*=", r"\.buf_index\s*=",
           r"\.expected_length\s*=", r"have_prefix_error", r"mavutil\.mavlink\s*=", r"\.check_signature\("]


def test_no_pymavlink_internals_outside_the_generated_dialect():
    offenders = []
    for folder in ("usv_companion", "sitl"):
        for f in (ROOT / folder).rglob("*.py"):
            if f.name == "usv.py":
                continue
            text = f.read_text()
            offenders += [f"{f.relative_to(ROOT)}: {p}" for p in PRIVATE if re.search(p, text)]
    assert offenders == []
