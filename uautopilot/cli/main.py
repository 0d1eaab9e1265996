"""The ``uautopilot`` command line: the one edge of this package that prints.

Subcommands import what they need lazily, so importing this module pulls in no simulator,
MAVLink or rerun code.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from uautopilot.cli.arguments import non_negative as _non_negative
from uautopilot.cli.arguments import positive as _positive
from uautopilot.cli.arguments import vector3 as _vector3
from uautopilot.vehicles import registry


def _cmd_thesis(args: argparse.Namespace) -> int:
    from uautopilot.thesis.table import collect_rows, format_table

    rows = collect_rows()
    print(format_table(rows))
    return 0 if all(r.ok for r in rows) else 1


def _print_summary(summary, as_json: bool) -> None:
    data = summary.as_dict()
    if as_json:
        print(json.dumps(data))
        return
    print(f"mission {'completed' if summary.completed else 'NOT completed'}: {summary.reason}")
    print(f"  items reached          {summary.items_reached} / {summary.items_total}")
    print(f"  flight time            {summary.flight_time_s:.2f} s")
    print(
        f"  cross-track RMS / max  {summary.cross_track_rms_m:.4f} / "
        f"{summary.cross_track_max_m:.4f} m (straight legs)"
    )
    print(
        f"  tracking RMS/p95/max   {summary.tracking_rms_m:.4f} / {summary.tracking_p95_m:.4f}"
        f" / {summary.tracking_max_m:.4f} m (3-D, against the timed reference)"
    )
    print(
        f"  along-track lag        {summary.along_track_lag_mean_m:.4f} mean / "
        f"{summary.along_track_lag_max_m:.4f} max m (positive: behind)"
    )
    print(f"  max tilt               {summary.max_tilt_deg:.1f} deg")
    print(
        f"  max jerk               {summary.max_jerk_m_s3:.0f} m/s^3 "
        f"(reference {summary.max_reference_jerk_m_s3:.0f})"
    )
    print(f"  motor saturation       {100 * summary.saturation_share:.2f} % of steps")
    print(
        f"  limits bound           tilt {_percent(summary.tilt_limit_share)}, acceleration "
        f"{_percent(summary.accel_limit_share)}, velocity "
        f"{_percent(summary.velocity_limit_share)} of steps"
    )
    settled = [t for t in summary.settle_times_s if t is not None]
    print(
        f"  settle (within {summary.settle_tolerance_m:g} m)  "
        f"{len(settled)} of {len(summary.settle_times_s)} arrivals, longest "
        f"{summary.settle_time_s:.2f} s"
    )
    print(f"  motor command range    {summary.u_min_v2:.1f} .. {summary.u_max_v2:.1f} V^2")
    _print_photos(summary.photos)
    _print_jumps(summary.jumps)
    if summary.fence_shapes or summary.rally_points:
        print(
            f"  geofence / rally       {summary.fence_shapes} shape(s) / "
            f"{summary.rally_points} point(s) (loaded, not enforced)"
        )


_PHOTOS_SHOWN = 3  # the first few; --json has them all


def _print_photos(photos) -> None:
    """The photos' count and where the first few would have been taken (none: no line)."""
    if not photos:
        return
    print(f"  photos                 {len(photos)} (where a camera would have taken them)")
    for ph in photos[:_PHOTOS_SHOWN]:
        print(
            f"    item {ph['seq']} at {ph['t_s']:.1f} s ({ph['trigger']}): "
            f"{ph['lat_deg']:.7f}, {ph['lon_deg']:.7f}, {ph['alt_amsl_m']:.1f} m AMSL "
            f"(N {ph['north_m']:.1f}, E {ph['east_m']:.1f}, D {ph['down_m']:.1f} m)"
        )
    if len(photos) > _PHOTOS_SHOWN:
        print(f"    ... {len(photos) - _PHOTOS_SHOWN} more (all of them with --json)")


def _print_jumps(jumps) -> None:
    """The DO_JUMPs taken, "item 5 2x, item 9 1x" (none: no line)."""
    if jumps:
        taken = ", ".join(f"item {seq} {times}x" for seq, times in jumps)
        print(f"  jumps taken            {taken}")


def _percent(share: float) -> str:
    return "n/a" if math.isnan(share) else f"{100 * share:.1f} %"


def _cmd_fly_f16(args: argparse.Namespace) -> int:
    from sim.f16_flight import F16FlightConfig, fly_f16_mission
    from uautopilot.cli.mission_files import load_mission
    from uautopilot.cli.progress import FlyObserver, Progress
    from uautopilot.cli.progress import wanted as progress_wanted
    from uautopilot.errors import UAutopilotError

    try:
        mission = load_mission(args.mission)
        config = F16FlightConfig(
            height_m=args.height_m, airspeed_m_s=args.airspeed, timeout_s=args.timeout
        )
        progress = Progress("fly", len(mission.items), show=progress_wanted(args.json))
        try:
            result = fly_f16_mission(mission, config, observer=FlyObserver(progress))
        except KeyboardInterrupt:
            progress.close()
            print(f"uautopilot fly: {progress.interrupted()}", file=sys.stderr)
            return 130
        finally:
            progress.close()
    except UAutopilotError as exc:
        print(f"uautopilot fly: {exc}", file=sys.stderr)
        return 2
    return _print_f16_summary(result.summary, args.json)


def _print_f16_summary(s, as_json: bool) -> int:
    """Print an F16FlightSummary; 0 if the mission completed, else 1."""
    if as_json:
        print(json.dumps(s.as_dict()))
    else:
        print(f"mission {'completed' if s.completed else 'NOT completed'}: {s.reason}")
        print(
            f"  waypoints reached      {s.waypoints_reached} / {s.waypoints_total} "
            f"(worst {s.max_waypoint_distance_m:.0f} m from one)"
        )
        print(f"  altitude error         {s.max_waypoint_altitude_error_m:.1f} m at waypoints")
        print(f"  cruise airspeed error  {s.max_cruise_airspeed_error_pct:.2f} %")
        print(f"  max alpha / bank       {s.max_alpha_deg:.1f} / {s.max_bank_deg:.1f} deg")
        print(f"  load factor            {s.min_nz_g:.2f} .. {s.max_nz_g:.2f} g")
        print(f"  lowest height AGL      {s.min_height_agl_m:.0f} m")
        print(f"  fuel                   {s.fuel_start_kg:.0f} -> {s.fuel_end_kg:.0f} kg")
        print(
            f"  flight time            {s.sim_time_s:.0f} s ({s.real_time_factor:.0f}x real time)"
        )
        _print_jumps(s.jumps)
    return 0 if s.completed else 1


def _cmd_fly(args: argparse.Namespace) -> int:
    from uautopilot.cli.paths import check_output
    from uautopilot.errors import UAutopilotError

    try:  # before the flight: a bad path must not cost the flight
        if args.run is not None and not args.from_campaign:
            raise UAutopilotError(
                f"--run {args.run} names a run of a campaign: give the campaign's results with "
                "--from-campaign FILE.parquet as well"
            )
        if args.vehicle == "f16":
            for option, value in (("--trajectory", args.trajectory), ("--rrd", args.rrd)):
                if value:
                    raise UAutopilotError(
                        f"{option} is not available for --vehicle f16 (the quadrotor only)"
                    )
        if args.trajectory:
            check_output(args.trajectory, "--trajectory", (".csv", ".npz"))
        if args.rrd:
            check_output(args.rrd, "--rrd", (".rrd",))
    except UAutopilotError as exc:
        print(f"uautopilot fly: {exc}", file=sys.stderr)
        return 2
    return {"quadrotor": _cmd_fly_quadrotor, "f16": _cmd_fly_f16}[args.vehicle](args)


def _cmd_fly_quadrotor(args: argparse.Namespace) -> int:
    from sim.flight import FlightConfig, fly_mission
    from sim.quadrotor import WindModel
    from uautopilot.cli.mission_files import load_mission
    from uautopilot.cli.progress import FlyObserver, Progress
    from uautopilot.cli.progress import wanted as progress_wanted
    from uautopilot.errors import UAutopilotError
    from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

    try:
        mission = load_mission(args.mission)
        plant = THESIS_QUADROTOR.with_mismatch(
            mass_scale=args.mass_scale, inertia_scale=args.inertia_scale
        )
        wind = None
        if args.wind is not None or args.gust_std is not None:
            gust = args.gust_std if args.gust_std is not None else 0.0
            wind = WindModel(
                mean_ned_mps=args.wind or (0.0, 0.0, 0.0),
                gust_std_ned_mps=(gust, gust, gust / 2),
                seed=args.seed,
            )
        config = FlightConfig(
            control_hz=args.control_hz,
            physics_hz=args.physics_hz,
            plant_params=plant,
            wind=wind,
            timeout_s=args.timeout,
        )
        if args.from_campaign:  # run K of a campaign: its plant, weather, noise and rates
            from uautopilot.cli.campaign import flight_config, run_dispersion_from_results

            run = 0 if args.run is None else args.run
            dispersion, options = run_dispersion_from_results(args.from_campaign, run)
            config = flight_config(dispersion, options)
        progress = Progress("fly", len(mission.items), show=progress_wanted(args.json))
        observers = [FlyObserver(progress)]
        recording = None
        if args.rrd:
            from mavlink_bridge.dashboard.flight_recording import FlightRecording

            recording = FlightRecording(args.rrd, mission, config.controller_params)
            observers.append(recording.observe)

        def observe(*step) -> None:
            for observer in observers:
                observer(*step)

        try:
            result = fly_mission(mission, config, observer=observe)
        except KeyboardInterrupt:
            progress.close()
            print(f"uautopilot fly: {progress.interrupted()}", file=sys.stderr)
            return 130
        finally:
            progress.close()
            if recording is not None:
                recording.close()  # what was flown, also after Ctrl-C
        if args.trajectory:
            result.save(args.trajectory)
    except UAutopilotError as exc:
        print(f"uautopilot fly: {exc}", file=sys.stderr)
        return 2
    _print_summary(result.summary, args.json)
    return 0 if result.summary.completed else 1


def _cmd_sitl(args: argparse.Namespace) -> int:
    from mavlink_bridge.gcs_client import VehicleError
    from mavlink_bridge.link import LinkError
    from uautopilot.cli.mission_files import load_mission
    from uautopilot.cli.progress import Progress
    from uautopilot.cli.progress import wanted as progress_wanted
    from uautopilot.cli.sitl import fly_sitl, serve
    from uautopilot.errors import UAutopilotError

    if len(args.missions) > 1 or (args.missions and args.vehicles > 1):
        return _fly_fleet(args)
    args.mission = args.missions[0] if args.missions else None
    if args.mission is None:
        n = args.vehicles
        if n == 1:
            print(
                "uautopilot sitl: simulator on tcp 127.0.0.1:4560, autopilot streaming to udp "
                "127.0.0.1:14550 and :14540; connect a ground station (Ctrl-C to stop)",
                flush=True,
            )
        else:
            print(
                f"uautopilot sitl: {n} vehicles, system ids 1..{n}, simulators on tcp "
                f"127.0.0.1:4560..{4560 + n - 1}; all stream to udp 127.0.0.1:14550, vehicle i "
                f"also to :{14540}+i (MAVSDK: udpin://0.0.0.0:{14540}..{14540 + n - 1}); "
                "Ctrl-C to stop",
                flush=True,
            )
        return serve(
            speed_factor=args.speed_factor if args.speed_factor is not None else 1.0,
            vehicle=args.vehicle,
            vehicles=n,
        )
    from uautopilot.cli.paths import check_output

    try:
        if args.tlog:
            check_output(args.tlog, "--tlog", (".tlog",))
        if args.rrd:  # its .tlog and .controller.rrd go beside it
            check_output(args.rrd, "--rrd", (".rrd",))
        mission = load_mission(args.mission)
        log = sys.stderr if args.verbose else None
        tlog = args.tlog
        if args.rrd and not tlog:
            tlog = str(Path(args.rrd).with_suffix(".tlog"))
        # no bar over the processes' own output (--verbose)
        show = progress_wanted(args.json) and not args.verbose
        progress = Progress("sitl", len(mission.items), show=show)
        try:
            result = fly_sitl(
                mission,
                speed_factor=args.speed_factor,
                timeout_s=args.timeout,
                tlog_path=tlog,
                controller_rrd_path=str(Path(args.rrd).with_suffix(".controller.rrd"))
                if args.rrd
                else None,
                log=log,
                vehicle=args.vehicle,
                progress=progress.update,
            )
        except KeyboardInterrupt:  # fly_sitl has stopped both processes
            progress.close()
            print(f"uautopilot sitl: {progress.interrupted()}", file=sys.stderr)
            return 130
        finally:
            progress.close()
        if args.rrd:
            from mavlink_bridge.dashboard import DashboardOptions, new_recording, replay_tlog

            rec = new_recording()
            rec.save(args.rrd)
            replay_tlog(tlog, rec, DashboardOptions(mission=mission))
            rec.flush()
    except UAutopilotError as exc:
        print(f"uautopilot sitl: {exc}", file=sys.stderr)
        return 2
    except (VehicleError, LinkError) as exc:
        print(f"uautopilot sitl: {exc}", file=sys.stderr)
        return 1
    if args.vehicle == "f16":  # the F-16's summary has its own fields (airspeed, alpha, fuel)
        return _print_f16_summary(result.summary, args.json)
    _print_summary(result.summary, args.json)
    return 0 if result.summary.completed else 1


def _fly_fleet(args: argparse.Namespace) -> int:
    """``uautopilot sitl`` with several vehicles' missions (uautopilot.cli.sitl_fleet)."""
    from mavlink_bridge.gcs_client import VehicleError
    from uautopilot.cli.mission_files import load_mission
    from uautopilot.cli.sitl_fleet import fly_fleet
    from uautopilot.errors import UAutopilotError
    from uautopilot.mission.offset import fleet_missions

    n = args.vehicles if args.vehicles > 1 else len(args.missions)
    for option in ("tlog", "rrd"):
        if getattr(args, option):
            print(
                f"uautopilot sitl: --{option} records one vehicle's flight; fly that vehicle's "
                "mission alone to record it",
                file=sys.stderr,
            )
            return 2
    if args.vehicle == "f16":
        print("uautopilot sitl: several vehicles fly the quadrotor only", file=sys.stderr)
        return 2
    try:
        missions = fleet_missions([load_mission(m) for m in args.missions], n)
    except UAutopilotError as exc:
        print(f"uautopilot sitl: {exc}", file=sys.stderr)
        return 2
    if not args.json:
        print(f"uautopilot sitl: {n} vehicles, system ids 1..{n}, flying at once", flush=True)
    try:
        flights = fly_fleet(
            missions,
            speed_factor=args.speed_factor,
            timeout_s=args.timeout,
            log=sys.stderr if args.verbose else None,
        )
    except KeyboardInterrupt:
        print("uautopilot sitl: interrupted (Ctrl-C); every vehicle stopped", file=sys.stderr)
        return 130
    except VehicleError as exc:  # SIGTERM (sitl.Stopped)
        print(f"uautopilot sitl: {exc}; every vehicle stopped", file=sys.stderr)
        return 1
    if args.json:
        rows = []
        for f in flights:
            h = f.mission.home
            row = {"system_id": f.system_id, "home": [h.lat_deg, h.lon_deg, h.alt_amsl_m]}
            row["error"] = f.error
            row["summary"] = f.result.summary.as_dict() if f.result is not None else None
            rows.append(row)
        print(json.dumps({"vehicles": rows}))
    else:
        for f in flights:
            h = f.mission.home
            print(f"vehicle {f.system_id} (home {h.lat_deg:.7f}, {h.lon_deg:.7f}):")
            if f.result is None:
                print(f"  failed: {f.error}")
            else:
                _print_summary(f.result.summary, False)
    return 0 if len(flights) == n and all(f.completed for f in flights) else 1


#: Subcommands that are whole programs of their own (their options are theirs).
_PROGRAMS = {
    "sim": "sim.server",
    "run": "uautopilot.cli.run",
    "dashboard": "uautopilot.cli.dashboard",
    "campaign": "uautopilot.cli.campaign",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uautopilot",
        description="Offboard autopilot built on U-model control, spoken to over MAVLink.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    thesis = sub.add_parser(
        "thesis", help="reproduce the thesis's numbers and print quantity/thesis/ours/verdict"
    )
    thesis.set_defaults(func=_cmd_thesis)

    fly = sub.add_parser(
        "fly",
        help="fly a mission in process (simulator + navigator + controller, no sockets)",
        description="Fly MISSION (.plan, .waypoints or .txt) with the quadrotor simulator and "
        "the U-state-space controller in one process; print the summary. Exit 0 only if the "
        "mission completed.",
    )
    fly.add_argument("mission", help="mission file: QGC .plan or QGC WPL 110 .waypoints/.txt")
    fly.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    fly.add_argument(
        "--vehicle",
        choices=registry.NAMES,
        default=registry.DEFAULT,
        help="the Python quadrotor (default) or JSBSim's F-16",
    )
    fly.add_argument(
        "--height-m",
        type=_positive,
        default=3048.0,
        help="F-16: start height above home, m (3048 = 10,000 ft)",
    )
    fly.add_argument(
        "--airspeed",
        type=_positive,
        default=None,
        help="F-16: start airspeed, m/s (default: the cruise speed)",
    )
    fly.add_argument("--control-hz", type=_positive, default=250.0, help="control rate (250)")
    fly.add_argument("--physics-hz", type=_positive, default=1000.0, help="physics rate (1000)")
    fly.add_argument(
        "--wind",
        type=_vector3("N,E,D", "2,0,0"),
        default=None,
        metavar="N,E,D",
        help="constant wind in m/s, NED",
    )
    fly.add_argument(
        "--gust-std",
        type=_non_negative,
        default=None,
        metavar="M_S",
        help="gust standard deviation in m/s (horizontal; half of it vertical)",
    )
    fly.add_argument("--seed", type=int, default=0, help="gust random seed")
    fly.add_argument(
        "--mass-scale",
        type=_positive,
        default=1.0,
        help="true mass / the controller's (mismatch), e.g. 1.3",
    )
    fly.add_argument(
        "--inertia-scale",
        type=_vector3("X,Y,Z", "1.3,0.7,1.0"),
        default=(1.0, 1.0, 1.0),
        metavar="X,Y,Z",
        help="true inertia / the controller's, per axis",
    )
    fly.add_argument(
        "--timeout",
        type=_positive,
        default=None,
        help="simulated-time limit in s (default: 3x the mission's duration)",
    )
    fly.add_argument(
        "--trajectory",
        default=None,
        metavar="FILE",
        help="write the trajectory to FILE.csv or FILE.npz",
    )
    fly.add_argument(
        "--rrd",
        default=None,
        metavar="FILE.rrd",
        help="record the flight for rerun (same entity paths as `dashboard`, plus "
        "the controller's internals)",
    )
    fly.add_argument(
        "--from-campaign",
        default=None,
        metavar="FILE.parquet",
        help="re-fly run --run K of a campaign (its dispersion replaces --wind ... --seed)",
    )
    fly.add_argument(
        "--run",
        type=int,
        default=None,
        metavar="K",
        help="with --from-campaign: the campaign's run to re-fly (0)",
    )
    fly.set_defaults(func=_cmd_fly)

    sub.add_parser(
        "sim", help="the lockstep simulator server (TCP 4560); see sim --help", add_help=False
    )
    sub.add_parser("run", help="the offboard autopilot runtime; see run --help", add_help=False)
    sub.add_parser(
        "campaign",
        help="Monte Carlo of a mission on Dask workers; see campaign --help",
        add_help=False,
    )
    sub.add_parser(
        "dashboard",
        help="a live MAVLink stream or a .tlog in rerun; see dashboard --help",
        add_help=False,
    )
    sitl = sub.add_parser(
        "sitl",
        help="simulator + autopilot as two processes over MAVLink; with MISSION, fly it",
        description="Start the simulator and the autopilot as two processes talking MAVLink. "
        "With MISSION: upload it through the mission protocol, arm, fly, land, print the "
        "same summary as `uautopilot fly` (exit 0 only if the mission completed). Several "
        "MISSIONs, or --vehicles N with one: fly N vehicles at once (system ids 1..N), one "
        "mission each, or the one mission from homes 3 m apart northwards (PX4's spawn "
        "spacing). Without: wait for an external ground station on the PX4 SITL ports until "
        "Ctrl-C.",
    )
    sitl.add_argument(
        "missions",
        nargs="*",
        metavar="mission",
        help="mission file (.plan, .waypoints); several: one per vehicle",
    )
    sitl.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    sitl.add_argument(
        "--speed-factor",
        type=_positive,
        default=None,
        help="pace the simulation at this multiple of real time (default: "
        "lockstep as fast as possible with a mission, 1 without)",
    )
    sitl.add_argument(
        "--timeout", type=_positive, default=None, help="wall-clock limit in s for the flight (600)"
    )
    sitl.add_argument(
        "--tlog",
        default=None,
        metavar="FILE.tlog",
        help="write the autopilot's MAVLink telemetry log",
    )
    sitl.add_argument(
        "--rrd",
        default=None,
        metavar="FILE.rrd",
        help="record the flight for rerun (from its .tlog: kept beside FILE.rrd "
        "unless --tlog names another); the autopilot writes the controller's internals to "
        "FILE.controller.rrd",
    )
    sitl.add_argument(
        "--vehicles",
        type=int,
        default=1,
        metavar="N",
        choices=range(1, 17),
        help="N vehicles (system ids 1..N): without a mission on PX4's multi-vehicle ports "
        "(simulators 4560+i, MAVSDK 14540+i, all to the ground station on 14550); with one "
        "mission, each flies it from its own home, 3 m north of the previous one",
    )
    sitl.add_argument("--verbose", action="store_true", help="show the processes' output")
    sitl.add_argument(
        "--vehicle",
        choices=registry.NAMES,
        default=registry.DEFAULT,
        help="the quadrotor (default) or JSBSim's F-16 (starts trimmed at 10,000 ft over home, "
        "flies the mission and orbits)",
    )
    sitl.set_defaults(func=_cmd_sitl)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        if argv and argv[0] in _PROGRAMS:
            import importlib

            return importlib.import_module(_PROGRAMS[argv[0]]).main(argv[1:])
        parser = build_parser()
        args = parser.parse_args(argv)
        if not hasattr(args, "func"):
            parser.print_help()
            return 2
        return args.func(args)
    except KeyboardInterrupt:  # Ctrl-C before a command's own handling (while importing)
        name = f"uautopilot {argv[0]}" if argv else "uautopilot"
        print(f"{name}: interrupted (Ctrl-C)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
