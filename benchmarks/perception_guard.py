"""What the perception guard costs per frame: a flight's perception with the guard less the same calls without it,
optionally beside an older checkout of ropescout measured in the same run (the old guard started a thread per frame).

    python benchmarks/perception_guard.py [--frames 2000] [--repeats 7] [--baseline DIR]

The plugins answer at once (one rope, one range), so what is left is the guard: the hand-off to its worker
thread and back. Each repeat runs in a fresh process pinned to one core, ours and the baseline alternating;
medians over the repeats are printed, of wall and CPU time (all threads) per frame. Make a baseline with a copy
of the commit to compare with, e.g.::

    mkdir /tmp/base && git archive 024116b | tar -x -C /tmp/base && python benchmarks/perception_guard.py --baseline /tmp/base
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


class InstantPlugins:
    """Recognition and distance plugins that answer at once: one rope at the image centre, 25 cm away."""

    def find_ropes(self, frame, telemetry):  # type: ignore[no-untyped-def]
        from mission.types import RopeDetection
        return [RopeDetection(160, 156, 164, 0.9, (156, 0, 8, 240))]

    def distance_cm(self, frame, detection, telemetry):  # type: ignore[no-untyped-def]
        return 25.0


def measure(frames: int) -> dict[str, float]:
    """In this process (with whichever ``mission`` is on the path): microseconds per frame, bare and guarded."""
    from mission.clock import SimClock
    from mission.flight.perception import GuardedPerception, PerceptionStep
    from mission.load.mission_file import Mission
    from mission.types import CameraIntrinsics, Frame

    mission = Mission.model_validate({"mission": "bench", "building": {"rope_length_m": 3}, "stages": [{"name": "takeoff"}],
                                      "ropes": {"count": 1}})
    images = [Frame(np.zeros((240, 320, 3), np.uint8), seq / 18, seq, CameraIntrinsics.ardrone_front()) for seq in range(frames)]
    step = PerceptionStep(mission, InstantPlugins())
    simulated = {"clock": SimClock(), "wall_backstop_s": 60.0}  # as a simulated flight builds it, where the guard has them
    accepted = inspect.signature(GuardedPerception).parameters
    guard = GuardedPerception(step, 0.5, lambda what: None, **{k: v for k, v in simulated.items() if k in accepted})

    def timed(call) -> tuple[float, float]:  # type: ignore[no-untyped-def]
        wall, cpu = time.perf_counter(), time.process_time()
        for frame in images:
            call(frame, None)
        return (time.perf_counter() - wall) / frames * 1e6, (time.process_time() - cpu) / frames * 1e6

    timed(guard)  # warm up (the worker thread starts at the first call)
    bare_wall, bare_cpu = timed(step.analyse)
    guarded_wall, guarded_cpu = timed(guard)
    return {"bare_wall_us": bare_wall, "bare_cpu_us": bare_cpu,
            "guard_wall_us": guarded_wall - bare_wall, "guard_cpu_us": guarded_cpu - bare_cpu}


def in_child(frames: int, code_dir: Path | None) -> dict[str, float]:
    """``measure`` in a fresh process pinned to one core, importing ``mission`` from ``code_dir`` (None: this checkout)."""
    env = dict(os.environ, PYTHONPATH=str(code_dir or ROOT))
    core = sorted(os.sched_getaffinity(0))[-1] if hasattr(os, "sched_getaffinity") else None
    pin = (lambda: os.sched_setaffinity(0, {core})) if core is not None else None
    out = subprocess.run([sys.executable, __file__, "--child", "--frames", str(frames)], env=env, capture_output=True,
                         text=True, check=True, preexec_fn=pin)
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--baseline", type=Path, help="a checkout of older ropescout code to measure beside ours")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.frames)))
        return
    codes = {"ours": None, **({"baseline": args.baseline} if args.baseline else {})}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in codes}
    for _ in range(args.repeats):
        for name, code_dir in codes.items():
            runs[name].append(in_child(args.frames, code_dir))
    print(f"load average {os.getloadavg()[0]:.1f}; {args.frames} frames x {args.repeats} repeats; medians, us per frame")
    print(f"{'':10} {'guard wall':>11} {'guard CPU':>10} {'bare wall':>10} {'bare CPU':>9}")
    medians = {name: {key: statistics.median(run[key] for run in rs) for key in rs[0]} for name, rs in runs.items()}
    for name, m in medians.items():
        print(f"{name:10} {m['guard_wall_us']:11.1f} {m['guard_cpu_us']:10.1f} {m['bare_wall_us']:10.1f} {m['bare_cpu_us']:9.1f}")
    if "baseline" in medians:
        ours, base = medians["ours"], medians["baseline"]
        print(f"baseline / ours: guard wall {base['guard_wall_us'] / ours['guard_wall_us']:.2f}x, "
              f"guard CPU {base['guard_cpu_us'] / ours['guard_cpu_us']:.2f}x")


if __name__ == "__main__":
    main()
