"""Benchmark of ``uautopilot campaign``: runs/s of whole missions on 1 and 2 Dask workers.

Flies the 20 m box mission ``--runs`` times (mass 0.9:1.1, wind 0:2 m/s) on an embedded
LocalCluster of 1 worker and then of 2 workers, chunks of ``--chunk`` runs, and prints for each
the cluster's start-up time, the wall time of the runs and runs/s (runs / (wall - start-up)),
with the single-process figure (``sim.flight.fly_mission`` of the nominal box in this process)
for comparison. Every run must complete and the two campaigns' Parquet files must hold the
same rows (runs are drawn from (seed, run), not from the worker that flies them), so a fast
wrong campaign cannot show up as a win.

The machine is shared: run it when it is quiet, and compare figures of the same session.

Run: .venv/bin/python bench/bench_campaign.py [--runs 16] [--chunk 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--chunk", type=int, default=2)
    ap.add_argument("--mission", default=str(REPO / "missions" / "box_20m.plan"))
    args = ap.parse_args()

    import pyarrow.parquet as pq

    from sim.flight import fly_mission
    from uautopilot.campaign.dispersions import CampaignSpec, parse_distribution
    from uautopilot.cli.campaign import run_campaign
    from uautopilot.cli.mission_files import load_mission

    mission = load_mission(args.mission)
    t0 = time.perf_counter()
    fly_mission(mission)
    one = time.perf_counter() - t0
    print(f"in process, one nominal flight: {one:.2f} s ({1 / one:.3f} runs/s)")
    spec = CampaignSpec(
        {"mass": parse_distribution("0.9:1.1"), "wind": parse_distribution("0:2")}, seed=1
    )
    tables = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}.parquet"
            o = run_campaign(
                mission, spec, args.runs, out, meta={}, workers=workers, chunk=args.chunk
            )
            table = pq.read_table(out).sort_by("run").drop(["wall_s"])
            assert table.num_rows == args.runs and all(table.column("completed").to_pylist())
            tables.append(table)
            fly_s = o.wall_s - o.startup_s
            print(
                f"{workers} worker(s): start-up {o.startup_s:.1f} s, {args.runs} runs in "
                f"{fly_s:.1f} s: {args.runs / fly_s:.3f} runs/s"
            )
    assert tables[0].equals(tables[1]), "1 and 2 workers flew different runs"
    print("1 and 2 workers: identical result rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
