"""The ``ropescout`` command line: run, validate, tree, inspect, plugins, schema, new, eval, and the
subcommands plugins add (``ropescout_cli_commands``: the simulator's ``dataset`` and ``campaign``, the paper
set's ``calibrate``).

Anything a user can get wrong ends in one clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Sequence

import pluggy
import py_trees

from mission import __version__
from mission.clock import SimClock
from mission.flight.executive import EXIT_COMPLETE, Flight, new_flight_dir, plugin_versions
from mission.flight.status import ProgressBar, StatusView, annotated_tree, first_sentence
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import (
    BLOCK_ENV, LOAD_ENV, TRACE_ENV, PluginError, contributed_commands, drone_backends, load_plugins, options_models, plugin_listing,
    skipped_plugins, stage_specs,
)
from mission.host.pipeline import Pipeline
from mission.load.loader import LoadedMission, MissionError, load_mission, load_mission_text
from mission.load.mission_file import Mission
from mission.post_flight import inspect_and_report
from mission.post_flight.report import REPORT_HTML, PdfUnavailable, RecordFacts, started_at_of, write_pdf
from mission.record.recording import FlightRecording
from mission.record.records import FlightFolderError
from mission.stages import StageSpec
from mission.subcommands import CliCommand, UsageError
from mission.tools.labelled_frames import FramesFolderError
from mission.tools.preflight import preflight_notes
from mission.tree.compiler import preview_tree
from mission.tree.context import FlightContext

EXIT_BAD_INPUT = 2
TREE_WIDTH = 110
"""Columns of ``ropescout tree`` into a file or a pipe."""
EXIT_CLOSED_PIPE = 128 + 13
"""What a shell reports for a Unix tool that SIGPIPE ended (``yes | head``)."""
TRACE_HELP = f"log every plugin hook call and its time to stderr (or set {TRACE_ENV}=1)"


def build_parser(plugin_commands: dict[str, CliCommand]) -> argparse.ArgumentParser:
    """The parser of every built-in subcommand and of ``plugin_commands``."""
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
    run.add_argument("--full-tree", action="store_true", help="show the whole tree while flying, not the compact view")
    run.add_argument("--pdf", action="store_true", help="also write report.pdf (needs ropescout[pdf])")

    validate = commands.add_parser("validate", help="check a mission file; FILE:LINE:COL lines on error")
    validate.add_argument("mission", type=Path, metavar="MISSION.yaml")

    tree = commands.add_parser("tree", help="print the compiled behaviour tree without flying")
    tree.add_argument("mission", type=Path, metavar="MISSION.yaml")

    inspect = commands.add_parser("inspect", help="re-run post-flight inspection on a recorded flight")
    inspect.add_argument("flight_dir", type=Path, metavar="FLIGHT_DIR")
    inspect.add_argument("--out", type=Path, help="where to write the report (default: the flight folder)")
    inspect.add_argument("--pdf", action="store_true", help="also write report.pdf (needs ropescout[pdf])")

    history = commands.add_parser("history", help="the inspections of each lift in a folder of flights, rope by rope")
    history.add_argument("folder", type=Path, metavar="DIR", help="a folder of flight folders (searched below, too)")

    plugins = commands.add_parser("plugins", help="list installed plugins and the hooks they implement")
    plugins.add_argument("--json", action="store_true", help="print a JSON list of {name, version, source, hooks}")

    commands.add_parser("schema", help="print the JSON Schema of the mission file")

    new = commands.add_parser("new", help="answer a few questions and get a mission file")
    new.add_argument("out", type=Path, nargs="?", metavar="OUT.yaml", help="where to write it (default: print it)")
    evaluate = commands.add_parser("eval", help="score perception against labelled frames (labels.jsonl)")
    evaluate.add_argument("frames_dir", type=Path, metavar="FRAMES_DIR")
    evaluate.add_argument("--pipeline", metavar="NAME", help="plugin set for every job (default: 'default' if installed, else 'paper')")
    evaluate.add_argument("--mission", type=Path, metavar="MISSION.yaml", help="take the pipeline and its options from this mission")
    evaluate.add_argument("--undersize-pct", type=float, default=6.0, help="diameter loss that counts as under-size (default 6)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object instead of the table")

    for plugin_command in plugin_commands.values():
        plugin_command.add_arguments(commands.add_parser(plugin_command.name, help=plugin_command.help))
    for command in commands.choices.values():  # the global flag is accepted after the command too
        command.add_argument("--trace-plugins", action="store_true", default=argparse.SUPPRESS, help=TRACE_HELP)
    return parser


def load_for(pm: pluggy.PluginManager, path: Path, overrides: Sequence[str] = ()) -> LoadedMission:
    """A mission file checked against the installed plugins, with ``--set`` overrides (raises ``MissionError``)."""
    return load_mission(path, plugin_catalogue(pm), overrides=list(overrides))


def cmd_run(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    overrides = list(args.set) + ([f"sim.seed={args.seed}"] if args.seed is not None else [])
    loaded = load_for(pm, args.mission, overrides)
    mission = loaded.mission
    out_dir = args.out if args.out is not None else Path(mission.output.dir)
    flight_dir = new_flight_dir(out_dir, mission.mission, "" if args.seed is None else f"seed{args.seed}")
    if args.pdf:
        pdf_available()
    for note in preflight_notes(mission, Pipeline.from_mission(pm, mission).trust()):
        print(note, file=sys.stderr)
    status = StatusView(quiet=args.quiet, full_tree=args.full_tree)
    result = Flight(mission, loaded.flown_text, pm, flight_dir, realtime=args.realtime, status=status).run()
    coverage = result.report.get("coverage", {})
    headline = result.report.get("headline")
    print(
        f"{result.summary.outcome}: {result.summary.landing_reason}; landed={result.summary.landed}, "
        f"battery {result.summary.battery_at_landing_pct:.1f}%, flight {result.summary.flight_time_s:.0f} s, "
        f"coverage {100 * coverage.get('fraction', 0):.0f}%"
        + (f"\n{headline}" if headline else "")
        + f"\nreport: {result.flight_dir / 'report.html'}"
    )
    if args.pdf and (result.flight_dir / REPORT_HTML).exists():
        print(f"pdf: {write_pdf(result.flight_dir)}")
    return result.exit_code


def pdf_available() -> None:
    """Refuse ``--pdf`` before any work when the PDF library is missing."""
    try:
        import weasyprint  # noqa: F401
    except ImportError:
        raise UsageError("--pdf needs WeasyPrint: pip install 'ropescout[pdf]'") from None


def cmd_validate(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    loaded = load_for(pm, args.mission)
    print(f"{args.mission}: ok ({len(loaded.mission.stages)} stages, {loaded.mission.ropes.count} ropes)")
    for note in preflight_notes(loaded.mission, Pipeline.from_mission(pm, loaded.mission).trust()):
        print(note)
    return EXIT_COMPLETE


def cmd_tree(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    mission = load_for(pm, args.mission).mission
    root = preview_tree(mission, stage_specs(pm))
    width = shutil.get_terminal_size().columns - 1 if sys.stdout.isatty() else TREE_WIDTH
    print(annotated_tree(root, stage_notes(root, mission, stage_specs(pm)), width))
    return EXIT_COMPLETE


def stage_notes(root: py_trees.behaviour.Behaviour, mission: Mission, specs: dict[str, StageSpec]) -> dict[int, str]:
    """For each stage of the mission, the node it became (by id): its stage name, description and parameters.

    Each stage is built once more on its own for its node's name, and matched to the first node of that
    name in tree order not matched yet.
    """
    ctx = FlightContext(mission, SimClock())
    nodes = list(root.iterate())
    notes: dict[int, str] = {}
    for stage in mission.stages:
        spec = specs[stage.name]
        params = spec.params_model.model_validate(stage.params)
        name = spec.build(ctx, params).name
        node = next((n for n in nodes if n.name == name and id(n) not in notes), None)
        if node is not None:
            values = ", ".join(f"{key}={value}" for key, value in params.model_dump().items())
            notes[id(node)] = f"stage {stage.name}: {first_sentence(spec.description)}" + (f" ({values})" if values else "")
    return notes


def cmd_inspect(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    if args.pdf:
        pdf_available()
    recording = FlightRecording.open(args.flight_dir)
    mission = load_mission_text(recording.mission_text, args.flight_dir / "mission.yaml", plugin_catalogue(pm)).mission
    out_dir = args.out or args.flight_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    backends = drone_backends(pm)
    simulated = mission.drone.backend in backends and backends[mission.drone.backend].simulated
    facts = RecordFacts(started_at_of(args.flight_dir), simulated, plugin_versions(pm))
    progress = ProgressBar("inspecting", len(recording.records), "frames")
    report = inspect_and_report(
        args.flight_dir, out_dir, mission, Pipeline.from_mission(pm, mission), facts, progress.update, args.flight_dir.parent
    )
    progress.close()
    print(f"{report['outcome']}: {report['headline']}\nreport: {out_dir / REPORT_HTML}")
    if args.pdf:
        print(f"pdf: {write_pdf(out_dir)}")
    return EXIT_COMPLETE


def cmd_history(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.post_flight.history import history_table

    if not args.folder.is_dir():
        raise UsageError(f"{args.folder}: not a folder")
    print(history_table(args.folder))
    return EXIT_COMPLETE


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

    print(json.dumps(mission_json_schema(stage_specs(pm), options_models(pm)), indent=2))
    return EXIT_COMPLETE


def cmd_new(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.tools.new_mission import new_mission

    if args.out is not None and args.out.exists():
        raise UsageError(f"{args.out}: already exists; choose another name")
    text = new_mission(ask_on_stderr)
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"wrote {args.out}; fly it with: ropescout run {args.out}")
    return EXIT_COMPLETE


def ask_on_stderr(question: str, default: str) -> str:
    """Ask on stderr and read the answer from stdin, so that ``ropescout new > lift.yaml`` keeps only the file."""
    sys.stderr.write(f"{question} [{default}]: ")
    sys.stderr.flush()
    line = sys.stdin.readline()
    if not line:
        raise EOFError
    return line.strip() or default


def cmd_eval(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    from mission.tools.evaluation import default_set_name, evaluate_with_counts, format_table, pipeline_for_set

    if not 0 < args.undersize_pct <= 50:
        raise UsageError(f"--undersize-pct must be in (0, 50], not {args.undersize_pct}")
    base = load_for(pm, args.mission).mission if args.mission is not None else None
    if base is not None and args.pipeline is None:
        pipeline = Pipeline.from_mission(pm, base)
    else:
        pipeline = pipeline_for_set(pm, args.pipeline or default_set_name(), base)
    evaluation = evaluate_with_counts(args.frames_dir, pipeline, args.undersize_pct)
    print(json.dumps(evaluation.figures, indent=2) if args.json else format_table(evaluation))
    return EXIT_COMPLETE


COMMANDS = {
    "run": cmd_run, "validate": cmd_validate, "tree": cmd_tree, "inspect": cmd_inspect, "plugins": cmd_plugins,
    "schema": cmd_schema, "new": cmd_new, "history": cmd_history, "eval": cmd_eval,
}


def closed_pipe() -> int:
    """The reader of stdout went away (``ropescout schema | head``): end quietly, as Unix tools do.

    stdout is pointed at /dev/null so that the interpreter's last flush at exit cannot complain either.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return EXIT_CLOSED_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``ropescout`` command; its exit code (2 for anything a user can get wrong)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        pm = load_plugins(trace="--trace-plugins" in argv)
        plugin_commands = plugin_cli_commands(pm)
        args = build_parser(plugin_commands).parse_args(argv)
        run = plugin_commands[args.command].run if args.command in plugin_commands else COMMANDS[args.command]
        return run(args, pm)
    except MissionError as exc:
        print(str(exc), file=sys.stderr)
    except (PluginError, FlightFolderError, FramesFolderError, UsageError, FileExistsError, PdfUnavailable) as exc:
        print(f"ropescout: {exc}", file=sys.stderr)
    except BrokenPipeError:
        return closed_pipe()
    except ConnectionError as exc:
        print(f"ropescout: the drone did not connect: {exc}", file=sys.stderr)
    except (EOFError, KeyboardInterrupt):
        print("ropescout: interrupted", file=sys.stderr)
    return EXIT_BAD_INPUT


def plugin_cli_commands(pm: pluggy.PluginManager) -> dict[str, CliCommand]:
    """The subcommands plugins add, by name; one that is not a ``CliCommand`` or takes a built-in's name is an error."""
    found: dict[str, CliCommand] = {}
    for plugin, command in contributed_commands(pm):
        if not isinstance(command, CliCommand):
            raise PluginError(f"plugin {plugin!r}: ropescout_cli_commands returned {command!r}, not a mission.api.CliCommand")
        if command.name in COMMANDS or command.name in found:
            raise PluginError(f"plugin {plugin!r}: the command {command.name!r} is already a ropescout command")
        found[command.name] = command
    return found
