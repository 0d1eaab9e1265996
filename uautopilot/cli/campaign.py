"""``uautopilot campaign``: Monte Carlo of whole missions, spread over Dask workers (issue 14).

Each run is ``uautopilot fly`` of the mission with the run's dispersion
(``uautopilot.campaign.dispersions.draw_run``): the plant built as ``fly`` builds it
(``flight_config``), flown by ``sim.flight.fly_mission`` (``--per-run``) or, by default, with
the other runs of its chunk as one batch (``sim.batch.fly_batch``: the same flights bit for
bit, numba-compiled plant and cascade; a worker without numba flies run by run and the
output says so). Runs go to the workers in chunks (one task flies several runs, so a task's
overhead is shared); finished rows are appended to the
Parquet file in row groups of ``ROW_GROUP`` and dropped (nothing but the chunks in flight and
one row group is held); the report is computed from the file at the end. Ctrl-C cancels
what is not finished and keeps what is (the file stays valid).

``--certificate``: the thesis chapter 3 certificate of the box of mass, inertia and motor
constant the campaign spans (``uautopilot.campaign.certificate``), beside the frozen-linear
scale and the flown one (the box's corners flown on the cluster, bisection on the scale).

The cluster: by default an embedded ``LocalCluster`` of one single-threaded worker process per
core, started and stopped by the command (its processes ignore the terminal's Ctrl-C: the
command stops them); ``--scheduler tcp://HOST:PORT`` uses a running one (``dask scheduler``,
``dask worker``), whose workers must be able to import this package.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

from uautopilot.campaign.dispersions import (
    DEFAULT_DISPERSIONS,
    PARAMETERS,
    CampaignSpec,
    RunDispersion,
    draw_run,
    parse_campaign_toml,
    parse_distribution,
)
from uautopilot.cli.arguments import positive as _positive
from uautopilot.cli.arguments import positive_int as _positive_int
from uautopilot.errors import InvalidInputError, UAutopilotError

#: the summary fields kept as columns (the ones that are numbers, flags or text)
SUMMARY_COLUMNS = (
    "completed",
    "reason",
    "items_reached",
    "items_total",
    "flight_time_s",
    "sim_time_s",
    "cross_track_rms_m",
    "cross_track_max_m",
    "max_tilt_deg",
    "saturation_share",
    "u_min_v2",
    "u_max_v2",
    "settle_time_s",
    # the honest metrics (issue 13): 3-D error against the timed reference, lag, limit shares
    "tracking_rms_m",
    "tracking_max_m",
    "tracking_p95_m",
    "along_track_lag_mean_m",
    "along_track_lag_max_m",
    "tilt_limit_share",
    "accel_limit_share",
    "velocity_limit_share",
    "arrivals_unsettled",
    "max_jerk_m_s3",
)
#: the whole-number columns (-1: the run ended before it had one)
INT_COLUMNS = ("items_reached", "items_total", "arrivals_unsettled")
#: key of the campaign's description in the Parquet file's metadata
META_KEY = b"uautopilot.campaign"
DEFAULT_RUNS = 100
#: rows per Parquet row group: at most this many finished rows are held before writing
ROW_GROUP = 64


@dataclasses.dataclass(frozen=True)
class FlyOptions:
    """The ``fly`` options every run shares."""

    control_hz: float = 250.0
    physics_hz: float = 1000.0
    timeout_s: float | None = None


def flight_config(d: RunDispersion, options: FlyOptions = FlyOptions()):
    """The FlightConfig of one run, built as ``uautopilot fly`` builds it from --mass-scale,
    --inertia-scale, --wind, --gust-std and --seed (plus the motor constant, lag and noise)."""
    from sim.flight import FlightConfig
    from sim.quadrotor import WindModel
    from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

    s = d.inertia_scale
    plant = THESIS_QUADROTOR.with_mismatch(mass_scale=d.mass_scale, inertia_scale=(s, s, s))
    if d.motor_constant_scale != 1.0 or d.motor_lag_s > 0.0:
        plant = dataclasses.replace(
            plant,
            motor_const=plant.motor_const * d.motor_constant_scale,
            motor_time_constant_s=d.motor_lag_s if d.motor_lag_s > 0.0 else None,
        )
    wind = None
    if d.has_wind:  # as fly: a WindModel only when a wind or a gust is asked for
        g = d.gust_std_m_s
        wind = WindModel(
            mean_ned_mps=d.wind_ned_m_s, gust_std_ned_mps=(g, g, g / 2), seed=d.gust_seed
        )
    return FlightConfig(
        control_hz=options.control_hz,
        physics_hz=options.physics_hz,
        plant_params=plant,
        wind=wind,
        timeout_s=options.timeout_s,
        sensor_noise_std=d.noise_std(),
        sensor_noise_seed=d.gust_seed + 1,  # its own generator, seeded from the run's stream
    )


def fly_run(mission, spec: CampaignSpec, run: int, options: FlyOptions = FlyOptions()) -> dict:
    """Fly run ``run``: its result row (run, the dispersion, the summary's scalars, wall_s)."""
    from sim.flight import fly_mission

    d = draw_run(spec, run)
    t0 = time.perf_counter()
    try:
        summary = fly_mission(mission, flight_config(d, options)).summary
    except UAutopilotError as exc:  # e.g. the cascade refusing a non-finite wrench
        summary = exc
    return _row(spec, d, summary, time.perf_counter() - t0)


def _row(spec: CampaignSpec, d: RunDispersion, summary, wall_s: float) -> dict:
    """A run's result row from its FlightSummary, or the UAutopilotError its flight raised."""
    row = {"seed": spec.seed, **d.as_dict()}
    if isinstance(summary, UAutopilotError):
        summary = {"completed": False, "reason": f"error: {summary}"}
    else:
        summary = summary.as_dict()
    for name in SUMMARY_COLUMNS:
        value = summary.get(name)
        row[name] = math.nan if value is None and name not in ("completed", "reason") else value
    row["completed"] = bool(row["completed"])
    row["reason"] = str(row["reason"])
    for name in INT_COLUMNS:
        row[name] = -1 if row[name] is None or row[name] != row[name] else int(row[name])
    row["wall_s"] = wall_s
    return row


def _warm_up(batched: bool = False) -> str | None:
    """Import the flight (and compile the batch's kernels) on a worker; returns the worker's
    ``batch_fallback()`` when ``batched``."""
    import sim.flight  # noqa: F401

    flight_config(draw_run(CampaignSpec(), 0))
    if not batched:
        return None
    reason = batch_fallback()
    if reason is None:  # numba compiles the kernels once per worker: start-up, not runs/s
        from sim.batch import warm_up

        warm_up()
    return reason


def batch_fallback() -> str | None:
    """Why the chunks cannot be flown as one batch (None: they can). The batch runs every
    vehicle's own navigator, so every mission item ``fly`` flies is supported; its speed is
    the compiled plant and cascade, so without numba the runs are flown one by one (the
    numpy rows are the reference, slower than the single flight for a chunk of a few)."""
    from sim.compiled import AVAILABLE

    return None if AVAILABLE else "numba is not installed (pip install numba)"


def fly_chunk(
    mission, spec: CampaignSpec, runs: list[int], options: FlyOptions, batched: bool = False
) -> list[dict]:
    """The Dask task: fly several runs, as one batch (``sim.batch.fly_batch``: the same
    flights as ``fly``, bit for bit; each row's wall_s is the batch's share) or in a row."""
    if not batched:
        return [fly_run(mission, spec, k, options) for k in runs]
    from sim.batch import fly_batch

    t0 = time.perf_counter()
    draws = [draw_run(spec, k) for k in runs]
    flown = fly_batch(mission, [flight_config(d, options) for d in draws], compiled=True)
    wall = (time.perf_counter() - t0) / len(runs)
    return [
        _row(spec, d, r if isinstance(r, UAutopilotError) else r.summary, wall)
        for d, r in zip(draws, flown, strict=True)
    ]


def converges(mission, corner: tuple[float, float, float], options: FlyOptions) -> bool:
    """Does the frozen vehicle (mass, inertia, motor constant scales) fly the mission to its
    end in still air without noise (the empirical side of the certificate)?"""
    from sim.flight import fly_mission

    m, i, c = corner
    d = RunDispersion(-1, 0.0, 0.0, 0.0, 0, float(m), float(i), float(c), 0.0, 0.0)
    try:
        return bool(fly_mission(mission, flight_config(d, options)).summary.completed)
    except UAutopilotError:  # e.g. a vehicle too heavy to hover, a non-finite wrench
        return False


def campaign_box(spec: CampaignSpec):
    """The certificate's box: each of mass, inertia, motor constant over its dispersion's
    bounds (a range, mean +/- 3 sigma of a normal law, or its fixed value)."""
    from uautopilot.campaign.certificate import Box

    return Box(*(spec.dispersions[n].bounds() for n in ("mass", "inertia", "motor_constant")))


def check_certificate(
    client, mission_f, spec: CampaignSpec, out: Path, options: FlyOptions, tol: float = 0.05
) -> dict:
    """Certified (LMI), frozen-linear and empirical (flown) scales of the campaign's box, all
    parameters together and each alone, and the campaign's runs inside the certified box."""
    import numpy as np

    from uautopilot.campaign.certificate import (
        LABELS,
        LoopConstants,
        default_cap,
        empirical_scale,
        format_interval_table,
        frozen_scale,
        largest_certified_box,
        single_parameter_boxes,
    )
    from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade

    lc = LoopConstants.of(QuadrotorCascade().constants)
    box = campaign_box(spec)
    # converged = completes within 1.5x the nominal vehicle's time + 10 s (a loop that does
    # not diverge but wanders is not waited for until the campaign's timeout)
    nominal = client.submit(fly_run, mission_f, CampaignSpec(), 0, options, pure=False).result()
    if not nominal["completed"]:
        raise InvalidInputError(
            f"certificate: the nominal vehicle does not complete the mission ({nominal['reason']})"
        )
    check = dataclasses.replace(options, timeout_s=1.5 * nominal["sim_time_s"] + 10.0)

    def fly(corners):
        futures = client.map(converges, [mission_f] * len(corners), corners,
                             [check] * len(corners), pure=False)  # fmt: skip
        return client.gather(futures)

    rows, certs = [], {}
    boxes = {"all together": box} if len(single_parameter_boxes(box)) > 1 else {}
    boxes.update({f"{LABELS[n]} alone": b for n, b in single_parameter_boxes(box).items()})
    for label, b in boxes.items():
        cap = default_cap(b)
        cert = largest_certified_box(lc, b)
        certs[label] = cert
        frozen = frozen_scale(lc, b, cap)
        flown = empirical_scale(fly, b, cap, tol, start=cert.theta)
        rows.append((label, b, {"certified (LMI)": cert.theta, "frozen linear": frozen,
                                "flown (corners)": flown}))  # fmt: skip
    main_cert = certs[next(iter(boxes))]
    columns, _ = read_results(out)
    inside = main_cert.box.contains(
        columns["mass_scale"], columns["inertia_scale"], columns["motor_constant_scale"]
    )
    done = np.asarray(columns["completed"], dtype=bool)
    return {
        "statement": main_cert.statement(),
        "table": format_interval_table(rows),
        "runs_inside": int(inside.sum()),
        "runs_inside_completed": int((inside & done).sum()),
        "runs_outside": int((~inside).sum()),
        "runs_outside_completed": int((~inside & done).sum()),
        "scales": {label: thetas for label, _, thetas in rows},
        "certified_box": {
            n: list(getattr(main_cert.box, n)) for n in ("mass", "inertia", "motor_constant")
        },
        "lyapunov_residual": main_cert.residual,
    }


def _schema(spec: CampaignSpec, meta: dict):
    import pyarrow as pa

    fields = [("seed", pa.int64())]
    for f in dataclasses.fields(RunDispersion):
        fields.append((f.name, pa.int64() if f.name in ("run", "gust_seed") else pa.float64()))
    for name in SUMMARY_COLUMNS:
        if name == "completed":
            t = pa.bool_()
        elif name == "reason":
            t = pa.string()
        elif name in INT_COLUMNS:
            t = pa.int64()
        else:
            t = pa.float64()
        fields.append((name, t))
    fields.append(("wall_s", pa.float64()))
    return pa.schema(fields, metadata={META_KEY: json.dumps(meta).encode()})


@dataclasses.dataclass
class CampaignOutcome:
    runs_done: int
    runs_asked: int
    wall_s: float  # the whole campaign, the cluster's start and stop included
    startup_s: float  # until the cluster was up (its start, or the connection)
    workers: int
    interrupted: bool
    then: object = None  # what ``then(client, mission_future)`` returned
    chunk: int = 1  # runs per task
    batched: bool = False  # each task flew its chunk as one batch (sim.batch)
    fallback: str | None = None  # why not, when batching was asked for


def _chunks(runs: int, size: int):
    for start in range(0, runs, size):
        yield list(range(start, min(runs, start + size)))


def run_campaign(
    mission,
    spec: CampaignSpec,
    runs: int,
    out_path: Path,
    *,
    meta: dict,
    options: FlyOptions = FlyOptions(),
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    progress=None,
    then=None,
    batched: bool = True,
) -> CampaignOutcome:
    """Fly ``runs`` runs on a cluster, streaming each finished chunk to ``out_path`` (Parquet).

    batched: each task flies its chunk as one batch (``sim.batch``) unless a worker cannot
    (``batch_fallback``: the outcome says why); False: each run on its own, as ``fly``.

    ``progress(n)`` is called with the number of runs each finished chunk adds; ``then(client,
    mission_future)`` (if given, and not interrupted) runs on the same cluster once the file is
    complete.
    """
    import logging

    import pyarrow as pa
    import pyarrow.parquet as pq
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    t0 = time.perf_counter()
    if scheduler is None:
        n_workers = workers if workers is not None else (os.cpu_count() or 1)
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # inherited: workers ignore ^C
        try:
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",  # every socket on loopback (README, Security)
                dashboard_address="127.0.0.1:0",  # its HTTP routes: any free port, no clash
                silence_logs=logging.ERROR,
            )
        finally:
            signal.signal(signal.SIGINT, previous)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=10)
    try:  # every worker imports the flight now: start-up, not runs/s
        reasons = [r for r in client.run(_warm_up, batched).values() if r is not None]
    except BaseException:
        client.close()
        if cluster is not None:
            cluster.close()
        raise
    startup = time.perf_counter() - t0
    fallback = reasons[0] if batched and reasons else None
    batched = batched and fallback is None
    schema = _schema(spec, meta)
    done, interrupted, extra, wall = 0, False, None, None
    in_flight: set = set()
    buffer: list[dict] = []
    n_workers, size = 1, chunk or 1
    try:
        writer = pq.ParquetWriter(str(out_path), schema)
        try:
            n_workers = max(1, len(client.scheduler_info().get("workers", {})))
            # a batch of 32 holds ~100 MB of flight record (box mission); per run, chunks of 8
            most = 32 if batched else 8
            size = chunk if chunk is not None else max(1, min(most, runs // (4 * n_workers) or 1))
            pending = _chunks(runs, size)
            mission_f = client.scatter(mission, broadcast=True)
            window = 4 * n_workers  # chunks in flight: enough to keep every worker busy

            def submit(batch):
                f = client.submit(fly_chunk, mission_f, spec, batch, options, batched, pure=False)
                in_flight.add(f)
                return f

            queue = as_completed([submit(b) for _, b in zip(range(window), pending, strict=False)])
            for future in queue:
                rows = future.result()
                buffer += rows
                if len(buffer) >= ROW_GROUP:
                    writer.write_table(pa.Table.from_pylist(buffer, schema=schema))
                    buffer = []
                done += len(rows)
                in_flight.discard(future)
                future.release()
                if progress is not None:
                    progress(len(rows))
                nxt = next(pending, None)
                if nxt is not None:
                    queue.add(submit(nxt))
        except KeyboardInterrupt:
            interrupted = True
        finally:  # a valid file of the finished chunks, also after Ctrl-C
            if buffer:
                writer.write_table(pa.Table.from_pylist(buffer, schema=schema))
            writer.close()
        wall = time.perf_counter() - t0
        if then is not None and not interrupted:
            try:
                extra = then(client, mission_f)
            except KeyboardInterrupt:
                interrupted = True
    finally:
        if wall is None:
            wall = time.perf_counter() - t0
        try:
            if in_flight:
                client.cancel(list(in_flight))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return CampaignOutcome(
        done, runs, wall, startup, n_workers, interrupted, extra, size, batched, fallback
    )


def read_results(path: str | Path):
    """(columns as numpy arrays sorted by run, the campaign's metadata dict)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(str(path))
    except (OSError, pa.ArrowException) as exc:
        raise InvalidInputError(f"{path}: not a campaign result file ({exc})") from None
    meta_raw = (table.schema.metadata or {}).get(META_KEY)
    if meta_raw is None:
        raise InvalidInputError(f"{path}: a Parquet file, but not written by uautopilot campaign")
    table = table.sort_by("run")
    columns = {
        name: table.column(name).to_numpy(zero_copy_only=False) for name in table.schema.names
    }
    return columns, json.loads(meta_raw)


def run_dispersion_from_results(path: str | Path, run: int) -> tuple[RunDispersion, FlyOptions]:
    """Run ``run``'s dispersion and fly options, read back from a campaign's result file."""
    columns, meta = read_results(path)
    hits = [i for i, k in enumerate(columns["run"]) if int(k) == run]
    if not hits:
        runs = columns["run"]
        raise InvalidInputError(
            f"--run {run}: not in {path} (it holds {len(runs)} runs"
            + (f", {int(runs.min())}..{int(runs.max())})" if len(runs) else ")")
        )
    row = {name: columns[name][hits[0]] for name in columns}
    d = RunDispersion.from_dict(row)
    opts = meta.get("options", {})
    return d, FlyOptions(
        control_hz=float(opts.get("control_hz", 250.0)),
        physics_hz=float(opts.get("physics_hz", 1000.0)),
        timeout_s=None if opts.get("timeout_s") is None else float(opts["timeout_s"]),
    )


# --- the command ------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uautopilot campaign",
        description="Fly MISSION many times with dispersions (Monte Carlo) on Dask workers; "
        "stream the runs to Parquet, print the report. Each value is a number (1.2), a range "
        "(0.9:1.1, uniform) or a normal law (normal:1,0.05). With no dispersion option and no "
        "campaign file the default campaign is flown: "
        + ", ".join(f"{k} {v}" for k, v in DEFAULT_DISPERSIONS.items())
        + ". Exit 0 when every run was flown.",
    )
    p.add_argument("mission", nargs="?", default=None, help="mission file (.plan, .waypoints)")
    p.add_argument("--campaign", metavar="FILE.toml", help="campaign file (runs, dispersions)")
    p.add_argument("--runs", type=_positive_int, default=None, help=f"runs ({DEFAULT_RUNS})")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (0)")
    for name, hint in (
        ("wind", "mean wind speed, m/s, from a random direction"),
        ("gust-std", "gust standard deviation, m/s"),
        ("mass", "true mass / the controller's"),
        ("inertia", "true inertia / the controller's (all axes)"),
        ("motor-constant", "true motor constant cm / the controller's"),
        ("motor-lag", "motor time constant, s (0: none)"),
        ("noise", "sensor noise level (1: 2 cm, 2 cm/s, 0.2 deg, 0.5 deg/s)"),
    ):
        p.add_argument(f"--{name}", default=None, metavar="DIST", help=hint)
    p.add_argument("--out", default=None, metavar="FILE.parquet", help="results (campaign.parquet)")
    p.add_argument("--report", default=None, metavar="DIR", help="report folder (beside --out)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="existing cluster")
    p.add_argument("--workers", type=_positive_int, default=None, help="local workers (cores)")
    p.add_argument("--chunk", type=_positive_int, default=None, help="runs per task")
    p.add_argument(
        "--per-run",
        action="store_true",
        help="fly each run on its own, as fly does (default: each task flies its chunk as one "
        "batch, the same flights bit for bit, with numba-compiled plant and cascade)",
    )
    p.add_argument("--control-hz", type=_positive, default=250.0, help="control rate (250)")
    p.add_argument("--physics-hz", type=_positive, default=1000.0, help="physics rate (1000)")
    p.add_argument("--timeout", type=_positive, default=None, help="simulated-time limit per run")
    p.add_argument("--json", action="store_true", help="print the JSON summary only")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--certificate",
        action="store_true",
        help="also certify the box of mass, inertia and motor constant (thesis ch. 3 LMIs on "
        "the cascade linearised about hover) and find the flown boundary by bisection",
    )
    return p


def _spec(args) -> tuple[CampaignSpec, int, str]:
    file_spec, runs, mission = None, None, args.mission
    if args.campaign:
        try:
            text = Path(args.campaign).read_text(encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"--campaign {args.campaign}: cannot be read ({exc})") from None
        cf = parse_campaign_toml(text)
        file_spec, runs = cf.spec, cf.runs
        if mission is None and cf.mission is not None:
            mission = str(Path(args.campaign).parent / cf.mission)
    if mission is None:
        raise InvalidInputError("give MISSION (or a campaign file with mission = ...)")
    dispersions = dict(file_spec.dispersions) if file_spec else {}
    given = [n for n in PARAMETERS if getattr(args, n) is not None]
    if file_spec is None and not given:  # the default campaign (DEFAULT_DISPERSIONS)
        dispersions = {n: parse_distribution(t, n) for n, t in DEFAULT_DISPERSIONS.items()}
    for name in given:
        text = getattr(args, name)
        dispersions[name] = parse_distribution(text, "--" + name.replace("_", "-"))
    seed = args.seed if args.seed is not None else (file_spec.seed if file_spec else 0)
    runs = args.runs if args.runs is not None else (runs or DEFAULT_RUNS)
    return CampaignSpec(dispersions, seed), runs, mission


def main(argv: list[str] | None = None) -> int:
    from uautopilot.campaign.report import format_report, summarise
    from uautopilot.cli.mission_files import load_mission
    from uautopilot.cli.paths import check_output
    from uautopilot.cli.progress import wanted as progress_wanted

    args = build_parser().parse_args(argv)
    try:
        spec, runs, mission_path = _spec(args)
        out = check_output(args.out or "campaign.parquet", "--out", (".parquet",))
        report_dir = Path(args.report) if args.report else out.with_suffix("")
        if report_dir.exists() and not report_dir.is_dir():
            raise InvalidInputError(f"--report {report_dir}: is a file; give a folder")
        if not report_dir.parent.is_dir():
            raise InvalidInputError(f"--report {report_dir}: its folder does not exist")
        mission = load_mission(mission_path)
        options = FlyOptions(args.control_hz, args.physics_hz, args.timeout)
        flight_config(draw_run(spec, 0), options)  # a bad option fails here, not on a worker
    except UAutopilotError as exc:
        print(f"uautopilot campaign: {exc}", file=sys.stderr)
        return 2
    meta = {
        "mission": str(mission_path),
        "runs": runs,
        "spec": spec.as_dict(),
        "options": dataclasses.asdict(options),
    }
    bar = None
    if progress_wanted(args.json):
        from tqdm import tqdm

        bar = tqdm(total=runs, unit="run", desc="campaign", file=sys.stderr, dynamic_ncols=True)
    try:
        outcome = run_campaign(
            mission,
            spec,
            runs,
            out,
            meta=meta,
            options=options,
            scheduler=args.scheduler,
            workers=args.workers,
            chunk=args.chunk,
            progress=bar.update if bar is not None else None,
            then=(lambda client, mf: check_certificate(client, mf, spec, out, options))
            if args.certificate
            else None,
            batched=not args.per_run,
        )
    except OSError as exc:  # the scheduler cannot be reached
        print(f"uautopilot campaign: {args.scheduler}: {exc}", file=sys.stderr)
        return 2
    finally:
        if bar is not None:
            bar.close()
    flying_s = outcome.wall_s - outcome.startup_s
    rate = outcome.runs_done / flying_s if flying_s > 0 else math.nan
    if outcome.runs_done == 0:
        print("uautopilot campaign: interrupted (Ctrl-C) before any run finished", file=sys.stderr)
        return 130 if outcome.interrupted else 1
    columns, _ = read_results(out)
    report = summarise(columns)
    summary = {
        "results": str(out),
        "runs_done": outcome.runs_done,
        "runs_asked": outcome.runs_asked,
        "interrupted": outcome.interrupted,
        "wall_s": outcome.wall_s,
        "startup_s": outcome.startup_s,
        "runs_per_s": rate,
        "workers": outcome.workers,
        "chunk": outcome.chunk,
        "batched": outcome.batched,
        "batch_fallback": outcome.fallback,
        "spec": spec.as_dict(),
        **report.as_dict(),
    }
    if outcome.then is not None:
        summary["certificate"] = outcome.then
    report_dir.mkdir(exist_ok=True)
    (report_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    certified = None if outcome.then is None else outcome.then["certified_box"]
    plots = [] if args.no_plots else write_plots(columns, spec, report_dir, certified)
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"campaign: {outcome.runs_done} runs of {mission_path} in {outcome.wall_s:.1f} s "
            f"({outcome.startup_s:.1f} s to start the cluster; {rate:.2f} runs/s on "
            f"{outcome.workers} workers) -> {out}"
        )
        print(_flown_how(outcome))
        print(format_report(report))
        if outcome.then is not None:
            c = outcome.then
            print(c["statement"])
            print(
                f"campaign runs inside the certified box: {c['runs_inside_completed']} of "
                f"{c['runs_inside']} completed; outside: {c['runs_outside_completed']} of "
                f"{c['runs_outside']}"
            )
            print("certified vs frozen linear vs flown (box scale theta, bisection):")
            print(c["table"])
        print(f"report: {report_dir / 'summary.json'}" + "".join(f", {p}" for p in plots))
    if outcome.interrupted:
        print(
            f"uautopilot campaign: interrupted (Ctrl-C): {outcome.runs_done} of "
            f"{outcome.runs_asked} runs kept in {out}",
            file=sys.stderr,
        )
        return 130
    return 0


def _flown_how(outcome: CampaignOutcome) -> str:
    if outcome.batched:
        return (
            f"flown in batches of up to {outcome.chunk} runs per task (sim.batch: numba-compiled "
            "plant and cascade, each run's own navigator)"
        )
    if outcome.fallback is not None:
        return f"flown run by run, {outcome.chunk} per task: not batched: {outcome.fallback}"
    return f"flown run by run (--per-run), {outcome.chunk} per task"


def write_plots(
    columns: dict, spec: CampaignSpec, folder: Path, certified: dict | None = None
) -> list[Path]:
    """Histograms of the metrics and the dispersion-space map of failures (PNG): the first
    two varying of mass, inertia, motor constant, wind, gusts, lag, noise, with the certified
    box drawn when ``certified`` ({name: [lo, hi]}) is given."""
    import matplotlib
    import matplotlib.patches

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from uautopilot.campaign.report import METRICS

    paths = []
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.2))
    for ax, (column, label, unit, factor) in zip(axes, METRICS, strict=True):
        v = np.asarray(columns[column], dtype=float) * factor
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=min(40, max(5, v.size // 5)))
        ax.set_title(label)
        ax.set_xlabel(unit)
    axes[0].set_ylabel("runs")
    fig.tight_layout()
    paths.append(folder / "histograms.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)

    column_of = {
        "mass": "mass_scale",
        "inertia": "inertia_scale",
        "motor_constant": "motor_constant_scale",
        "motor_lag": "motor_lag_s",
        "gust_std": "gust_std_m_s",
        "noise": "noise_scale",
    }
    order = ("mass", "inertia", "motor_constant", "wind", "gust_std", "motor_lag", "noise")
    varying = [n for n in order if n in spec.varying and n in column_of]
    wind = np.hypot(columns["wind_n_m_s"], columns["wind_e_m_s"])
    axes_data = [(n, np.asarray(columns[column_of[n]], dtype=float)) for n in varying]
    if "wind" in spec.varying:
        axes_data.insert(sum(n in varying for n in order[:3]), ("wind", wind))
    if len(axes_data) == 1:
        axes_data.append(("run", np.asarray(columns["run"], dtype=float)))
    if len(axes_data) >= 2:
        ok = np.asarray(columns["completed"], dtype=bool)
        (nx, x), (ny, y) = axes_data[0], axes_data[1]
        fig, ax = plt.subplots(figsize=(5, 4.2))
        ax.scatter(x[ok], y[ok], s=8, c="tab:blue", label=f"completed ({int(ok.sum())})")
        ax.scatter(
            x[~ok], y[~ok], s=18, c="tab:red", marker="x", label=f"failed ({int((~ok).sum())})"
        )
        ax.set_xlabel(nx)
        ax.set_ylabel(ny)
        ax.legend(loc="best", fontsize=8)
        if certified is not None and nx in certified and ny in certified:
            (x0, x1), (y0, y1) = certified[nx], certified[ny]
            ax.add_patch(
                matplotlib.patches.Rectangle(
                    (x0, y0), x1 - x0, y1 - y0, fill=False, ec="tab:green", label="certified"
                )
            )
            ax.legend(loc="best", fontsize=8)
        ax.set_title("dispersion space")
        fig.tight_layout()
        paths.append(folder / "failure_map.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    return paths


if __name__ == "__main__":
    sys.exit(main())
