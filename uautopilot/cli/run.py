"""``uautopilot run``: the offboard autopilot runtime (``mavlink_bridge.runtime``) as a program.

The application layer: it picks the vehicle from the registry, gives a vehicle that needs one
its design model (the F-16: JSBSim's linearisation, ``sim.f16.linearise_trim``; imported only
for the F-16, so the quadrotor autopilot starts without JSBSim installed) and, with ``--rrd``,
adds the controller-internals recorder (``mavlink_bridge.dashboard``) as an observer.
"""

from __future__ import annotations

import argparse
import sys

from mavlink_bridge.gcs.authority import DEFAULT_GCS_SYSIDS, AuthorityConfig, parse_sysid_range
from mavlink_bridge.gcs.endpoint import DEFAULT_GCS_URLS
from mavlink_bridge.link import LinkError
from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig
from mavlink_bridge.signing import DEFAULT_ALLOW_UNSIGNED, SignMode
from mavlink_bridge.sim_link import SimulatorLinkError
from mavlink_bridge.stopping import Stopped, stop_handling
from uautopilot.cli.paths import check_output
from uautopilot.errors import UAutopilotError
from uautopilot.mission.model import DEFAULT_HOME, parse_home
from uautopilot.validate import argparse_type
from uautopilot.vehicles import registry
from uautopilot.vehicles.registry import DEFAULT, NAMES, vehicle


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uautopilot run",
        description="The offboard autopilot: connects to the simulator (`uautopilot sim`) "
        "and serves ground stations over MAVLink (UDP to 127.0.0.1:14550 and :14540). "
        "Every socket binds 127.0.0.1 unless its URL names another address; a udpout link "
        "hears only the address it sends to, a udpin link its first peer (?peer=any for "
        "everyone, ?peer=HOST:PORT for one); only ground-station system ids in --gcs-sysids "
        "are obeyed. See README, Security.",
    )
    p.add_argument("--sim", default="tcp:127.0.0.1:4560", help="simulator link URL")
    p.add_argument(
        "--gcs",
        action="append",
        default=None,
        metavar="URL",
        help="ground-station link (repeatable; default udpout:127.0.0.1:14550 "
        "and udpout:127.0.0.1:14540); end it in ?trusted to accept SETUP_SIGNING on it",
    )
    p.add_argument(
        "--system-id",
        type=int,
        default=1,
        metavar="ID",
        help="this vehicle's MAVLink system id (1; 1..N for the vehicles of `sitl --vehicles N`)",
    )
    p.add_argument(
        "--gcs-sysids",
        type=argparse_type(parse_sysid_range),
        default=DEFAULT_GCS_SYSIDS,
        metavar="LOW-HIGH",
        help="ground-station system ids obeyed (MAV_GCS_SYSID.._HI; default 245-255: "
        "MAVSDK 245, QGroundControl and MAVProxy 255)",
    )
    p.add_argument(
        "--signing-key",
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing key file: 32 bytes (+ the 8-byte timestamp we save), mode "
        "0600; if it does not exist yet, a SETUP_SIGNING on a ?trusted link writes it",
    )
    p.add_argument(
        "--signing-mode",
        choices=[m.name.lower() for m in SignMode],
        default="require",
        help="with a key: off, sign (sign ours, accept unsigned) or require (only signed "
        "frames are obeyed; default)",
    )
    p.add_argument(
        "--signing-allow-unsigned",
        default=",".join(DEFAULT_ALLOW_UNSIGNED),
        metavar="NAMES",
        help="message types accepted unsigned when signing is required (RADIO_STATUS)",
    )
    p.add_argument(
        "--home",
        type=argparse_type(parse_home),
        default=DEFAULT_HOME,
        help="home LAT,LON,ALT_AMSL_M (must be the simulator's; a negative latitude as "
        "--home=-33.86,151.21,20)",
    )
    p.add_argument(
        "--vehicle",
        choices=NAMES,
        default=DEFAULT,
        help="the vehicle the simulator flies (`uautopilot sim --vehicle`): " + registry.describe(),
    )
    p.add_argument(
        "--rate-hz",
        type=float,
        default=None,
        help=f"control rate (the vehicle's: {registry.rates('control_hz')})",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=RuntimeConfig.sim_timeout_s,
        help="seconds without a simulator state before giving up (10; a stall is told to the "
        "ground stations after 2 and waited out until then)",
    )
    p.add_argument("--tlog", default=None, metavar="FILE.tlog", help="MAVLink telemetry log")
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE.npz",
        help="write the per-step record (state, command, setpoint) at the end",
    )
    p.add_argument(
        "--rrd",
        default=None,
        metavar="FILE.rrd",
        help="record the U-state-space controller's internals each step for rerun (quadrotor)",
    )
    p.add_argument("--duration", type=float, default=None, help="stop after this sim time (s)")
    return p


class ControllerRecorder:
    """A runtime observer: the quadrotor cascade's internals each step it flies, in rerun
    (``mavlink_bridge.dashboard.ControllerLog``), saved to ``path``."""

    def __init__(self, path: str) -> None:
        from mavlink_bridge.dashboard import ControllerLog, blueprint, new_recording

        self._rec = new_recording("uautopilot_controller")
        self._rec.save(path)
        self._rec.send_blueprint(blueprint(controller=True), make_active=True)
        self._log = ControllerLog(self._rec)

    def __call__(self, time_usec, x, u, out, stack, dt) -> None:
        if stack.flying:
            self._log.log(time_usec * 1e-6, stack.controller.last, x, dt)

    def close(self) -> None:
        self._log.flush()
        self._rec.flush()


def runtime_config(args: argparse.Namespace) -> RuntimeConfig:
    """The runtime's configuration from ``uautopilot run``'s arguments."""
    spec = vehicle(args.vehicle)
    linearise = None
    if spec.needs_design_model:
        from sim.f16 import linearise_trim  # JSBSim: only for the vehicle that needs it

        linearise = linearise_trim
    observers = ()
    if args.rrd is not None and spec.name == "quadrotor":
        observers = (ControllerRecorder(args.rrd),)
    return RuntimeConfig(
        sim_url=args.sim,
        gcs_urls=tuple(args.gcs) if args.gcs else DEFAULT_GCS_URLS,
        home=args.home,
        control_hz=args.rate_hz,
        vehicle=spec.name,
        linearise=linearise,
        sim_timeout_s=args.timeout,
        tlog_path=args.tlog,
        record_path=args.record,
        observers=observers,
        duration_s=args.duration,
        system_id=args.system_id,
        authority=AuthorityConfig(
            gcs_sysids=args.gcs_sysids,
            sign_mode=SignMode.parse(args.signing_mode),
            signing_key_path=args.signing_key,
            allow_unsigned=tuple(n for n in args.signing_allow_unsigned.split(",") if n),
        ),
    )


def _security_line(runtime: AutopilotRuntime) -> str:
    """Who the autopilot obeys, in one line: links and their bound addresses, ids, signing."""
    links = ", ".join(
        f"{link.kind} {link.url.host}:{link.url.port} from {h}:{p}"
        + (" (trusted)" if link.trusted else "")
        for link in runtime.endpoint.links
        for h, p in [link.local_address]
    )
    lo, hi = runtime.authority.gcs_sysids
    signing = runtime.signing
    if signing.key is None:
        where = (
            f"; a SETUP_SIGNING key will be saved to {signing.key_path}" if signing.key_path else ""
        )
        sign = f"signing off (no key{where})"
    else:
        sign = f"signing {signing.mode.name.lower()} (key {signing.key_path})"
    return f"ground stations: {links}; system ids {lo}-{hi}; {sign}"


def main(argv: list[str] | None = None) -> int:
    """``uautopilot run``: 0 at --duration or SIGTERM, 1 when the simulator stops or closes,
    2 bad input, 130 on Ctrl-C."""
    args = build_parser().parse_args(argv)
    with stop_handling():
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    try:  # before connecting: a flight must not end in a traceback for a missing folder
        for option, path in (("--record", args.record), ("--rrd", args.rrd), ("--tlog", args.tlog)):
            if path:
                check_output(path, option)
    except UAutopilotError as exc:
        print(f"uautopilot run: {exc}", file=sys.stderr)
        return 2
    status = 0
    try:
        try:
            runtime = AutopilotRuntime(runtime_config(args))
        except (UAutopilotError, LinkError, OSError) as exc:
            print(f"uautopilot run: {exc}", file=sys.stderr)
            return 2
        try:
            print(f"autopilot: {_security_line(runtime)}", flush=True)
            print(f"autopilot: connecting to the simulator at {args.sim}", flush=True)
            runtime.run()
        except SimulatorLinkError as exc:
            print(f"uautopilot run: {exc}", file=sys.stderr)
            status = 1
        finally:
            runtime.close()
    except Stopped:
        status = 0
    except KeyboardInterrupt:
        print("uautopilot run: interrupted (Ctrl-C)", file=sys.stderr)
        status = 130
    return status


if __name__ == "__main__":
    sys.exit(main())
