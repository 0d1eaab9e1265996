"""Cross-track metrics on synthetic trajectories with known answers."""

import numpy as np

from uautopilot.mission.metrics import cross_track_errors, straight_legs, tilt_deg


def test_an_l_shaped_run_towards_one_item_is_two_legs():
    # climb 0 -> -10 m then fly north 20 m, all while cruising to item 3 (an RTL-like item)
    climb = np.column_stack([np.zeros(11), np.zeros(11), -np.arange(11.0)])
    north = np.column_stack([np.arange(1.0, 21.0), np.zeros(20), -10 * np.ones(20)])
    sp = np.vstack([climb, north])
    legs = straight_legs(np.ones(len(sp), bool), np.full(len(sp), 3), sp)
    assert legs == [(0, 10), (10, 30)]


def test_cross_track_is_the_distance_from_the_leg_line():
    sp = np.column_stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)])
    pos = sp + np.array([0.0, 0.3, -0.4])  # 0.5 m off the line everywhere
    err = cross_track_errors(pos, sp, [(0, 10)])
    np.testing.assert_allclose(err, 0.5, atol=1e-12)
    # samples beyond the leg's ends do not count
    pos[0, 0] = -1.0
    assert cross_track_errors(pos, sp, [(0, 10)]).size == 10


def test_tilt_of_level_and_tilted_attitudes():
    att = np.array([[0.0, 0.0, 1.0], [np.radians(30), 0.0, 0.0], [0.0, np.radians(-20), 2.0]])
    np.testing.assert_allclose(tilt_deg(att), [0.0, 30.0, 20.0], atol=1e-9)
