"""uautopilot campaign: run k is `uautopilot fly` of its dispersion, the embedded Dask cluster,
a real `dask scheduler` + `dask worker`, Parquet rows = runs, Ctrl-C keeps what finished."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.support.common import REPO
from uautopilot.campaign.dispersions import CampaignSpec, draw_run, parse_distribution
from uautopilot.cli import campaign
from uautopilot.cli.main import main
from uautopilot.cli.mission_files import load_mission

# take off to 2 m, fly 3 m north, land: ~8 s simulated, ~0.5 s of CPU
SHORT_WPL = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0.0\t0.0\t0.0\t0.0\t47.397742\t8.545594\t488.0\t1\n"
    "1\t0\t3\t22\t0.0\t0.0\t0.0\tnan\t47.397742\t8.545594\t2.0\t1\n"
    "2\t0\t3\t16\t0.0\t0.0\t0.0\tnan\t47.397769\t8.545594\t2.0\t1\n"
    "3\t0\t3\t21\t0.0\t0.0\t0.0\tnan\t47.397769\t8.545594\t0.0\t1\n"
)
NUMBERS = [c for c in campaign.SUMMARY_COLUMNS if c not in ("completed", "reason")]


@pytest.fixture
def short_mission(tmp_path) -> Path:
    path = tmp_path / "short.waypoints"
    path.write_text(SHORT_WPL)
    return path


def _fly_json(capsys, argv) -> dict:
    capsys.readouterr()
    main(["fly", *argv, "--json"])
    return json.loads(capsys.readouterr().out)


def _same(row: dict, flown: dict) -> None:
    assert row["completed"] == flown["completed"] and row["reason"] == flown["reason"]
    for name in NUMBERS:
        a, b = row[name], flown[name]
        if b is None:
            assert math.isnan(a), name
        else:
            assert a == pytest.approx(b, abs=1e-9, rel=0), name


def test_run_k_equals_fly_with_the_same_dispersion(short_mission, capsys):
    spec = CampaignSpec(
        {
            "mass": parse_distribution("0.8:1.2"),
            "inertia": parse_distribution("normal:1,0.15"),
            "wind": parse_distribution("1:3"),
            "gust_std": parse_distribution("0.2:1"),
        },
        seed=11,
    )
    k = 3
    d = draw_run(spec, k)
    row = campaign.fly_run(load_mission(short_mission), spec, k)
    s = d.inertia_scale
    flown = _fly_json(
        capsys,
        [
            str(short_mission),
            f"--mass-scale={d.mass_scale!r}",
            f"--inertia-scale={s!r},{s!r},{s!r}",
            f"--wind={d.wind_n_m_s!r},{d.wind_e_m_s!r},0",
            f"--gust-std={d.gust_std_m_s!r}",
            f"--seed={d.gust_seed}",
        ],
    )
    _same(row, flown)
    assert d.mass_scale != 1.0 and row["max_tilt_deg"] > 0.0
    # and the dispersion did something: the nominal flight differs
    nominal = campaign.fly_run(load_mission(short_mission), CampaignSpec(), k)
    assert abs(nominal["cross_track_rms_m"] - row["cross_track_rms_m"]) > 1e-6


def test_embedded_cluster_of_two_workers_streams_every_run_to_parquet(
    short_mission, tmp_path, capsys
):
    out = tmp_path / "c.parquet"
    argv = [
        str(short_mission),
        "--runs=4",
        "--workers=2",
        "--chunk=1",
        "--seed=5",
        "--mass=0.9:1.1",
        "--motor-constant=normal:1,0.03",
        "--motor-lag=0:0.02",
        "--noise=0:1",
        "--wind=0:2",
        f"--out={out}",
        "--json",
    ]
    assert campaign.main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    table = pq.read_table(out).sort_by("run").to_pylist()
    assert [r["run"] for r in table] == [0, 1, 2, 3]
    assert summary["runs_done"] == 4 and summary["workers"] == 2
    assert summary["batched"] and summary["batch_fallback"] is None  # the default path
    assert summary["completed"] == sum(r["completed"] for r in table)
    report = tmp_path / "c"
    assert json.loads((report / "summary.json").read_text())["runs"] == 4
    assert (report / "histograms.png").stat().st_size > 1000
    assert (report / "failure_map.png").stat().st_size > 1000
    # each row is the drawn dispersion, and fly --from-campaign re-flies it exactly
    for r in table:
        assert {k: r[k] for k in draw_run(CampaignSpec(), 0).as_dict()} == draw_run(
            campaign.CampaignSpec.from_dict(summary["spec"]), r["run"]
        ).as_dict()
    worst = summary["worst"][0]["run"]
    flown = _fly_json(capsys, [str(short_mission), f"--from-campaign={out}", f"--run={worst}"])
    _same(table[worst], flown)
    assert table[worst]["noise_scale"] > 0.0 and table[worst]["motor_lag_s"] > 0.0


def test_ctrl_c_cancels_and_keeps_what_finished(short_mission, tmp_path):
    out = tmp_path / "c.parquet"
    seen = []

    def progress(n):
        seen.append(n)
        if len(seen) == 2:
            raise KeyboardInterrupt  # as Ctrl-C arriving while the command waits

    spec = CampaignSpec({"mass": parse_distribution("0.9:1.1")}, seed=2)
    outcome = campaign.run_campaign(
        load_mission(short_mission),
        spec,
        20,
        out,
        meta={"options": {}},
        workers=1,
        chunk=1,
        progress=progress,
    )
    assert outcome.interrupted and outcome.runs_done == 2
    rows = pq.read_table(out).to_pylist()  # a valid file with the two finished runs
    assert sorted(r["run"] for r in rows) == [0, 1]
    assert rows[0]["mass_scale"] == draw_run(spec, rows[0]["run"]).mass_scale


def _wait(predicate, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"{what} not within {timeout_s} s")
        time.sleep(0.2)


def test_a_real_dask_scheduler_and_worker_on_loopback(short_mission, tmp_path, capsys):
    dask = str(Path(sys.executable).with_name("dask"))
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                 "--no-dashboard", "--scheduler-file", str(sched_file)],
                cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )  # fmt: skip
        _wait(sched_file.exists, 20, "the scheduler's file")
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard", "--host", "127.0.0.1"],
                cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )  # fmt: skip
        from distributed import Client

        with Client(address, timeout=10) as client:
            _wait(lambda: len(client.scheduler_info()["workers"]) == 1, 20, "the worker")
        out = tmp_path / "c.parquet"
        argv = [str(short_mission), "--runs=2", "--seed=4", "--inertia=0.8:1.2"]
        assert campaign.main([*argv, f"--scheduler={address}", f"--out={out}", "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["runs_done"] == 2 and summary["workers"] == 1
        rows = pq.read_table(out).sort_by("run").to_pylist()
        spec = CampaignSpec({"inertia": parse_distribution("0.8:1.2")}, seed=4)
        _same(rows[1], campaign.fly_run(load_mission(short_mission), spec, 1))
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)


def test_the_default_campaign_and_options_over_a_campaign_file(tmp_path):
    from uautopilot.campaign.dispersions import DEFAULT_DISPERSIONS

    parser = campaign.build_parser()
    spec, runs, mission = campaign._spec(parser.parse_args(["m.plan"]))
    assert runs == campaign.DEFAULT_RUNS and mission == "m.plan"
    assert spec.as_dict() == {
        "seed": 0,
        **{k: parse_distribution(v).text() for k, v in DEFAULT_DISPERSIONS.items()},
    }
    toml = tmp_path / "c.toml"
    toml.write_text('runs = 7\nmission = "box.plan"\n[dispersions]\nseed = 3\nmass = "0.9:1.1"\n')
    spec, runs, mission = campaign._spec(
        parser.parse_args([f"--campaign={toml}", "--inertia=1.2", "--runs=5"])
    )
    assert runs == 5 and mission == str(tmp_path / "box.plan") and spec.seed == 3
    assert spec.varying == ("mass",) and spec.dispersions["inertia"].a == 1.2
    assert spec.dispersions["wind"].a == 0.0  # a file or an option: no default dispersions


def test_the_certificate_box_and_the_flown_convergence_check(short_mission):
    from uautopilot.campaign.certificate import Box

    spec = CampaignSpec(
        {
            "mass": parse_distribution("0.8:1.2"),
            "motor_constant": parse_distribution("normal:1,0.05"),
        }
    )
    box = campaign.campaign_box(spec)
    assert box == Box((0.8, 1.2), (1.0, 1.0), (0.85, 1.15))  # a normal law: +/- 3 sigma
    mission = load_mission(short_mission)
    assert campaign.converges(mission, (1.0, 1.0, 1.0), campaign.FlyOptions())
    # too heavy for its motors (thrust to weight 2.45 x 0.5 / 2.4 < 1): not flyable
    assert not campaign.converges(mission, (2.4, 1.0, 0.5), campaign.FlyOptions())


def test_campaign_certificate_end_to_end_is_checked_against_its_runs(
    short_mission, tmp_path, capsys
):
    """`uautopilot campaign ... --certificate`: the certified box is stated, the runs inside it
    are counted from the results file and all of them completed, and the flown boundary
    (bisection on the box's corners) is not inside the certified one (the LMI is sound)."""
    out = tmp_path / "cert.parquet"
    argv = [str(short_mission), "--runs=4", "--workers=2", "--seed=2", "--mass=0.9:1.1"]
    argv += [f"--out={out}", "--certificate", "--no-plots", "--json"]
    assert campaign.main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    cert = summary["certificate"]
    box = cert["certified_box"]
    (lo, hi) = box["mass"]
    assert lo < 1.0 < hi and box["inertia"] == [1.0, 1.0] and box["motor_constant"] == [1.0, 1.0]
    assert cert["statement"].startswith("certified stable")
    assert f"[{lo:.3f}, {hi:.3f}]" in cert["statement"]
    # the verdict against the runs, recomputed here from the results file
    table = pq.read_table(out).to_pylist()
    assert len(table) == 4
    inside = [r for r in table if lo <= r["mass_scale"] <= hi]
    assert cert["runs_inside"] == len(inside) >= 1
    assert cert["runs_outside"] == len(table) - len(inside)
    assert cert["runs_inside_completed"] == sum(r["completed"] for r in inside) == len(inside)
    # certified vs flown, side by side: the flown scale is at least the certified one
    (thetas,) = cert["scales"].values()  # one parameter varies: one row
    assert 0.0 < thetas["certified (LMI)"] <= thetas["flown (corners)"] + 0.05
    assert thetas["certified (LMI)"] <= thetas["frozen linear"] + 1e-6
    # the certificate re-checked at the box's vertices: A'PA - P negative definite
    assert cert["lyapunov_residual"] < 0.0
