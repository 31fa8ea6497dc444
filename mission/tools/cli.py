"""The ``ropescout`` command line: run, validate, tree, inspect, plugins, schema, new.

Anything a user can get wrong ends in one clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

import pluggy
import py_trees

from mission import __version__
from mission.tree.compiler import preview_tree
from mission.flight.executive import EXIT_COMPLETE, EXIT_INCOMPLETE, Flight, inspect_and_report, new_flight_dir
from mission.record.records import FlightFolderError
from mission.record.recording import FlightRecording
from mission.load.loader import LoadedMission, MissionError, load_mission, load_mission_text
from mission.host.manager import (
    BLOCK_ENV,
    LOAD_ENV,
    TRACE_ENV,
    PluginError,
    drone_backends,
    load_plugins,
    plugin_listing,
    skipped_plugins,
    stage_specs,
)
from mission.host.pipeline import Pipeline
from mission.flight.status import StatusView

EXIT_BAD_INPUT = 2
TRACE_HELP = f"log every plugin hook call and its time to stderr (or set {TRACE_ENV}=1)"


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ropescout", description="Fly and inspect elevator hoist ropes with a drone.")
    parser.add_argument("--version", action="version", version=f"ropescout {__version__}")
    parser.add_argument("--trace-plugins", action="store_true", help=TRACE_HELP)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="fly a mission and write its flight folder and report")
    run.add_argument("mission", type=Path, metavar="MISSION.yaml")
    run.add_argument("--out", type=Path, help="folder for the flight folder (default: the mission's output.dir)")
    run.add_argument("--seed", type=int, help="simulator seed (default: the mission's sim.seed)")
    run.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="override a mission value")
    run.add_argument("--realtime", action="store_true", help="pace a simulated flight to the wall clock")
    run.add_argument("--quiet", action="store_true", help="print only the outcome")

    validate = commands.add_parser("validate", help="check a mission file; FILE:LINE:COL lines on error")
    validate.add_argument("mission", type=Path, metavar="MISSION.yaml")

    tree = commands.add_parser("tree", help="print the compiled behaviour tree without flying")
    tree.add_argument("mission", type=Path, metavar="MISSION.yaml")

    inspect = commands.add_parser("inspect", help="re-run post-flight inspection on a recorded flight")
    inspect.add_argument("flight_dir", type=Path, metavar="FLIGHT_DIR")
    inspect.add_argument("--out", type=Path, help="where to write the report (default: the flight folder)")

    campaign = commands.add_parser("campaign", help="fly many randomised seeds of a mission in the simulator and sum them up")
    from mission.sim.campaign_command import add_arguments as add_campaign_arguments  # the sim plugin's command

    add_campaign_arguments(campaign)

    plugins = commands.add_parser("plugins", help="list installed plugins and the hooks they implement")
    plugins.add_argument("--json", action="store_true", help="print a JSON list of {name, version, source, hooks}")

    commands.add_parser("schema", help="print the JSON Schema of the mission file")

    new = commands.add_parser("new", help="answer a few questions and get a mission file")
    new.add_argument("out", type=Path, nargs="?", metavar="OUT.yaml", help="where to write it (default: print it)")
    dataset = commands.add_parser("dataset", help="export labelled frames from the simulator")
    dataset.add_argument("mission", type=Path, metavar="MISSION.yaml", help="gives the camera, the ropes' lay and the shaft")
    dataset.add_argument("--out", type=Path, required=True, help="new folder for the images, labels.jsonl and camera.json")
    dataset.add_argument("--frames", type=int, default=500, help="how many frames (default 500)")
    dataset.add_argument("--seed", type=int, help="sweep seed (default: the mission's sim.seed)")
    dataset.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="override a mission value")

    evaluate = commands.add_parser("eval", help="score perception against labelled frames (labels.jsonl)")
    evaluate.add_argument("frames_dir", type=Path, metavar="FRAMES_DIR")
    evaluate.add_argument("--pipeline", metavar="NAME", help="plugin set for every job (default: 'default' if installed, else 'paper')")
    evaluate.add_argument("--mission", type=Path, metavar="MISSION.yaml", help="take the pipeline and its options from this mission")
    evaluate.add_argument("--undersize-pct", type=float, default=6.0, help="diameter loss that counts as under-size (default 6)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object instead of the table")

    calibrate = commands.add_parser("calibrate", help="fit the paper's distance model to labelled frames")
    calibrate.add_argument("frames_dir", type=Path, metavar="FRAMES_DIR")
    calibrate.add_argument("--pipeline", metavar="NAME", default="paper", help="plugin set whose recognition finds the ropes (default paper)")
    for command in commands.choices.values():  # the global flag is accepted after the command too
        command.add_argument("--trace-plugins", action="store_true", default=argparse.SUPPRESS, help=TRACE_HELP)
    return parser


def load_for(pm: pluggy.PluginManager, path: Path, overrides: Sequence[str] = ()) -> LoadedMission:
    return load_mission(path, stages=stage_specs(pm), pm=pm, overrides=list(overrides))


def cmd_run(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    overrides = list(args.set) + ([f"sim.seed={args.seed}"] if args.seed is not None else [])
    loaded = load_for(pm, args.mission, overrides)
    mission = loaded.mission
    out_dir = args.out if args.out is not None else Path(mission.output.dir)
    flight_dir = new_flight_dir(out_dir, mission.mission, mission.sim.seed)
    status = StatusView(quiet=args.quiet)
    result = Flight(mission, loaded.flown_text, pm, flight_dir, mission.sim.seed, realtime=args.realtime, status=status).run()
    coverage = result.report.get("coverage", {})
    print(
        f"{result.summary.outcome}: {result.summary.landing_reason}; landed={result.summary.landed}, "
        f"battery {result.summary.battery_at_landing_pct:.1f}%, flight {result.summary.flight_time_s:.0f} s, "
        f"coverage {100 * coverage.get('fraction', 0):.0f}%\nreport: {result.flight_dir / 'report.html'}"
    )
    return result.exit_code


def cmd_validate(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    loaded = load_for(pm, args.mission)
    print(f"{args.mission}: ok ({len(loaded.mission.stages)} stages, {loaded.mission.ropes.count} ropes)")
    return EXIT_COMPLETE


def cmd_tree(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    root = preview_tree(load_for(pm, args.mission).mission, pm)
    print(py_trees.display.unicode_tree(root))
    return EXIT_COMPLETE


def cmd_inspect(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    recording = FlightRecording.open(args.flight_dir)
    mission = load_mission_text(recording.mission_text, args.flight_dir / "mission.yaml", stages=stage_specs(pm), pm=pm).mission
    out_dir = args.out or args.flight_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    report = inspect_and_report(args.flight_dir, out_dir, mission, Pipeline.from_mission(pm, mission))
    print(f"{report['outcome']}: {len(report['ropes'])} ropes; report: {out_dir / 'report.html'}")
    return EXIT_COMPLETE


def cmd_campaign(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.sim.campaign import campaign_exit_code, table_text
    from mission.sim.campaign_command import CampaignUsageError, check_arguments, run_campaign

    try:
        check_arguments(args)
        loaded = load_for(pm, args.mission)
        if not drone_backends(pm)[loaded.mission.drone.backend].simulated:
            raise UsageError(f"drone.backend {loaded.mission.drone.backend!r} is not simulated; a campaign flies only the simulator")
        flights_dir = args.flights if args.flights is not None else Path(loaded.mission.output.dir)
        campaign = run_campaign(args, args.mission, loaded, pm, flights_dir)
    except CampaignUsageError as exc:
        raise UsageError(str(exc)) from exc
    if args.json:
        print(json.dumps(campaign.summary))
    else:
        print(f"{table_text(campaign.summary, campaign.scores, args.mission)}\nflights: {campaign.campaign_dir}\n"
              f"results: {campaign.results_path}")
    if campaign.stopped_by is not None:
        print(f"ropescout: campaign stopped by {campaign.stopped_by} after {len(campaign.scores)} of {args.seeds} flights; "
              f"fly the rest with --resume --out {campaign.results_path}", file=sys.stderr)
        return EXIT_INCOMPLETE
    return campaign_exit_code(campaign.scores)


def cmd_plugins(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    listing = plugin_listing(pm)
    if args.json:
        print(json.dumps(listing, indent=2))
        return EXIT_COMPLETE
    for entry in listing:
        print(f"{entry['name']} {entry['version']} ({entry['source']})\n    hooks: {', '.join(entry['hooks'])}")
    skipped = skipped_plugins(pm)
    if skipped:
        print(f"not loaded ({LOAD_ENV}, {BLOCK_ENV}): {', '.join(skipped)}")
    return EXIT_COMPLETE


def cmd_schema(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.load.schema import mission_json_schema

    print(json.dumps(mission_json_schema(stage_specs(pm)), indent=2))
    return EXIT_COMPLETE


def cmd_new(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.tools.new_mission import new_mission

    if args.out is not None and args.out.exists():
        raise UsageError(f"{args.out}: already exists; choose another name")
    text = new_mission(lambda question, default: input(f"{question} [{default}]: ").strip() or default)
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"wrote {args.out}; fly it with: ropescout run {args.out}")
    return EXIT_COMPLETE


def cmd_dataset(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.sim.dataset import write_dataset

    if args.frames < 1:
        raise UsageError(f"--frames must be at least 1, not {args.frames}")
    mission = load_for(pm, args.mission, args.set).mission
    seed = mission.sim.seed if args.seed is None else args.seed
    count = write_dataset(mission, args.out, args.frames, seed)
    camera = mission.drone.camera
    print(f"wrote {count} labelled frames ({camera.width_px}x{camera.height_px}, seed {seed}) to {args.out}")
    return EXIT_COMPLETE


def cmd_eval(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.tools.labelled_frames import FramesFolderError
    from mission.tools.evaluation import default_set_name, evaluate_with_counts, format_table, pipeline_for_set

    if not 0 < args.undersize_pct <= 50:
        raise UsageError(f"--undersize-pct must be in (0, 50], not {args.undersize_pct}")
    base = load_for(pm, args.mission).mission if args.mission is not None else None
    if base is not None and args.pipeline is None:
        pipeline = Pipeline.from_mission(pm, base)
    else:
        pipeline = pipeline_for_set(pm, args.pipeline or default_set_name(pm), base)
    try:
        evaluation = evaluate_with_counts(args.frames_dir, pipeline, args.undersize_pct)
    except FramesFolderError as exc:
        raise UsageError(str(exc)) from exc
    print(json.dumps(evaluation.figures, indent=2) if args.json else format_table(evaluation))
    return EXIT_COMPLETE


def cmd_calibrate(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from plugins.paper.calibrate import CalibrationError, calibrate, format_fit
    from mission.tools.labelled_frames import FramesFolderError
    from mission.tools.evaluation import pipeline_for_set

    try:
        fit = calibrate(args.frames_dir, pipeline_for_set(pm, args.pipeline))
    except (FramesFolderError, CalibrationError) as exc:
        raise UsageError(str(exc)) from exc
    print(format_fit(fit), end="")
    return EXIT_COMPLETE


COMMANDS = {
    "run": cmd_run, "validate": cmd_validate, "tree": cmd_tree, "inspect": cmd_inspect, "campaign": cmd_campaign,
    "plugins": cmd_plugins, "schema": cmd_schema, "new": cmd_new,
    "dataset": cmd_dataset, "eval": cmd_eval, "calibrate": cmd_calibrate,
}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        pm = load_plugins(trace=args.trace_plugins)
        return COMMANDS[args.command](args, pm)
    except MissionError as exc:
        print(str(exc), file=sys.stderr)
    except (PluginError, FlightFolderError, UsageError, FileExistsError) as exc:
        print(f"ropescout: {exc}", file=sys.stderr)
    except ConnectionError as exc:
        print(f"ropescout: the drone did not connect: {exc}", file=sys.stderr)
    except (EOFError, KeyboardInterrupt):
        print("ropescout: interrupted", file=sys.stderr)
    return EXIT_BAD_INPUT
