"""``handwalk``: run the paper's experiments as scenarios.

    handwalk list                         the scenarios that ship with handwalk
    handwalk run SCENARIO --out DIR       simulate; write metrics.json, plots, recording.html
    handwalk bench --out DIR              benchmarks; write bench.json
    handwalk diagram SCENARIO --out F.svg the scenario's Diagram, drawn by Graphviz
    handwalk live [SCENARIO]              drive it live in the browser (keys, gamepad)
    handwalk sweep SWEEP --out DIR        run a sweep's variants on Dask; write results.csv, summary.json

SCENARIO is a YAML file or the name of a shipped scenario (``stand``).
Bad input ends with a one-line message on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from handwalk.errors import UserInputError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention
BENCH_PARTS = ("pattern", "timing", "robustness", "gaits", "guided", "sweep", "overhead")


def _resolve_scenario(arg: str) -> Path:
    from handwalk.model.robot import diagrams_dir, named_yaml

    path = named_yaml(arg, diagrams_dir())
    if path is not None:
        return path
    raise UserInputError(f"{arg}: no such scenario file or shipped scenario (see 'handwalk list')")


def _check_output_folder(out: Path) -> None:
    """Fails before any simulation if ``out`` cannot hold the results."""
    if out.exists() and not out.is_dir():
        raise UserInputError(f"{out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserInputError(f"{out}: cannot create the output folder ({exc.strerror})") from None
    if not os.access(out, os.W_OK):
        raise UserInputError(f"{out}: the output folder is not writable")


def _cmd_list(args) -> int:
    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.schema import load_scenario

    for path in sorted(diagrams_dir().glob("*.yaml")):
        s = load_scenario(path)
        print(f"{path.stem:32s} {s.description}")
    return 0


def _cmd_run(args) -> int:
    from handwalk.scenarios.schema import load_scenario, validate

    scenario = load_scenario(_resolve_scenario(args.scenario))
    if args.duration is not None:
        scenario.duration_s = args.duration
        scenario.settle_s = min(scenario.settle_s, 0.5 * args.duration)
        validate(scenario)
    out = Path(args.out)
    _check_output_folder(out)
    from handwalk import terminal
    from handwalk.scenarios.run import run_scenario  # heavy: after the input is checked

    ready_kernels(args.quiet or args.json)
    with terminal.stop_on_interrupt() as should_stop, \
            terminal.SimulationProgress(terminal.shows_progress(args.quiet or args.json)) as bar:
        result = run_scenario(scenario, out, record=not args.no_recording,
                              progress=bar.callback(scenario.name, scenario.duration_s), should_stop=should_stop)
    return _report_run(result.metrics, out, args)


def _report_run(metrics: dict, out: Path, args) -> int:
    """Prints a finished (or stopped) run: the metrics as metrics.json has
    them (``--json``), nothing (``--quiet``) or the summary table. A run
    stopped by Ctrl-C exits 130, as an interrupted command does."""
    from handwalk import terminal

    if args.json:
        print(json.dumps(metrics, indent=2))
    elif not args.quiet:
        files = [out / name for name in ("metrics.json", "hand_tracking.png", "recording.html")
                 if (out / name).exists()]
        terminal.print_summary(metrics, files, command=args.command)
    return EXIT_INTERRUPTED if metrics.get("partial") else 0


def _cmd_bench(args) -> int:
    from handwalk.bench import run_bench

    if args.repeats < 1:
        raise UserInputError(f"--repeats must be at least 1, got {args.repeats}")
    _check_output_folder(Path(args.out))
    from handwalk import terminal
    from handwalk.scenarios.run import PROGRESS_FACTORY

    ready_kernels(args.quiet)
    with terminal.SimulationProgress(terminal.shows_progress(args.quiet)) as bar:
        token = PROGRESS_FACTORY.set(bar.factory())
        try:
            result = run_bench(Path(args.out), only=args.only, repeats=args.repeats)
        finally:
            PROGRESS_FACTORY.reset(token)
    if not args.quiet and "overhead" in result:
        from handwalk.bench_overhead import overhead_report

        print(overhead_report(result["overhead"]))
    if not args.quiet:
        print(f"wrote {Path(args.out) / 'bench.json'}")
    return 0


def _cmd_diagram(args) -> int:
    from handwalk.scenarios.schema import load_scenario

    scenario = load_scenario(_resolve_scenario(args.scenario))
    out = Path(args.out)
    if args.max_depth < 1:
        raise UserInputError(f"--max-depth must be at least 1, got {args.max_depth}")
    from handwalk.scenarios import drawing

    if drawing.output_format(out) != "dot":
        drawing.find_dot()  # before the Diagram is built
    _check_output_folder(out.parent)
    drawing.draw(drawing.diagram_graphviz(scenario, max_depth=args.max_depth), out)
    if not args.quiet:
        print(f"wrote {out}")
    return 0


def _cmd_live(args) -> int:
    from handwalk.scenarios.schema import load_scenario, validate

    scenario = load_scenario(_resolve_scenario(args.scenario))
    scenario.duration_s = args.duration
    scenario.settle_s = min(scenario.settle_s, 0.5 * args.duration)
    if args.hands is not None:
        import dataclasses

        from handwalk.scenarios.schema import TeleopConfig

        base = scenario.teleop if scenario.teleop is not None else TeleopConfig()
        driven, anchor = (["l", "r"], "midpoint") if args.hands == "both" else ([args.hands], args.hands)
        scenario.teleop = dataclasses.replace(base, driven=driven, anchor=anchor, offset_m=[0.0, 0.0, 0.0])
    validate(scenario)
    if not (args.rate >= 0.0):
        raise UserInputError(f"--rate must be >= 0 (0: as fast as possible), got {args.rate}")
    if args.port is not None and not 1 <= args.port <= 65535:
        raise UserInputError(f"--port must be a TCP port number, got {args.port}")
    out = Path(args.out)
    _check_output_folder(out)
    from pydrake.geometry import Meshcat, MeshcatParams

    from handwalk import terminal
    from handwalk.scenarios.live import run_live

    ready_kernels(args.quiet or args.json)
    try:
        meshcat = Meshcat(MeshcatParams(host=args.host, port=args.port))
    except RuntimeError as exc:
        raise UserInputError(f"cannot start Meshcat on {args.host}:{args.port}: {exc}") from None
    print(f"handwalk live: open {meshcat.web_url()} (keys: W/S x, A/D y, R/F z, Q/E yaw, "
          f"P pivot, Esc stop; or a gamepad)", file=sys.stderr if args.json else sys.stdout, flush=True)
    with terminal.stop_on_interrupt() as should_stop, \
            terminal.SimulationProgress(terminal.shows_progress(args.quiet or args.json)) as bar:
        result = run_live(scenario, meshcat, out, realtime_rate=args.rate,
                          progress=bar.callback(scenario.name, scenario.duration_s), should_stop=should_stop)
    return _report_run(result.metrics, out, args)


def _cmd_sweep(args) -> int:
    from handwalk.sweep import expand, load_sweep, resolve_sweep, run_sweep

    if args.scheduler is None and args.workers < 1:
        raise UserInputError(f"--workers must be at least 1, got {args.workers}")
    spec = load_sweep(resolve_sweep(args.sweep))
    expand(spec)  # every variant validated before the output folder or a cluster
    _check_output_folder(Path(args.out))
    ready_kernels(False)  # here, once, rather than in every worker at the same time
    outcome = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                        retry_failed=args.retry_failed)
    failed = sum(r["status"] == "failed" for r in outcome.records.values())
    print(f"{len(outcome.variants)} variants: {len(outcome.ran)} run now, {len(outcome.skipped)} found, {failed} failed")
    print(f"wrote {Path(args.out) / 'results.csv'} and {Path(args.out) / 'summary.json'}")
    return 0


def _add_list(sub) -> None:
    sub.add_parser("list", help="list the shipped scenarios").set_defaults(func=_cmd_list)


def _add_run(sub) -> None:
    run = sub.add_parser("run", help="simulate a scenario")
    run.add_argument("scenario", help="scenario YAML file or shipped scenario name")
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--duration", type=float, default=None, help="override duration_s (s)")
    run.add_argument("--no-recording", action="store_true", help="skip the Meshcat recording")
    _add_output_flags(run)
    run.add_argument("--json", action="store_true", help="print the metrics as metrics.json holds them")
    run.set_defaults(func=_cmd_run)


def _add_bench(sub) -> None:
    bench = sub.add_parser("bench", help="run the benchmarks")
    bench.add_argument("--out", required=True, help="output folder")
    bench.add_argument("--only", choices=BENCH_PARTS, default=None)
    bench.add_argument("--repeats", type=int, default=3, help="timing runs per scenario (default 3)")
    _add_output_flags(bench)
    bench.set_defaults(func=_cmd_bench)


def _add_diagram(sub) -> None:
    diagram = sub.add_parser("diagram", help="draw a scenario's Diagram with Graphviz")
    diagram.add_argument("scenario", help="scenario YAML file or shipped scenario name")
    diagram.add_argument("--out", required=True, help="FILE.svg, .png, .pdf (rendered by dot) or .dot (source)")
    diagram.add_argument("--max-depth", type=int, default=1, help="levels of subsystems drawn (default 1)")
    _add_output_flags(diagram)
    diagram.set_defaults(func=_cmd_diagram)


def _add_live(sub) -> None:
    live = sub.add_parser("live", help="drive a scenario live in the browser (Meshcat keys, gamepad)")
    live.add_argument("scenario", nargs="?", default="teleop_walk",
                      help="scenario YAML file or shipped name (default teleop_walk)")
    live.add_argument("--out", default="out/live", help="where the session's run is written (default out/live)")
    live.add_argument("--duration", type=float, default=600.0, help="longest session (s of simulated time)")
    live.add_argument("--rate", type=float, default=1.0, help="target real-time rate (0: as fast as possible)")
    live.add_argument("--hands", choices=("both", "l", "r"), default=None,
                      help="the hands driven: both (at their midpoint) or one (at its palm); default the scenario's")
    live.add_argument("--host", default="localhost", help="Meshcat's interface (default localhost; '*' for all)")
    live.add_argument("--port", type=int, default=None, help="Meshcat's port (default: the first free from 7000)")
    _add_output_flags(live)
    live.add_argument("--json", action="store_true", help="print the metrics as metrics.json holds them")
    live.set_defaults(func=_cmd_live)


def _add_output_flags(parser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")


def _add_sweep(sub) -> None:
    sweep = sub.add_parser("sweep", help="run a sweep of scenario variants on Dask")
    sweep.add_argument("sweep", help="sweep YAML file or shipped sweep name")
    sweep.add_argument("--out", required=True, help="output folder (a rerun runs only what is missing)")
    sweep.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    sweep.add_argument("--scheduler", default=None, help="address of a running Dask scheduler to use instead")
    sweep.add_argument("--retry-failed", action="store_true", help="rerun the variants recorded as failed")
    sweep.set_defaults(func=_cmd_sweep)


# One function per subcommand; a new subcommand is one more entry.
SUBCOMMANDS = [_add_list, _add_run, _add_bench, _add_diagram, _add_live, _add_sweep]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="handwalk", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return p


def ready_kernels(quiet: bool) -> None:
    """Compile handwalk's kernels now if this install has not yet, saying so
    unless ``quiet``: once per install, it takes about a minute."""
    from handwalk.util import jit

    if not quiet and not jit.kernels_cached():
        print("handwalk: compiling the numeric kernels, once per install (about a minute)", file=sys.stderr)
    jit.compile_all()


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from handwalk.terminal import quiet_drake_logging

    quiet_drake_logging()
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one line
        return EXIT_BAD_INPUT if exc.code else 0
    try:
        return args.func(args)
    except UserInputError as exc:
        print(f"handwalk: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader left (``| head``): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
