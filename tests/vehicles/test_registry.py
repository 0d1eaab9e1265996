"""The vehicle registry is the one table every layer keys on: each vehicle has a flight stack,
a HIL codec and a simulated plant, and the command line offers exactly these vehicles."""

from __future__ import annotations

import numpy as np
import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.hil.vehicles import CODECS
from sim import server as sim_server
from tests.support.common import HOME
from uautopilot.cli import main as cli_main
from uautopilot.cli import run as cli_run
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles import registry
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR


def test_every_vehicle_has_a_codec_a_plant_and_the_commands_offer_exactly_the_registry():
    assert set(CODECS) == set(registry.VEHICLES)
    assert set(sim_server.PLANTS) == set(registry.VEHICLES)
    for parser in (cli_run.build_parser(), sim_server.build_parser()):
        action = next(a for a in parser._actions if "--vehicle" in a.option_strings)
        assert tuple(action.choices) == registry.NAMES and action.default == registry.DEFAULT


def test_mav_types_are_mavlinks():
    assert registry.QUADROTOR.mav_type == mavlink.MAV_TYPE_QUADROTOR
    assert registry.F16.mav_type == mavlink.MAV_TYPE_FIXED_WING


def test_command_ranges_come_from_the_vehicles_parameters():
    assert registry.QUADROTOR.command_max == (THESIS_QUADROTOR.u_max_v2,) * 4
    assert registry.QUADROTOR.command_min == (THESIS_QUADROTOR.u_min_v2,) * 4
    np.testing.assert_array_equal(registry.F16.command_max, S.COMMAND_MAX)


def test_an_unknown_vehicle_is_refused_naming_the_known_ones():
    with pytest.raises(InvalidInputError, match=r"'plane'.*quadrotor, f16"):
        registry.vehicle("plane")


def test_the_quadrotor_stack_is_made_from_its_row():
    stack = registry.QUADROTOR.make_stack(HOME, 1.0 / registry.QUADROTOR.control_hz)
    assert stack.n_command == len(registry.QUADROTOR.command_names)
    assert stack.params is THESIS_QUADROTOR


def test_the_f16_needs_its_design_model():
    assert registry.F16.needs_design_model
    with pytest.raises(InvalidInputError, match="linearise="):
        registry.F16.make_stack(HOME, 0.01)


def test_fly_offers_the_registry_vehicles():
    parser = cli_main.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for command in ("fly", "sitl"):
        action = next(a for a in sub.choices[command]._actions if "--vehicle" in a.option_strings)
        assert tuple(action.choices) == registry.NAMES
