"""The dashboard's layout, built in code: the 3D view and the event log on the left, tabs of
plots on the right (position, attitude, rates, motors, flight), on the ``vehicle_time``
timeline; a fixed-wing vehicle gets the flight tab in front; ``controller`` adds a tab of the
cascade's internals (``ControllerLog``)."""

from __future__ import annotations

import rerun.blueprint as rrb

from mavlink_bridge.dashboard.paths import (
    ALPHA,
    ANGLES,
    AXES,
    CONTROLLER,
    EVENTS,
    FLIGHT,
    LIMIT_MAX,
    LIMIT_MIN,
    RATES,
    SATURATED,
    TIMELINE,
    TRAJECTORY,
    WORLD,
    attitude_path,
)


def _series_view(origin: str, name: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(origin=origin, name=name)


def blueprint(fixed_wing: bool = False, controller: bool = False) -> rrb.Blueprint:
    """The dashboard layout: 3D view + event log | tabs of plots, on ``vehicle_time``; with
    ``controller`` a tab of the cascade's internals (``ControllerLog``)."""
    trail = rrb.VisibleTimeRanges(
        rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
    )
    view_3d = rrb.Spatial3DView(
        origin=WORLD,
        name="3D (NED, up is up)",
        overrides={TRAJECTORY: trail},
    )
    tabs = [
        rrb.Vertical(
            *(_series_view(f"plots/position/{a}", f"{a} (m)") for a in AXES), name="position"
        ),
        rrb.Vertical(
            *(_series_view(f"plots/attitude/{a}", a.replace("_deg", " (deg)")) for a in ANGLES),
            name="attitude",
        ),
        rrb.Vertical(
            *(_series_view(f"plots/rates/{r}", r.replace("_deg_s", " (deg/s)")) for r in RATES),
            name="rates",
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(
                origin="plots/motors",
                contents=["$origin/m*", f"/{LIMIT_MIN}", f"/{LIMIT_MAX}"],
                name="motors (V^2)",
            ),
            rrb.TimeSeriesView(origin=SATURATED, name="saturated (1 = a motor at a limit)"),
            row_shares=[3, 1],
            name="motors",
        ),
        rrb.Grid(
            _series_view(f"{FLIGHT}/airspeed", "airspeed (m/s)"),
            _series_view(f"{FLIGHT}/altitude_amsl", "altitude AMSL (m)"),
            _series_view(ALPHA, "alpha (deg)"),
            _series_view(attitude_path("roll_deg"), "bank (deg)"),
            _series_view(f"{FLIGHT}/throttle_pct", "throttle (%)"),
            _series_view(f"{FLIGHT}/climb", "climb (m/s)"),
            grid_columns=2,
            name="flight",
        ),
    ]
    if controller:
        c = CONTROLLER
        tabs.append(
            rrb.Grid(
                *(
                    _series_view(f"{c}/velocity/{a}", f"v {a}: desired next / achieved")
                    for a in AXES
                ),
                *(
                    _series_view(f"{c}/rates/{r}", f"{r[0]}: desired next / achieved")
                    for r in RATES
                ),
                _series_view(f"{c}/lambda0", "lambda0 (rad/s)"),
                _series_view(f"{c}/lambda1", "lambda1 (rad/s per N m)"),
                _series_view(f"{c}/wrench", "wrench asked"),
                _series_view(f"{c}/allocation/requested", "motors requested (V^2)"),
                _series_view(f"{c}/allocation/applied", "motors applied (V^2)"),
                _series_view(f"{c}/allocation/saturated", "saturated"),
                grid_columns=3,
                name="controller",
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view_3d, rrb.TextLogView(origin=EVENTS, name="events"), row_shares=[3, 1]),
            rrb.Tabs(*tabs, active_tab=4 if fixed_wing else 0),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE),
    )
