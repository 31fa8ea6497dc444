"""Simulated seconds per wall second of whole flights, and recorded frames per second of their inspection,
for the demo and the 60 m mission; optionally beside an older checkout of ropescout measured in the same run.

    python benchmarks/sim_speed.py [--repeats 3] [--baseline DIR] [MISSION.yaml ...]

Each flight runs as ``python -m mission run MISSION --quiet`` in a fresh process pinned to one core, and its
recorded folder is then inspected again with ``python -m mission inspect``: the flight loop's time is the run's
less that inspection's, and the inspection's speed is recorded frames / its wall time. Going through the command
line keeps the benchmark working on any version of the code.
CPU seconds are printed too: on a shared machine they move less than wall seconds. With ``--baseline``
the old code flies the same missions, alternating with ours, and the ratios compare the two in this run.
Make a baseline with a worktree of the commit to compare with, e.g.::

    git worktree add /tmp/ropescout-base 66e7c26 && python benchmarks/sim_speed.py --baseline /tmp/ropescout-base

(each child runs in its own checkout's folder, since ``python -m`` imports from the working folder before
PYTHONPATH: run from a checkout, the old code would otherwise be that checkout's). Medians are printed: these
machines are shared, so say the load.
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


def timed(command: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    """Run ``command`` in ``cwd`` pinned to one core; (wall s, CPU s of the process and its children)."""
    core = sorted(os.sched_getaffinity(0))[-1] if hasattr(os, "sched_getaffinity") else None
    pin = (lambda: os.sched_setaffinity(0, {core})) if core is not None else None
    start = time.perf_counter()
    child = subprocess.Popen(command, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=pin)
    _pid, status, usage = os.wait4(child.pid, 0)
    wall_s = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) not in (0, 3):
        raise RuntimeError(f"{' '.join(command)} failed: {child.stderr.read().decode() if child.stderr else ''}")
    return wall_s, usage.ru_utime + usage.ru_stime


def fly_in_child(mission_path: Path, code_dir: Path | None) -> dict:
    """One flight through the command line in a fresh process on one core, with the code of ``code_dir`` (None:
    this checkout's), then its inspection again on its own: simulated s, wall and CPU s of the flight loop and of
    the inspection, the outcome and the findings. The command line is the contract both versions keep."""
    env = dict(os.environ, OPENCV_FOR_THREADS_NUM="1")
    code_dir = (code_dir or ROOT).resolve()
    env["PYTHONPATH"] = os.pathsep.join([str(code_dir), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    with tempfile.TemporaryDirectory() as tmp:
        run_wall_s, run_cpu_s = timed([sys.executable, "-m", "mission", "run", str(mission_path.resolve()), "--out", tmp, "--quiet"], env, code_dir)
        (flight_dir,) = [p for p in Path(tmp).iterdir() if p.is_dir()]
        inspect_wall_s, inspect_cpu_s = timed([sys.executable, "-m", "mission", "inspect", str(flight_dir), "--out", f"{tmp}/again"], env, code_dir)
        report = json.loads((flight_dir / "report.json").read_text())
        frames = sum(1 for line in (flight_dir / "detections.jsonl").read_text().splitlines() if line.strip())
    findings = sorted((rope["index"], d["kind"], round(d["from_m"], 2), round(d["to_m"], 2))
                      for rope in report["ropes"] for d in rope["defects"])
    return {"outcome": report["outcome"], "sim_s": report["flight_time_s"],
            "flight_wall_s": run_wall_s - inspect_wall_s, "flight_cpu_s": run_cpu_s - inspect_cpu_s,
            "inspection_wall_s": inspect_wall_s, "inspection_cpu_s": inspect_cpu_s, "frames": frames, "findings": findings}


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
    args = parser.parse_args()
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
