"""GCS link loss failsafe: only after a GCS heartbeat, once per loss, cleared on regain."""

import pytest

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs.failsafe import FailsafeAction, GcsFailsafe, GcsLinkLost, GcsLinkRegained
from uautopilot.errors import InvalidInputError

PEER = ("127.0.0.1", 14550)


def heartbeat(mav_type=mavlink.MAV_TYPE_GCS, src=(255, 190)):
    msg = mavlink.MAVLink_heartbeat_message(mav_type, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    mav = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    return decode_frame(msg.pack(mav))


def ticks(fs, start, stop, step=0.1):
    out = []
    for k in range(round((stop - start) / step) + 1):
        out += fs.tick(None, start + k * step)
    return out


def test_no_failsafe_before_a_gcs_heartbeat():
    fs = GcsFailsafe(timeout_s=3.0)
    assert ticks(fs, 0.0, 100.0, 1.0) == []
    fs.handle(heartbeat(mavlink.MAV_TYPE_QUADROTOR), PEER, 0.0)  # another vehicle, not a GCS
    fs.handle(heartbeat(src=(1, 1)), PEER, 0.0)  # our own system id is no ground station
    assert ticks(fs, 0.0, 100.0, 1.0) == [] and fs.take_events() == []
    assert not fs.gcs_seen


def test_triggers_once_after_the_timeout():
    fs = GcsFailsafe(timeout_s=3.0, action="land")
    for t in (0.0, 1.0, 2.0):
        assert fs.handle(heartbeat(), PEER, t) == []
    assert fs.gcs_seen
    assert ticks(fs, 2.0, 4.9) == [] and fs.take_events() == []
    out = fs.tick(None, 5.0)
    (text,) = out
    assert text.get_type() == "STATUSTEXT" and text.severity == mavlink.MAV_SEVERITY_CRITICAL
    assert "GCS link lost" in text.text and "land" in text.text
    (event,) = fs.take_events()
    assert event == GcsLinkLost(action=FailsafeAction.LAND, silent_s=3.0)
    assert fs.link_lost
    assert ticks(fs, 5.1, 60.0) == [] and fs.take_events() == []  # once per loss


def test_regained_link_clears_and_a_new_loss_triggers_again():
    fs = GcsFailsafe(timeout_s=2.0)
    fs.handle(heartbeat(), PEER, 0.0)
    fs.tick(None, 2.5)
    assert [type(e) for e in fs.take_events()] == [GcsLinkLost]
    out = fs.handle(heartbeat(), PEER, 7.0)
    assert "regained" in out[0].text
    assert fs.take_events() == [GcsLinkRegained(silent_s=7.0)]
    assert not fs.link_lost
    fs.handle(heartbeat(), PEER, 8.0)  # a regular beat: no event
    assert fs.take_events() == []
    fs.tick(None, 9.9)
    assert fs.take_events() == []
    fs.tick(None, 10.0)
    (event,) = fs.take_events()
    assert event.action is FailsafeAction.RETURN  # the default action


def test_configuration():
    fs = GcsFailsafe()
    assert fs.timeout_s == 10.0 and fs.action is FailsafeAction.RETURN
    fs.timeout_s = 4
    fs.action = "HOLD"
    assert fs.timeout_s == 4.0 and fs.action is FailsafeAction.HOLD
    with pytest.raises(InvalidInputError, match="timeout"):
        fs.timeout_s = -1.0
    with pytest.raises(InvalidInputError, match="hold, land, return"):
        fs.action = "terminate"
    assert FailsafeAction.parse("none") is FailsafeAction.NONE


def test_a_changed_timeout_applies_to_the_running_silence():
    fs = GcsFailsafe(timeout_s=10.0)
    fs.handle(heartbeat(), PEER, 0.0)
    fs.tick(None, 4.0)
    fs.timeout_s = 3.0
    fs.tick(None, 4.1)
    assert [type(e) for e in fs.take_events()] == [GcsLinkLost]
