"""``dashboard``: a live MAVLink stream or a .tlog -> rerun (``mavlink_bridge.dashboard``).

    dashboard URL --save FILE.rrd             live, headless: record until Ctrl-C / --duration
    dashboard URL --spawn                     live into a native viewer started here
    dashboard URL --serve                     live, served to the web viewer (and gRPC viewers)
    dashboard --tlog FILE.tlog --save FILE.rrd   replay a telemetry log
    dashboard --tlog FILE.tlog --spawn | --serve

URL is a ``Link`` URL: ``udpin:0.0.0.0:14550`` listens where PX4 and uautopilot send their
telemetry (uautopilot's autopilot streams to udpout 127.0.0.1:14550 and :14540), ``tcp:HOST:PORT``
connects. ``--save`` may be combined with ``--spawn`` or ``--serve``.

Rerun and the network. Logging and saving from this process open no connection and write no
analytics state (checked with strace: no connect(), nothing under ~/.config/rerun or
~/.local/share/rerun). Rerun's usage analytics live in its viewer and CLI, which print a
first-run notice and later send events unless analytics are off: rerun 0.41 reads no
RERUN_ANALYTICS variable; it turns analytics off when ``CI`` is set in the environment
(re_analytics, unless FORCE_RERUN_ANALYTICS is set) or after ``rerun analytics disable``
(its config file). So the viewer that ``--spawn`` starts gets ``CI=1`` in its own
environment (set here, for that child process only; this process's environment is not
changed). ``--serve`` serves the web viewer from this process on 127.0.0.1 only; the page
runs in your browser, whose rerun analytics setting is the browser's own. ``RERUN=off`` in
the environment disables rerun logging altogether: we say so instead of writing empty files.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import quote

from mavlink_bridge.dashboard import (
    DashboardOptions,
    DashboardReport,
    new_recording,
    replay_tlog,
    run_live,
)
from mavlink_bridge.link import Link, LinkError
from mavlink_bridge.tlog import TlogReader
from uautopilot.cli.paths import check_output
from uautopilot.cli.progress import Progress
from uautopilot.cli.progress import wanted as progress_wanted
from uautopilot.errors import InvalidInputError, UAutopilotError

PROG = "dashboard"
OWN_SYSTEM_ID = 255  # a ground-station system id; the dashboard only listens unless --heartbeat
OWN_COMPONENT_ID = 25  # MAV_COMP_ID_USER1: not the ground station's 190, to avoid a clash
VIEWER_START_TIMEOUT_S = 20.0


def viewer_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment for a rerun viewer we start: ``CI=1`` switches rerun's analytics off
    (no first-run notice, no events sent), unless the user forces them on."""
    env = dict(os.environ if base is None else base)
    if "FORCE_RERUN_ANALYTICS" not in env:
        env.setdefault("CI", "1")
    return env


def _rerun_executable() -> str:
    here = Path(sys.executable).parent
    found = shutil.which("rerun", path=f"{here}{os.pathsep}{os.environ.get('PATH', '')}")
    if found is None:
        raise UAutopilotError(
            "cannot find the 'rerun' viewer executable (pip install rerun-sdk); "
            "use --save FILE.rrd or --serve instead"
        )
    return found


def _wait_for_port(port: int, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise UAutopilotError(
                f"the rerun viewer exited with status {proc.returncode} before listening "
                "(no display here?); use --serve (web viewer) or --save FILE.rrd"
            )
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise UAutopilotError(f"the rerun viewer did not listen on port {port} within {timeout_s} s")


def spawn_viewer(port: int) -> subprocess.Popen:
    """Start a native rerun viewer listening on 127.0.0.1:``port`` (analytics off)."""
    proc = subprocess.Popen(
        [_rerun_executable(), "--port", str(port), "--hide-welcome-screen", "--expect-data-soon"],
        env=viewer_environment(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # Ctrl-C here stops the recording, not the viewer
    )
    _wait_for_port(port, proc, VIEWER_START_TIMEOUT_S)
    return proc


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Show a MAVLink vehicle's flight in rerun: live from a link or from a .tlog.",
    )
    p.add_argument("url", nargs="?", help="live link URL, e.g. udpin:0.0.0.0:14550, tcp:HOST:PORT")
    p.add_argument("--tlog", metavar="FILE.tlog", help="replay this telemetry log instead")
    p.add_argument("--save", metavar="FILE.rrd", help="write the recording to this file")
    p.add_argument("--spawn", action="store_true", help="start a native rerun viewer and stream")
    p.add_argument("--serve", action="store_true", help="serve the rerun web viewer (127.0.0.1)")
    p.add_argument("--web-port", type=int, default=9090, help="web viewer port for --serve")
    p.add_argument("--grpc-port", type=int, default=9876, help="gRPC port for --serve / --spawn")
    p.add_argument("--mission", metavar="FILE", help="draw this mission (.plan, .waypoints)")
    p.add_argument("--system-id", type=int, default=None, help="the vehicle's system id")
    p.add_argument("--duration", type=float, default=None, help="live: stop after S seconds")
    p.add_argument(
        "--heartbeat",
        action="store_true",
        help="live: send a GCS HEARTBEAT each second (arms the vehicle's GCS-loss failsafe)",
    )
    p.add_argument("--stop-at-damage", action="store_true", help="replay: stop at the damage")
    p.add_argument("--model-scale", type=float, default=1.0, help="body model size factor")
    return p


def _check_tlog(path: str) -> None:
    """A tlog to replay must hold at least one MAVLink message (an empty or garbage file
    would give an empty recording and exit 0)."""
    reader = TlogReader(path)  # InvalidInputError if it cannot be read
    if next(reader.records(), None) is None:
        size = reader.path.stat().st_size
        what = "it is empty" if size == 0 else f"none of its {size} bytes is a MAVLink frame"
        raise InvalidInputError(f"{path}: no MAVLink messages in it ({what}); nothing to replay")


def _summary(report: DashboardReport, out) -> None:
    span = ""
    if report.first_time_s is not None and report.last_time_s is not None:
        span = f", {report.last_time_s - report.first_time_s:.2f} s of vehicle time"
    total = sum(n for _, n in report.messages)
    if report.vehicle_system_id is None:
        print(f"{PROG}: no vehicle seen ({total} messages)", file=out)
    else:
        print(
            f"{PROG}: vehicle system {report.vehicle_system_id} ({report.vehicle_type}, "
            f"{report.autopilot}){span}, {total} messages, {len(report.entities)} entities",
            file=out,
        )
    for m in report.missing:
        print(f"  lacks {m.what} (needs {m.needs})", file=out)
    for w in report.warnings:
        print(f"  warning: {w}", file=out)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    err = sys.stderr
    if (args.url is None) == (args.tlog is None):
        print(f"{PROG}: give a live link URL or --tlog FILE.tlog (one of them)", file=err)
        return 2
    if args.spawn and args.serve:
        print(f"{PROG}: --spawn or --serve, not both", file=err)
        return 2
    if not (args.save or args.spawn or args.serve):
        print(
            f"{PROG}: say where the recording goes: --save FILE.rrd, --spawn or --serve", file=err
        )
        return 2
    if os.environ.get("RERUN", "").lower() in ("off", "0", "false", "no"):
        print(f"{PROG}: RERUN={os.environ['RERUN']} disables rerun logging; unset it", file=err)
        return 2
    try:  # before anything is written: a usage error (2)
        if args.save:
            check_output(args.save, "--save", (".rrd",))
    except InvalidInputError as exc:
        print(f"{PROG}: {exc}", file=err)
        return 2
    try:  # a log that cannot be replayed (1, as any other failure)
        if args.tlog:
            _check_tlog(args.tlog)
    except InvalidInputError as exc:
        print(f"{PROG}: {exc}", file=err)
        return 1
    import rerun as rr  # after the checks: nothing of rerun's runs for a usage error

    try:
        mission = None
        if args.mission:
            from uautopilot.cli.mission_files import load_mission

            mission = load_mission(args.mission)
        options = DashboardOptions(
            system_id=args.system_id, mission=mission, model_scale=args.model_scale
        )
        rec = new_recording()
        sinks = []
        if args.save:
            sinks.append(rr.FileSink(args.save))
        if args.spawn:
            spawn_viewer(args.grpc_port)  # left running for the user when we exit
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{args.grpc_port}/proxy"))
        server = None
        if args.serve:
            server = rr.GrpcServerSink("127.0.0.1", args.grpc_port)
            sinks.append(server)
        rec.set_sinks(*sinks)
        if server is not None:
            rr.serve_web_viewer(web_port=args.web_port, open_browser=False, connect_to=server.uri)
            page = f"http://127.0.0.1:{args.web_port}/?url={quote(server.uri, safe='')}"
            print(f"{PROG}: open {page} (gRPC viewers: rerun --connect {server.uri})", file=err)
        if args.tlog:
            bar = Progress("replay", None, show=progress_wanted(False), clock="log")
            try:
                report = replay_tlog(
                    args.tlog,
                    rec,
                    options,
                    stop_at_damage=args.stop_at_damage,
                    progress=bar.update,
                )
            except KeyboardInterrupt:
                bar.close()
                rec.flush()  # what was replayed so far
                print(f"{PROG}: {bar.interrupted()}", file=err)
                return 130
            finally:
                bar.close()
        else:
            link = Link.open(
                args.url, system_id=OWN_SYSTEM_ID, component_id=OWN_COMPONENT_ID, name=args.url
            )
            with link:
                print(f"{PROG}: listening on {args.url}; Ctrl-C to stop", file=err)
                report = run_live(
                    link, rec, options, duration_s=args.duration, heartbeat=args.heartbeat
                )
        rec.flush()
        _summary(report, sys.stdout)
        for damage in report.damage:
            print(
                f"{PROG}: {args.tlog}: damaged at byte offset {damage.offset} "
                f"({damage.length} bytes): {damage.reason}",
                file=err,
            )
        if args.save:
            print(f"{PROG}: saved {args.save}", file=sys.stdout)
        if server is not None:
            print(f"{PROG}: serving until Ctrl-C", file=err)
            try:
                while True:
                    time.sleep(0.5)
            except KeyboardInterrupt:
                pass
        rec.disconnect()
        return 0
    except (UAutopilotError, LinkError, OSError) as exc:
        print(f"{PROG}: {exc}", file=err)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
