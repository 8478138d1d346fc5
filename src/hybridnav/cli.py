"""The ``hybridnav`` command: thin commands over the library (CONTRACT §3).

Exit codes: 0 done; 1 internal error (traceback only with ``--debug``); 2 bad input; 3 the run
could not go on (outputs complete up to that time); 4 a requested check failed; 130 interrupted
(SIGINT or SIGTERM: one line on stderr, outputs left as they were or complete).
"""

from __future__ import annotations

import contextlib
import functools
import gc
import os
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from hybridnav import __version__
from hybridnav.errors import CheckFailed, DependencyNotInstalled, HybridnavError, NumericalError, ScenarioError

__all__ = ["main", "cli"]

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_CHECK_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


def _echo_err(message: str) -> None:
    click.echo(message, err=True)


class _Interruption:
    """What :func:`main`'s signal handlers know: the signal received, whether a command runs."""

    signal: int | None = None
    in_command: bool = False
    reported: bool = False


def _report_interruption(detail: str = "") -> None:
    if not _Interruption.reported:
        _Interruption.reported = True
        name = signal.Signals(_Interruption.signal).name if _Interruption.signal else "SIGINT"
        _echo_err(f"interrupted ({name})" + (f": {detail}" if detail else ""))


def _on_signal(signum: int, frame: Any) -> None:
    """SIGINT/SIGTERM: inside a command, raise KeyboardInterrupt so that it stops cleanly (the
    output set does not land, a sweep keeps its finished batches); outside one, or on a second
    signal while stopping, exit 130 at once."""
    first = _Interruption.signal is None
    _Interruption.signal = signum
    if first and _Interruption.in_command:
        raise KeyboardInterrupt(signal.Signals(signum).name)
    _report_interruption()
    sys.stderr.flush()
    os._exit(EXIT_INTERRUPTED)


def install_signal_handlers() -> None:
    """SIGINT and SIGTERM end every command with exit 130 and a one-line message."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` comes from an interruption (also when compiled code wrapped the
    KeyboardInterrupt into another exception, e.g. numba's ``SystemError``)."""
    seen: set[int] = set()
    chain: BaseException | None = exc
    while chain is not None and id(chain) not in seen:
        if isinstance(chain, KeyboardInterrupt):
            return True
        seen.add(id(chain))
        chain = chain.__cause__ or chain.__context__
    return _Interruption.signal is not None


class _Process:
    """What :func:`main` knows of the process: whether it is the console script's (called without
    ``argv``: the process ends with the command), and whether the finished command lets it end
    without the interpreter's teardown (see :func:`skip_teardown`)."""

    console: bool = False
    skip_teardown: bool = False


def skip_teardown() -> None:
    """Called at the successful end of a command whose process has nothing left to finalise (its
    files closed and synced, its stores closed): :func:`main`, run as the console script, then ends
    the process without the interpreter's teardown (measured: 72 M instructions, 4.3 % of a
    ``hybridnav run`` of a 60 s scenario, 61 M of them the last garbage collections)."""
    _Process.skip_teardown = True


def _end_without_teardown(code: int) -> None:
    """End the process with ``code`` as a normal exit would, less the interpreter's teardown
    (freeing every module and object): the exit handlers (:mod:`atexit`, ``weakref.finalize``)
    run and the standard streams are flushed first. Returns (for a normal exit) if a thread other
    than the main one is alive (a normal exit joins it) or a stream cannot be flushed (a normal
    exit reports it)."""
    import atexit
    import threading

    if threading.active_count() > 1:
        return
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        return
    os._exit(code)


class Interrupted(KeyboardInterrupt):
    """An interruption with a message for the user (e.g. how to resume)."""


def handle_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Map hybridnav errors to the exit codes of CONTRACT §3, without tracebacks."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        debug = click.get_current_context().find_root().params.get("debug", False)
        _Interruption.signal, _Interruption.reported = None, False  # a signal before this exited at once
        _Interruption.in_command = True
        try:
            return func(*args, **kwargs)
        except SystemExit:
            raise
        except BaseException as exc:
            if _interrupted(exc):
                _report_interruption(str(exc) if isinstance(exc, Interrupted) else "")
                sys.exit(EXIT_INTERRUPTED)
            if isinstance(exc, ScenarioError):
                _echo_err(f"error: {exc}")
                sys.exit(EXIT_BAD_INPUT)
            if isinstance(exc, NumericalError):
                _echo_err(f"error: the run could not go on: {exc}")
                sys.exit(EXIT_RUN_FAILED)
            if isinstance(exc, CheckFailed):
                _echo_err(f"check failed: {exc}")
                sys.exit(EXIT_CHECK_FAILED)
            if isinstance(exc, DependencyNotInstalled):
                _echo_err(f"error: {exc}")
                sys.exit(EXIT_INTERNAL)
            if not isinstance(exc, Exception):
                raise
            if debug:
                import traceback  # only here: it imports tokenize, linecache, textwrap

                traceback.print_exc()
            if isinstance(exc, HybridnavError):
                _echo_err(f"error: {exc}")
            else:  # a bug: short message, traceback only with --debug
                _echo_err(f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)")
            sys.exit(EXIT_INTERNAL)
        finally:
            _Interruption.in_command = False

    return wrapper


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """No cyclic garbage collection inside (restored after), for a command's start-up: its imports
    and the reading of its file make long-lived objects (modules, classes, validators, the
    scenario) by the hundred thousand, and each collection they trigger walks the ones made before.
    In the console script's process the objects made so far are then frozen (:func:`gc.freeze`:
    later collections skip them; :func:`main` unfreezes them unless it ends the process without
    teardown). Measured on a ``hybridnav run`` of a 60 s scenario: its collections 42 M -> 11 M
    instructions (of 1 672 M), half of it the freezing's."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if _Process.console:
            gc.freeze()
        if enabled:
            gc.enable()


def _print_warnings(scenario: Any) -> None:
    for path, message in scenario.warnings:
        where = ": ".join(p for p in (scenario.source, path) if p)
        _echo_err(f"warning: {where}: {message}")


_QUIET_HELP = "No progress bar (one is shown on a terminal only)."


class _LazyGroup(click.Group):
    """A group whose heavier subcommands (``sweep``) are imported only when used."""

    lazy = {"sweep": "hybridnav._cli_sweep:sweep"}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted([*super().list_commands(ctx), *self.lazy])

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in self.lazy:
            import importlib

            module, attr = self.lazy[name].split(":")
            return getattr(importlib.import_module(module), attr)
        return super().get_command(ctx, name)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hybridnav")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
def cli(debug: bool) -> None:
    """Simulate, compare and verify hybrid control architectures for wheeled mobile robots."""


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@handle_errors
def validate(file: Path) -> None:
    """Check a scenario or sweep FILE (schema and geometry) without running it.

    For a sweep file (a scenario plus a `sweep:` block) the scenario and every factor are checked
    and the number of runs is reported. Inputs are bounded (docs/limits.md).
    """
    from hybridnav.scenario import is_sweep_data, read_yaml_file, scenario_from_file_data
    from hybridnav.worlds import goal_reachability_warnings

    data, raw_bytes = read_yaml_file(file)
    if is_sweep_data(data):
        from hybridnav.campaign import sweep_from_file_data

        campaign = sweep_from_file_data(data, file)
        _print_warnings(campaign)
        n_factors = len(campaign.sweep.vary)
        click.echo(f"ok: {file}: sweep {campaign.name!r}, {n_factors} factor{'s' if n_factors != 1 else ''}, "
                   f"{campaign.describe()}, {len(campaign.warnings)} warnings")
        return
    scenario = scenario_from_file_data(data, raw_bytes, str(file))
    _print_warnings(scenario)
    enclosed = goal_reachability_warnings(scenario)  # a grid flood fill: here, not on every load
    for path, message in enclosed:
        _echo_err(f"warning: {file}: {path}: {message}")
    n = len(scenario.robot_names)
    world_map = scenario.spec.world.map
    if world_map is not None:
        m = world_map.obstacles
        import os

        click.echo(f"map {os.path.relpath(world_map.file, file.parent)}: {len(m.polygons)} polygons from {m.regions} occupied regions "
                   f"({m.holes} holes kept), simplification error {m.error:.4g} m at tolerance {m.tolerance:g} m "
                   f"({m.grid.occupied.shape[1]} x {m.grid.occupied.shape[0]} cells of {m.grid.resolution:g} m, "
                   f"{m.filled_corners} corner cells filled, converted in {m.seconds:.3f} s)")
    click.echo(f"ok: {file}: scenario {scenario.name!r}, {n} robot{'s' if n != 1 else ''}, "
               f"{len(scenario.spec.world.all_obstacles)} obstacles, {len(scenario.warnings) + len(enclosed)} warnings")


_OUTPUT_SET_HELP = (
    "\n\nDIR is checked (created if needed, must be writable) before any work. The outputs land "
    "as one set: they are written into a hidden staging directory inside DIR, moved in, and "
    "manifest.json (the completion marker, listing the set's files) is written last; readers such as "
    "`hybridnav plot` refuse a directory without it. Outputs of an earlier command in DIR under "
    "hybridnav's own file names (trace.*, events.csv, summary.json, supervisor.csv, paths.*, "
    "timeline.*, envelope.csv, verdict.json, index.html, numbers.json, 000-004/, manifest.json) are "
    "removed or replaced; other files are left alone, and leftovers of a killed command are cleaned up."
)


def _with_output_set_help(func: Callable[..., Any]) -> Callable[..., Any]:
    func.__doc__ = (func.__doc__ or "").rstrip() + _OUTPUT_SET_HELP
    return func


def _robot_outcome(m: dict[str, Any]) -> str:
    """One robot's metrics of one run as the summary line's text (collisions first)."""
    parts = []
    if m.get("collided"):
        t = m.get("t_collision")
        parts.append("COLLIDED" + (f" at t={t:.2f}s" if t is not None else "")
                     + (f" with {m['collision_with']}" if m.get("collision_with") else ""))
    if m["reached_goal"] is not None:
        parts.append(f"goal at t={m['t_goal']:.2f}s" if m["reached_goal"] else "goal not reached")
    if m["min_clearance"] is not None:
        parts.append(f"min clearance {m['min_clearance']:.3f} m")
    parts.append(f"{m['switches']} switches")
    parts.append(f"stopped at t={m['t_end']:.2f}s ({m['stop_reason']})")
    return ", ".join(parts)


def _runs_outcome(runs: list[dict[str, Any]]) -> str:
    """One robot's metrics over several runs (``runs[i]`` is run i's metrics)."""
    n = len(runs)
    parts = []
    if runs[0]["reached_goal"] is not None:
        parts.append(f"goal reached in {sum(bool(m['reached_goal']) for m in runs)}/{n}")
    collided = [(i, m) for i, m in enumerate(runs) if m.get("collided")]
    if collided:
        i, m = collided[0]
        t = m.get("t_collision")
        parts.append(f"COLLIDED in {len(collided)}/{n} (first: run {i}" + (f" at t={t:.2f}s" if t is not None else "") + ")")
    clearances = [m["min_clearance"] for m in runs if m["min_clearance"] is not None]
    if clearances:
        parts.append(f"min clearance {min(clearances):.3f} m (worst run)")
    parts.append(f"{sum(m['switches'] for m in runs) / n:.3g} switches on average")
    return ", ".join(parts)


def _failure_error(trace: Any) -> NumericalError | None:
    """The first failed run of ``trace`` as a :class:`NumericalError` (``None`` if none failed)."""
    for run, failure in enumerate(trace.failure):
        if failure is not None:
            return NumericalError(f"{failure.get('message', 'run failed')} (run {run})", t=failure.get("t"),
                                  robot=failure.get("robot"), mode=failure.get("mode"))
    return None


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for trace, events.csv, summary.json and manifest.json (see above).")
@click.option("--every", default=1, show_default=True, type=click.IntRange(min=1),
              help="Write every K-th step of the trace (metrics never depend on it).")
@click.option("--format", "fmt", default="csv", show_default=True, type=click.Choice(["csv", "parquet", "mcap"]),
              help="Trace file format; mcap also writes DIR/rosbag2, a ROS 2 bag (trace.csv beside it).")
@click.option("--seed", default=None, type=click.IntRange(min=0), help="Override sim.seed.")
@click.option("--runs", default=1, show_default=True, type=click.IntRange(min=1),
              help="Independent Monte Carlo copies of the scenario (run i draws its noise from "
                   "SeedSequence(seed).spawn(N)[i]); with N > 1 the trace and events.csv get a `run` "
                   "column and summary.json a `runs` list.")
@click.option("--quiet", "-q", is_flag=True, help=_QUIET_HELP)
@handle_errors
@_with_output_set_help
def run(file: Path, out_dir: Path, every: int, fmt: str, seed: int | None, runs: int, quiet: bool) -> None:
    """Simulate every robot of a scenario FILE into --out DIR."""
    with collector_paused():
        from hybridnav._progress import fraction_callback
        from hybridnav.io import check_out_dir, write_run_outputs
        from hybridnav.scenario import load_scenario
        from hybridnav.sim import simulate

        scenario = load_scenario(file)
    _print_warnings(scenario)
    check_out_dir(out_dir)
    used_seed = scenario.spec.sim.seed if seed is None else seed
    try:
        with fraction_callback(f"run {scenario.name}", quiet=quiet) as progress:
            trace = simulate(scenario, runs=runs, seed=used_seed, progress=progress,
                             on_failure="raise" if runs == 1 else "mark")
    except NumericalError as exc:
        partial = getattr(exc, "trace", None)
        if partial is not None:
            write_run_outputs(partial, out_dir, every=every, fmt="csv" if fmt == "mcap" else fmt, seed=used_seed)
        raise
    write_run_outputs(trace, out_dir, every=every, fmt="csv" if fmt == "mcap" else fmt, seed=used_seed)
    for name in trace.robot_names:
        if runs == 1:
            click.echo(f"{name} (seed {used_seed}): {_robot_outcome(trace.metrics[0][name])}")
        else:
            click.echo(f"{name} ({runs} runs, seed {used_seed}): {_runs_outcome([m[name] for m in trace.metrics])}")
    if fmt == "mcap":
        _write_bag(trace, out_dir, scenario, every=every)
    click.echo(f"wrote {out_dir}")
    failure = _failure_error(trace)
    if failure is not None:
        raise failure
    skip_teardown()


def _write_bag(trace: Any, out_dir: Path, scenario: Any, *, every: int = 1) -> None:
    """Write DIR/rosbag2 and print the robot-name mapping and the bag's size and write speed."""
    from hybridnav.io import write_rosbag
    from hybridnav.io import BAG_DIR_NAME, NAMES_FILE

    report = write_rosbag(trace, out_dir / BAG_DIR_NAME, scenario=scenario, every=every)
    renamed = {k: v for k, v in report.names.items() if k != v}
    mapping = ", ".join(f"{k} -> {v}" for k, v in renamed.items()) if renamed else "unchanged"
    click.echo(f"ROS names: {mapping} (in {report.path / NAMES_FILE})")
    click.echo(f"wrote {report.path}: {report.total_messages} messages on {len(report.messages)} topics, "
               f"{report.bytes / 1e6:.2f} MB, {report.total_messages / max(report.seconds, 1e-9):,.0f} messages/s")


@cli.command()
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--to", "target", required=True, type=click.Choice(["rosbag2"]), help="Output kind.")
@click.option("--scenario", "scenario_file", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="The run's scenario file: adds sensor readings, sensor frames and obstacles to the bag.")
@handle_errors
def export(run_dir: Path, target: str, scenario_file: Path | None) -> None:
    """Convert a finished run directory RUN_DIR (written by `hybridnav run`) for other tools."""
    from hybridnav.io import read_run
    from hybridnav.scenario import load_scenario

    trace = read_run(run_dir)
    scenario = None
    if scenario_file is not None:
        scenario = load_scenario(scenario_file)
        if trace.scenario_sha256 and scenario.sha256 != trace.scenario_sha256:
            raise ScenarioError(f"is not the scenario of run {run_dir} (sha256 {scenario.sha256[:12]}..., "
                                f"the run's summary.json says {trace.scenario_sha256[:12]}...)",
                                path="--scenario", file=str(scenario_file))
        unknown = sorted(set(trace.robot_names) - set(scenario.robot_names))
        if unknown:
            raise ScenarioError(f"has no robots named {unknown} (the run's robots)", file=str(scenario_file))
    else:
        _echo_err("note: without --scenario the bag has no sensor, /tf_static or /obstacles topics")
    _write_bag(trace, run_dir, scenario)


@cli.command()
@click.argument("path", type=click.Path(exists=False, path_type=Path))
@click.option("--format", "fmt", default="png", show_default=True, type=click.Choice(["png", "svg", "pdf"]))
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for the figures (default: PATH itself; STORE_report beside a sweep store).")
@click.option("--scenario", "scenario_file", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="For a verification directory: the verified scenario (world and sampled trajectories).")
@click.option("--no-resimulate", is_flag=True,
              help="Do not simulate the run again for its Lyapunov figure (the files hold no Lyapunov values).")
@handle_errors
def plot(path: Path, fmt: str, out_dir: Path | None, scenario_file: Path | None, no_resimulate: bool) -> None:
    """Figures of PATH: a run directory (paths in the world coloured by mode, mode timeline, speeds,
    clearance, sensor readings, Lyapunov values), a verification directory (envelopes) or a sweep store."""
    from hybridnav.viz import plot_output

    scenario = None
    if scenario_file is not None:
        from hybridnav.scenario import load_scenario

        scenario = load_scenario(scenario_file)
    from hybridnav.io import add_to_manifest, read_manifest, require_complete

    run_dir = path.is_dir() and (read_manifest(path) is not None or any(path.glob("trace.*")))
    if run_dir:
        require_complete(path)  # an interrupted run's files are not drawn
    written = list(plot_output(path, fmt=fmt, out_dir=out_dir, scenario=scenario, resimulate=not no_resimulate,
                               note=lambda message: _echo_err(f"note: {message}")))
    if run_dir and out_dir is None:
        add_to_manifest(path, written)
    for figure in written:
        click.echo(f"wrote {figure}")


@cli.command()
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="The video: FILE.mp4 (H.264) or FILE.gif.")
@click.option("--speed", default=1.0, show_default=True, type=click.FloatRange(min=0.0, min_open=True),
              help="Simulated seconds per second of video.")
@click.option("--fps", default=20.0, show_default=True, type=click.FloatRange(min=0.0, max=120.0, min_open=True),
              help="Frames per second.")
@click.option("--width", default=800, show_default=True, type=click.IntRange(min=160, max=3840),
              help="Frame width in pixels.")
@click.option("--quiet", "-q", is_flag=True, help=_QUIET_HELP)
@handle_errors
def animate(run_dir: Path, out_file: Path, speed: float, fps: float, width: int, quiet: bool) -> None:
    """An animation of a finished run RUN_DIR: robots with headings and trails, sensor rays and hits,
    zones, virtual targets, leader links, modes and time."""
    import time

    from hybridnav._progress import fraction_callback
    from hybridnav.viz import animate_run_dir

    start = time.perf_counter()
    with fraction_callback(f"animate {out_file.name}", quiet=quiet) as progress:
        written = animate_run_dir(run_dir, out_file, speed=speed, fps=fps, width=width, progress=progress,
                                  note=lambda message: _echo_err(f"note: {message}"))
    click.echo(f"wrote {written} ({written.stat().st_size / 1e6:.2f} MB, {time.perf_counter() - start:.1f} s)")


@cli.command()
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_file", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="The HTML file (default: RUN_DIR/view.html).")
@click.option("--scenario", "scenario_file", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="The run's scenario, when summary.json does not lead to it (docs/viewer.md).")
@click.option("--max-samples", default=None, type=click.IntRange(min=2),
              help="Robot-samples kept (robots x frames, evenly in time; default 300000).")
@handle_errors
def view(run_dir: Path, out_file: Path | None, scenario_file: Path | None, max_samples: int | None) -> None:
    """Write a self-contained HTML player of the run directory RUN_DIR (no network at view time)."""
    from hybridnav.viz import DEFAULT_MAX_SAMPLES, write_viewer

    written = write_viewer(run_dir, out_file, scenario_file=scenario_file, max_samples=max_samples or DEFAULT_MAX_SAMPLES)
    click.echo(f"wrote {written.path} ({written.size / 1e6:.2f} MB: {written.robots} robots, {written.frames} frames)")


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for envelope.csv, verdict.json and manifest.json (see above).")
@click.option("--fail-on", "fail_on", type=click.Choice(["unsafe"]), default=None,
              help="Exit 4 unless every robot is proven safe.")
@click.option("--export", "export_format", type=click.Choice(["jani", "spaceex"]), default=None,
              help="Write each robot's closed-loop hybrid automaton instead of verifying: ROBOT.jani "
                   "(JANI) or ROBOT.xml and ROBOT.cfg (SpaceEx), see docs/export.md.")
@click.option("--cpu-budget", "cpu_budget", type=click.FloatRange(min=0.0, min_open=True), default=None,
              metavar="SECONDS",
              help="CPU seconds each robot's enclosure may take (overrides verify.cpu_budget); once "
                   "spent its verdict is null: \"budget exhausted at t=...\".")
@click.option("--quiet", "-q", is_flag=True, help=_QUIET_HELP)
@handle_errors
@_with_output_set_help
def verify(file: Path, out_dir: Path, fail_on: str | None, export_format: str | None, cpu_budget: float | None,
           quiet: bool) -> None:
    """Guaranteed reachability over verify.horizon from verify.initial_box (and supervisor checks)."""
    from hybridnav._progress import progress_bar
    from hybridnav.io import OutputSet, check_out_dir
    from hybridnav.scenario import load_scenario
    from hybridnav.verify import verify_scenario_to_dir

    if export_format is not None and fail_on is not None:
        raise ScenarioError("needs a verification; --export writes the automaton only", path="--fail-on")
    scenario = load_scenario(file)
    _print_warnings(scenario)
    check_out_dir(out_dir)
    if export_format is not None:
        from hybridnav.automaton import export_scenario

        with OutputSet(out_dir, command="verify --export") as outputs:
            written = export_scenario(scenario, export_format, outputs.staging)
        for name in written:
            click.echo(f"wrote {out_dir / name}")
        return
    robots = scenario.spec.robots
    with progress_bar(f"verify {scenario.name}", total=len(robots), unit="robots", quiet=quiet) as bar:
        def progress(done: int, total: int) -> None:
            bar.fraction(done / total)
            if done < total:
                bar.postfix(robots[done].name)

        with OutputSet(out_dir, command="verify") as outputs:
            verdict = verify_scenario_to_dir(scenario, outputs.staging, progress=progress, cpu_budget=cpu_budget)
    for name, r in verdict["robots"].items():
        click.echo(f"{name}: safe={r['safe']} reaches_goal={r['reaches_goal']}"
                   + (f" ({r['reason']})" if r.get("reason") else ""))
    for name, s in verdict.get("supervisors", {}).items():
        click.echo(f"{name} supervisor: controllable={s.get('controllable')} nonblocking={s.get('nonblocking')} "
                   f"forbidden_reachable={s.get('forbidden_reachable')}")
    click.echo(f"wrote {out_dir}")
    robots = verdict["robots"].values()
    if not verdict.get("supervisors") and all((r.get("reason") or "").startswith("not supported") for r in robots):
        raise ScenarioError("nothing in the scenario can be verified: "
                            + "; ".join(f"{n}: {r['reason']}" for n, r in verdict["robots"].items()), file=str(file))
    if fail_on == "unsafe" and not all(r["safe"] is True for r in robots):
        raise CheckFailed("not every robot was proven safe")


@cli.command()
@click.argument("paper", default="all", type=click.Choice(["000", "001", "002", "003", "004", "all"]))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for index.html, numbers.json, the papers' directories and manifest.json.")
@click.option("--check", is_flag=True, help="Exit 4 if a reproduced number is outside its tolerance.")
@click.option("--quiet", "-q", is_flag=True, help=_QUIET_HELP)
@handle_errors
@_with_output_set_help
def reproduce(paper: str, out_dir: Path, check: bool, quiet: bool) -> None:
    """Reproduce the seed papers' experiments: figures, data and DIR/index.html."""
    from hybridnav._progress import progress_bar
    from hybridnav.io import OutputSet
    from hybridnav.reproduce import PAPERS, reproduce_papers

    command = f"hybridnav reproduce {paper} --out {out_dir}" + (" --check" if check else "")
    ids = list(PAPERS) if paper == "all" else [paper]
    with progress_bar(f"reproduce {ids[0]}", total=len(ids), unit="papers", quiet=quiet) as bar:
        def echo(line: str) -> None:
            bar.write(line)
            done = [pid for pid in ids if line.startswith(f"{pid}:")]
            if done and done[0] != ids[-1]:
                bar.advance()
                bar.describe(f"reproduce {ids[ids.index(done[0]) + 1]}")

        with OutputSet(out_dir, command="reproduce") as outputs:
            report = reproduce_papers(paper, outputs.staging, echo=echo, command=command)
    click.echo(f"wrote {out_dir / report.index.name}")
    bad = [row for row in report.rows if row.ok is False]
    for row in bad:
        _echo_err(f"outside tolerance: {row.paper} {row.quantity}: reported {row.reported}, reproduced {row.reproduced}")
    if check and bad:
        raise CheckFailed(f"{len(bad)} reproduced numbers outside tolerance")


@cli.command("warm-up")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Processes that compile in parallel (default: the CPUs available, at most 4).")
@handle_errors
def warm_up(jobs: int | None) -> None:
    """Compile every numba kernel ahead of time (later runs load them from the cache)."""
    from hybridnav._numba import cache_dir
    from hybridnav._warmup import warm_up as compile_all

    report = compile_all(echo=lambda line: click.echo(f"warming up: {line}", err=True) if sys.stderr.isatty() else None,
                         jobs=jobs)
    where = {None: "__pycache__ beside the sources", "": "none, no writable place"}.get(cache_dir(), cache_dir())
    click.echo(f"{report['compiled']} of {report['kernels']} kernels compiled or loaded in "
               f"{report['seconds']:.1f} s (cache: {where})")
    for name in report["missing"]:
        _echo_err(f"warning: kernel {name} was not reached by the warm-up")


def main(argv: list[str] | None = None) -> None:
    """The console script: the commands, with SIGINT/SIGTERM handled (exit 130).

    OpenBLAS gets one thread unless ``OPENBLAS_NUM_THREADS`` says otherwise (set before NumPy
    loads): the commands make no large matrix products, and its pool's threads, started when NumPy
    is imported, spin on the other cores for about 0.1 s of CPU per process (sweep workers too).

    Without ``argv`` (the console script, ``python -m hybridnav.cli``), a command that succeeded
    and called :func:`skip_teardown` ends the process once the exit handlers ran and the streams
    are flushed, without the interpreter's teardown.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    install_signal_handlers()
    _Process.console, _Process.skip_teardown = argv is None, False
    try:
        cli.main(args=argv, prog_name="hybridnav")
    except SystemExit as exc:
        if exc.code != EXIT_INTERRUPTED:
            if _Process.console and _Process.skip_teardown and exc.code in (0, None):
                _end_without_teardown(0)
            raise
        # The command has cleaned up (its `finally` blocks ran). Leave now: an interrupted import
        # can leave CPython set to end the process by SIGINT instead of with this exit code.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)
    finally:
        if _Process.console:  # a normal exit finalises what the start-up froze
            gc.unfreeze()


if __name__ == "__main__":  # pragma: no cover - ``python -m hybridnav.cli``
    from hybridnav.cli import main as _main  # the importable module's, whose state the commands share

    _main()
