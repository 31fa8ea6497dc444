"""Simulated seconds per wall second of whole flights, and recorded frames per second of their inspection,
for the demo and the 60 m mission; optionally beside an older checkout of ropescout measured in the same run.

    python benchmarks/sim_speed.py [--repeats 3] [--baseline DIR] [MISSION.yaml ...]

Each flight runs in a fresh process pinned to one core with OpenCV on one thread and the status view off.
Its speed is the simulated flight time over the wall time of the flight loop (take-off to touch-down, the
inspection excluded); the post-flight inspection is timed on its own (recorded frames / its wall time).
CPU seconds are printed too: on a shared machine they move less than wall seconds. With ``--baseline``
the old code flies the same missions, alternating with ours, and the ratios compare the two in this run.
Make a baseline with a worktree of the commit to compare with, e.g.::

    git worktree add /tmp/ropescout-base 66e7c26 && python benchmarks/sim_speed.py --baseline /tmp/ropescout-base

(the old code is imported from that folder; this script's own flight-timing child needs only the module
paths that commit 66e7c26 has). Medians are printed: these machines are shared, so say the load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_MISSIONS = [ROOT / "missions" / "demo.yaml", ROOT / "missions" / "tower-60m.yaml"]


def fly_timed(mission_path: Path, out_dir: Path) -> dict:
    """One flight in this process: simulated s, wall and CPU s of the flight loop and of the inspection, the
    outcome and the findings."""
    import cv2

    from mission.flight.executive import Flight
    from mission.host.manager import load_plugins, stage_specs
    from mission.load.loader import load_mission

    cv2.setNumThreads(1)
    pm = load_plugins()
    loaded = load_mission(mission_path, stages=stage_specs(pm), pm=pm)
    flight = Flight(loaded.mission, loaded.text, pm, out_dir / "flight", loaded.mission.sim.seed)
    post_flight = flight.ctx.post_flight
    inspection = {"wall_s": 0.0, "cpu_s": 0.0}

    def timed_post_flight() -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        post_flight()
        inspection["wall_s"] += time.perf_counter() - wall
        inspection["cpu_s"] += time.process_time() - cpu

    flight.ctx.post_flight = timed_post_flight
    wall, cpu = time.perf_counter(), time.process_time()
    result = flight.run()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    frames = sum(1 for line in (out_dir / "flight" / "detections.jsonl").read_text().splitlines() if line.strip())
    findings = sorted((rope["index"], d["kind"], round(d["from_m"], 2), round(d["to_m"], 2))
                      for rope in result.report["ropes"] for d in rope["defects"])
    return {"outcome": result.summary.outcome, "sim_s": result.summary.flight_time_s,
            "flight_wall_s": wall - inspection["wall_s"], "flight_cpu_s": cpu - inspection["cpu_s"],
            "inspection_wall_s": inspection["wall_s"], "inspection_cpu_s": inspection["cpu_s"], "frames": frames,
            "findings": findings}


def fly_in_child(mission_path: Path, code_dir: Path | None) -> dict:
    """``fly_timed`` in a fresh process on one core, with the code of ``code_dir`` (None: this checkout's)."""
    env = dict(os.environ)
    if code_dir is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(code_dir), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    command = [sys.executable, __file__, "--child", str(mission_path)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _row(name: str, runs: list[dict]) -> str:
    med = lambda key: statistics.median(r[key] for r in runs)  # noqa: E731
    speed = statistics.median(r["sim_s"] / r["flight_wall_s"] for r in runs)
    cpu_speed = statistics.median(r["sim_s"] / r["flight_cpu_s"] for r in runs)
    fps = statistics.median(r["frames"] / r["inspection_wall_s"] for r in runs)
    outcomes = ",".join(sorted({r["outcome"] for r in runs}))
    return (f"{name:<24} {outcomes:<10} {med('sim_s'):7.1f} {med('flight_wall_s'):9.2f} {speed:8.1f}x {cpu_speed:8.1f}x "
            f"{med('frames'):7.0f} {med('inspection_wall_s'):9.2f} {fps:9.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("missions", nargs="*", type=Path, default=DEFAULT_MISSIONS)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", type=Path, help="a checkout of the code to compare with (flown alternately, same run)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
        with tempfile.TemporaryDirectory() as tmp:
            print(json.dumps(fly_timed(args.missions[0], Path(tmp))))
        return
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average at the start {load:.1f} on {os.cpu_count()} cores; one core per flight, medians of {args.repeats}")
    print(f"{'mission / code':<24} {'outcome':<10} {'sim s':>7} {'flight s':>9} {'sim/wall':>9} {'sim/cpu':>9} "
          f"{'frames':>7} {'inspect s':>9} {'frames/s':>9}")
    for path in args.missions:
        runs: dict[str, list[dict]] = {"ours": [], "baseline": []}
        for repeat in range(args.repeats):
            order = [("ours", None), ("baseline", args.baseline)] if repeat % 2 == 0 else [("baseline", args.baseline), ("ours", None)]
            for name, code_dir in order:
                if name == "ours" or args.baseline is not None:
                    runs[name].append(fly_in_child(path, code_dir))
        print(_row(f"{path.stem} (ours)", runs["ours"]))
        if runs["baseline"]:
            print(_row(f"{path.stem} (baseline)", runs["baseline"]))
            ratio = statistics.median(b["flight_wall_s"] / o["flight_wall_s"] for o, b in zip(runs["ours"], runs["baseline"]))
            cpu_ratio = statistics.median(b["flight_cpu_s"] / o["flight_cpu_s"] for o, b in zip(runs["ours"], runs["baseline"]))
            inspect = statistics.median(b["inspection_wall_s"] / o["inspection_wall_s"] for o, b in zip(runs["ours"], runs["baseline"]))
            same = all(o["findings"] == runs["baseline"][0]["findings"] and o["outcome"] == runs["baseline"][0]["outcome"]
                       for o in runs["ours"])
            print(f"{'':<24} ours / baseline: flight {ratio:.2f}x faster (cpu {cpu_ratio:.2f}x), inspection {inspect:.2f}x; "
                  f"same outcome and findings: {'yes' if same else 'NO'}")
        for finding in runs["ours"][0]["findings"]:
            print(f"{'':<24} finding: rope {finding[0]} {finding[1]} {finding[2]:.2f}-{finding[3]:.2f} m")


if __name__ == "__main__":
    main()
