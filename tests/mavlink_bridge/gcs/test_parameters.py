"""Parameter table and protocol: real MAVLink frames in and out (packed and parsed), no sockets."""

import dataclasses
import math
import struct

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.parameters import (
    DataLinkLossAction,
    ParameterTable,
    ParamSpec,
    ParamType,
    consistent,
    decode_param_value,
    default_specs,
    encode_param_value,
    float32,
)
from mavlink_bridge.gcs.routing import Directed
from tests.support.wire import GCS, MAVSDK, VEHICLE, wire
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.cascade import CascadeGains
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams
from uautopilot.vehicles.quadrotor.stack import to_cascade_gains, to_navigator_params

REAL32, INT32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32


def send(table, msg, src=GCS):
    return [wire(m, VEHICLE) for m in table.handle(wire(msg, src), ("127.0.0.1", 14550), 0.0)]


def of_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def text_of(msgs):
    out = []
    for m in of_type(msgs, "STATUSTEXT"):
        if m.id != 0 and m.chunk_seq > 0:
            out[-1] += m.text
        else:
            out.append(m.text)
    return " | ".join(out)


def param_set(name, raw, kind, target=VEHICLE):
    return mavlink.MAVLink_param_set_message(*target, name.encode(), raw, kind)


def read_by_name(name):
    return mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1)


def streamed(table, to=GCS, budget=None):
    """One tick's PARAM_VALUEs, checked to be directed to ``to`` only, as the wire has them."""
    items = table.tick(0.0, 0.0, budget=budget)
    assert all(isinstance(item, Directed) and item.to == to for item in items)
    return [wire(item.msg, VEHICLE) for item in items]


def test_request_list_streams_every_parameter_with_count_and_index():
    table = ParameterTable(values_per_tick=7)
    assert send(table, mavlink.MAVLink_param_request_list_message(1, 1)) == []
    got, ticks = [], 0
    while table.streaming:
        batch = streamed(table)
        assert len(batch) <= 7
        got += batch
        ticks += 1
    n = len(table.specs)
    assert ticks == math.ceil(n / 7)
    assert [m.param_index for m in got] == list(range(n))
    assert {m.param_count for m in got} == {n}
    assert [m.param_id for m in got] == [s.name for s in table.specs]
    for m, spec in zip(got, table.specs, strict=True):
        assert m.param_type == spec.type
        assert decode_param_value(m.param_value, m.param_type) == pytest.approx(
            spec.default, rel=1e-7
        )
    assert table.tick(0.0, 0.0) == []


def test_second_list_request_during_a_stream_sends_each_parameter_once_more():
    table = ParameterTable(values_per_tick=5)
    send(table, mavlink.MAVLink_param_request_list_message(1, 1))
    first = streamed(table, budget=5)
    send(table, mavlink.MAVLink_param_request_list_message(1, 1))
    rest = []
    while table.streaming:
        rest += streamed(table)
    indices = [m.param_index for m in first + rest]
    n = len(table.specs)
    assert sorted(indices) == sorted(list(range(n)) + list(range(5)))


def test_each_list_goes_to_the_station_that_asked_for_it():
    # PX4 streams a parameter list on the asking link only: two stations asking get one
    # whole list each, and a station that did not ask gets none
    table = ParameterTable(values_per_tick=9)
    send(table, mavlink.MAVLink_param_request_list_message(1, 1), src=GCS)
    send(table, mavlink.MAVLink_param_request_list_message(1, 1), src=MAVSDK)
    got: dict[tuple[int, int], list[int]] = {}
    while table.streaming:
        for item in table.tick(0.0, 0.0):
            got.setdefault(item.to, []).append(wire(item.msg, VEHICLE).param_index)
    n = len(table.specs)
    assert set(got) == {GCS, MAVSDK}
    assert got[GCS] == list(range(n)) and got[MAVSDK] == list(range(n))


def test_read_by_name_and_by_index():
    table = ParameterTable()
    (by_name,) = send(table, read_by_name("MPC_XY_CRUISE"))
    index = table.index("MPC_XY_CRUISE")
    assert (by_name.param_id, by_name.param_index, by_name.param_type) == (
        "MPC_XY_CRUISE",
        index,
        REAL32,
    )
    assert by_name.param_value == NavigatorParams().cruise_speed_m_s
    (by_index,) = send(table, mavlink.MAVLink_param_request_read_message(1, 1, b"", index))
    assert by_index.param_id == "MPC_XY_CRUISE" and by_index.param_value == by_name.param_value
    # unknown: no reply (MAVLink's rule), unless PARAM_ERROR is switched on
    assert send(table, read_by_name("NO_SUCH_PARAM")) == []
    assert send(table, mavlink.MAVLink_param_request_read_message(1, 1, b"", 999)) == []
    loud = ParameterTable(send_param_error=True)
    (err,) = send(loud, read_by_name("NO_SUCH_PARAM"))
    assert err.get_type() == "PARAM_ERROR" and err.error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert (err.target_system, err.target_component, err.param_id) == (*GCS, "NO_SUCH_PARAM")


def test_set_float_round_trip():
    table = ParameterTable()
    version = table.version
    (echo,) = send(table, param_set("MIS_TAKEOFF_ALT", 7.3, REAL32))
    assert echo.param_id == "MIS_TAKEOFF_ALT" and echo.param_type == REAL32
    assert echo.param_value == float32(7.3)
    assert table.value("MIS_TAKEOFF_ALT") == float32(7.3)
    assert table.version == version + 1
    assert table.take_changes() == {"MIS_TAKEOFF_ALT"} and table.take_changes() == frozenset()
    (read,) = send(table, read_by_name("MIS_TAKEOFF_ALT"))
    assert read.param_value == float32(7.3)
    # the same value again: echoed, but nothing changed
    send(table, param_set("MIS_TAKEOFF_ALT", 7.3, REAL32))
    assert table.version == version + 1


def test_set_int_round_trip_is_bytewise():
    table = ParameterTable()
    raw = struct.unpack("<f", struct.pack("<i", 30))[0]  # PX4 / MAVSDK encoding of int 30
    assert raw == encode_param_value(30, INT32) and 0 < raw < 1e-40  # a denormal, not 30.0
    (echo,) = send(table, param_set("COM_DL_LOSS_T", raw, INT32))
    assert echo.param_type == INT32
    assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 30
    assert table.value("COM_DL_LOSS_T") == 30 and isinstance(table.value("COM_DL_LOSS_T"), int)
    (echo,) = send(table, param_set("NAV_DLL_ACT", encode_param_value(3, INT32), INT32))
    assert decode_param_value(echo.param_value, INT32) == DataLinkLossAction.LAND


def _refused(table, name, raw, kind, words):
    before = table.value(name)
    version = table.version
    out = send(table, param_set(name, raw, kind))
    (echo,) = of_type(out, "PARAM_VALUE")
    assert echo.param_id == name
    assert decode_param_value(echo.param_value, echo.param_type) == pytest.approx(before)
    assert table.value(name) == before and table.version == version
    assert words in text_of(out) and "unchanged" in text_of(out)
    return out


def test_out_of_range_nan_inf_and_wrong_type_are_refused_without_change():
    table = ParameterTable()
    _refused(table, "MPC_XY_CRUISE", 25.0, REAL32, "out of range [0.1, 20] m/s")
    _refused(table, "MPC_XY_CRUISE", -1.0, REAL32, "out of range")
    _refused(table, "MPC_XY_CRUISE", math.nan, REAL32, "not a finite number")
    _refused(table, "MPC_XY_CRUISE", math.inf, REAL32, "not a finite number")
    _refused(table, "MPC_XY_CRUISE", 3.0, INT32, "is REAL32")
    _refused(table, "NAV_DLL_ACT", encode_param_value(5, INT32), INT32, "out of range [0, 3]")
    _refused(table, "NAV_DLL_ACT", 2.0, REAL32, "is INT32")
    # in range alone, but inconsistent with the rest of the table
    _refused(table, "MPC_XY_CRUISE", 15.0, REAL32, "exceeds max_speed_xy_m_s")
    _refused(table, "MPC_LAND_ALT1", 2.0, REAL32, "below land_alt2_m")


def test_the_maximum_sent_as_float32_is_accepted():
    table = ParameterTable()
    # 0.1 has no float32: a client sending the minimum sends float32(0.1) > 0.1
    (echo,) = send(table, param_set("MPC_LAND_SPEED", 0.1, REAL32))
    assert table.value("MPC_LAND_SPEED") == float32(0.1) == echo.param_value


def test_unknown_name_is_refused_with_a_statustext():
    table = ParameterTable()
    version = table.version
    out = send(table, param_set("NO_SUCH_PARAM", 1.0, REAL32))
    assert of_type(out, "PARAM_VALUE") == [] and "no parameter 'NO_SUCH_PARAM'" in text_of(out)
    assert table.version == version


def test_weights_the_controller_cannot_be_designed_with_are_refused():
    table = ParameterTable()
    (echo,) = send(table, param_set("UAP_Q_XY_VEL", 0.0, REAL32))  # allowed: no velocity weight
    assert echo.param_value == 0.0 and table.value("UAP_Q_XY_VEL") == 0.0
    _refused(table, "UAP_Q_XY_INT", 0.0, REAL32, "out of range")
    # the range keeps the integral weight > 0 because the LQR design needs it (detectability)
    with pytest.raises(InvalidInputError, match="cannot be designed"):
        consistent(table.values.replaced("UAP_Q_XY_INT", 0.0))


def test_a_table_check_can_refuse_a_combination():
    def no_fast_low_flight(values):
        if values["MPC_XY_CRUISE"] > 5.0 and values["RTL_RETURN_ALT"] < 10.0:
            raise InvalidInputError("fast flight needs RTL_RETURN_ALT >= 10 m")

    table = ParameterTable(check=no_fast_low_flight)
    send(table, param_set("RTL_RETURN_ALT", 8.0, REAL32))
    out = _refused(table, "MPC_XY_CRUISE", 6.0, REAL32, "needs RTL_RETURN_ALT >= 10 m")
    assert "MPC_XY_CRUISE = 6 refused" in text_of(out)


def test_messages_for_another_vehicle_are_ignored():
    table = ParameterTable()
    assert send(table, param_set("MIS_TAKEOFF_ALT", 9.0, REAL32, target=(2, 1))) == []
    assert send(table, param_set("MIS_TAKEOFF_ALT", 9.0, REAL32, target=(1, 5))) == []
    assert send(table, mavlink.MAVLink_param_request_list_message(3, 0)) == []
    assert not table.streaming and table.value("MIS_TAKEOFF_ALT") == 2.5
    assert of_type(send(table, param_set("MIS_TAKEOFF_ALT", 9.0, REAL32, (0, 0))), "PARAM_VALUE")


def test_table_maps_back_onto_the_dataclasses():
    nav = NavigatorParams(cruise_speed_m_s=3.0, rtl_alt_m=40.0)
    gains = CascadeGains(dt=0.01, q_xy=(150.0, 90.0, 10.0), tilt_max_rad=math.radians(30.0))
    table = ParameterTable(default_specs(nav, gains))
    assert to_navigator_params(table.values, NavigatorParams()) == nav
    assert to_cascade_gains(table.values, CascadeGains(dt=0.01)) == gains
    send(table, param_set("MPC_XY_CRUISE", 4.5, REAL32))
    send(table, param_set("MPC_TILTMAX_AIR", 25.0, REAL32))
    send(table, param_set("UAP_Q_ATT", 30000.0, REAL32))
    send(table, param_set("MPC_YAWRAUTO_MAX", 90.0, REAL32))
    new_nav = to_navigator_params(table.values, nav)
    assert new_nav == dataclasses.replace(
        nav, cruise_speed_m_s=4.5, yaw_rate_max_rad_s=math.radians(90.0)
    )
    new_gains = to_cascade_gains(table.values, gains)
    assert new_gains.tilt_max_rad == math.radians(25.0)
    assert new_gains.q_att == (30000.0, gains.q_att[1]) and new_gains.dt == 0.01
    assert table.take_changes() == {
        "MPC_XY_CRUISE",
        "MPC_TILTMAX_AIR",
        "UAP_Q_ATT",
        "MPC_YAWRAUTO_MAX",
    }


def test_local_set_announces_and_validates():
    table = ParameterTable()
    (msg,) = table.set("RTL_RETURN_ALT", 20.0)
    assert msg.get_type() == "PARAM_VALUE" and table.value("RTL_RETURN_ALT") == 20.0
    with pytest.raises(InvalidInputError, match="out of range"):
        table.set("RTL_RETURN_ALT", 1000.0)
    with pytest.raises(InvalidInputError, match="integer parameter"):
        table.set("NAV_DLL_ACT", 1.5)
    with pytest.raises(InvalidInputError, match="no parameter"):
        table.set("NOPE", 1.0)


def test_specs_are_validated():
    assert all(len(s.name) <= 16 for s in default_specs())
    with pytest.raises(InvalidInputError, match="1-16 characters"):
        ParamSpec("THIS_NAME_IS_TOO_LONG", ParamType.REAL32, 1.0, 0.0, 2.0, "m", "")
    with pytest.raises(InvalidInputError, match="outside"):
        ParamSpec("X", ParamType.REAL32, 3.0, 0.0, 2.0, "m", "")
    with pytest.raises(InvalidInputError, match="not an integer"):
        ParamSpec("X", ParamType.INT32, 1.5, 0, 2, "", "")
    spec = ParamSpec("X", ParamType.REAL32, 1.0, 0.0, 2.0, "m", "")
    with pytest.raises(InvalidInputError, match="unique"):
        ParameterTable((spec, spec), check=lambda values: None)


@pytest.mark.parametrize("name", ["UAP_Q_ATT_RATE", "UAP_INT_LIM", "COM_OF_LOSS_T"])
def test_denormal_values_are_refused(name):
    table = ParameterTable()
    before = table.value(name)
    out = send(table, param_set(name, 1.4e-45, REAL32))
    assert "denormal" in text_of(out)
    assert table.value(name) == before
    table.set(name, 0.0)  # zero itself is a normal choice


def test_a_disturbance_cutoff_of_zero_turns_the_estimate_off():
    """UAP_DIST_FC follows PX4's filter convention: 0 disables (CascadeGains: None)."""
    table = ParameterTable()
    assert to_cascade_gains(table.values, CascadeGains()) == CascadeGains()
    send(table, param_set("UAP_DIST_FC", 0.0, REAL32))
    assert to_cascade_gains(table.values, CascadeGains()).disturbance_cutoff_hz is None
