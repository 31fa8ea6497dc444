"""Simulated seconds per wall second of whole flights, for the demo and the 60 m mission.

    python benchmarks/sim_speed.py [--repeats 3] [MISSION.yaml ...]

Each mission is flown ``--repeats`` times in-process with the status view off. The flight's speed
is its simulated flight time over the wall time of the flight loop (take-off to touch-down); the
post-flight inspection is timed on its own. Medians are printed: these machines are shared.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mission.flight.executive import Flight
from mission.load.loader import load_mission
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import load_plugins

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_MISSIONS = [ROOT / "missions" / "demo.yaml", ROOT / "missions" / "tower-60m.yaml"]


def fly_timed(path: Path, out_dir: Path) -> tuple[float, float, float, str]:
    """(simulated flight s, wall s of the flight loop, wall s of the inspection, outcome) of one flight."""
    pm = load_plugins()
    loaded = load_mission(path, plugin_catalogue(pm))
    flight = Flight(loaded.mission, loaded.text, pm, out_dir / "flight")
    post_flight = flight.ctx.post_flight
    inspection_wall_s = 0.0

    def timed_post_flight() -> None:
        nonlocal inspection_wall_s
        start = time.perf_counter()
        post_flight()
        inspection_wall_s += time.perf_counter() - start

    flight.ctx.post_flight = timed_post_flight
    start = time.perf_counter()
    result = flight.run()
    total_wall_s = time.perf_counter() - start
    return result.summary.flight_time_s, total_wall_s - inspection_wall_s, inspection_wall_s, result.summary.outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("missions", nargs="*", type=Path, default=DEFAULT_MISSIONS)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'mission':<18} {'outcome':<10} {'sim s':>7} {'flight wall s':>14} {'sim/wall':>9} {'inspect wall s':>15}")
    for path in args.missions:
        runs = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                runs.append(fly_timed(path, Path(tmp)))
        sim_s = statistics.median(r[0] for r in runs)
        wall_s = statistics.median(r[1] for r in runs)
        ratio = statistics.median(r[0] / r[1] for r in runs)
        inspect_s = statistics.median(r[2] for r in runs)
        outcomes = ",".join(sorted({r[3] for r in runs}))
        print(f"{path.stem:<18} {outcomes:<10} {sim_s:7.1f} {wall_s:14.2f} {ratio:8.1f}x {inspect_s:15.2f}")


if __name__ == "__main__":
    main()
