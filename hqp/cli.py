"""The ``hqp`` command line: run, compare and validate missions; the schema; the overhead benchmark.

Bad input (a malformed mission, an unknown name) exits with status 2 and a message
naming the file, the key path and the line; never a traceback.
"""

from __future__ import annotations

import contextlib
import sys
import time
import warnings
from pathlib import Path

import click

from . import __version__, stopping
from .bench.sets import SETS
from .errors import HQPError, InputError


def _methods() -> list[str]:
    from .mission.schema import COORDINATION_METHODS

    return list(COORDINATION_METHODS)


METHODS = _methods()


@contextlib.contextmanager
def _bad_input_exits_2():
    try:
        yield
    except HQPError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)


_SET_HELP = "Override a key of the file (repeatable), e.g. simulation.duration=10; recorded in summary.json."


def _out_folder(out: str | None, mission: str) -> Path:
    """``--out``, or ``out/<mission file stem>``: one folder per mission, so runs do not overwrite each other."""
    return Path(out) if out is not None else Path("out") / Path(mission).stem


def _write_log(kind: str, spec, trace, path: Path) -> None:
    """``run.mcap`` or ``run.rrd``; without the ``logs`` extra, say what to install (exit 2).

    The run's other files are written before.
    """
    module = kind  # the library each log needs: mcap, rerun
    try:
        if kind == "mcap":
            from .sim.logs import write_mcap as write
        else:
            from .sim.rerun_log import write_rerun as write
        write(spec, trace, path)
    except ModuleNotFoundError as exc:
        if exc.name != module and not (exc.name or "").startswith(module + "."):
            raise
        click.echo(f"error: --log {kind} needs the 'logs' extra: pip install 'hqp-control[logs]'", err=True)
        sys.exit(2)


def _warn(spec, path: str) -> None:
    """The mission's warnings (valid, likely not meant) on stderr: ``warning: file: key.path: message``."""
    from .mission.loader import warnings_of

    for message in warnings_of(spec):
        click.echo(f"warning: {path}: {message}", err=True)


def _refuse_unused_solver(solver: str | None, sim, coordination: str | None, mission: str) -> None:
    """``--solver`` for a run whose method uses no QP back-end: refused (:func:`_no_qp`)."""
    if solver is not None and sim.solver_name is None:
        _no_qp(solver, sim.method, "--coordination" if coordination else f"{mission}: coordination.method")


def _no_qp(solver: str, method: str, where: str) -> None:
    """``--solver`` given to closed-form methods only: it would be ignored, so refuse (exit 2)."""
    click.echo(
        f"error: --solver {solver}: {where} is {method}, which solves in closed form and uses no QP back-end; "
        "use it with --coordination hqp or weighted",
        err=True,
    )
    sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hqp")
def main() -> None:
    """Task-priority control of robots: hierarchical QPs, the paper's NSB as their equality case.

    Missions are YAML files (see docs/mission_reference.md); try
    `hqp run missions/move_to_goal.yaml`.
    """


def _simulate(sim, path: str, quiet: bool, on_row=None, request: stopping.Deferred | None = None):
    """Run ``sim`` (progress bar on a terminal); returns ``(trace, stopped, exit code)``.

    A stop signal (Ctrl-C, SIGTERM, SIGHUP) and a step no back-end could solve (policy
    ``stop``) end the run, not the program: the trace up to the last complete step comes
    back with why it stopped. A signal stops the run at once, in the middle of a step's
    computation too, except while a step's row goes into the trace and the file (the run's
    guard): that it waits for, so that both end on a whole step (a second signal stops at
    once). A file that cannot be written any more (a full disk) stops the run the same way.
    """
    from .sim import RunFailed

    stopped, code = None, 0
    with contextlib.nullcontext(request) if request is not None else stopping.deferred() as request:
        try:
            sim.run(progress=_progress(sim, path, quiet), on_row=on_row, guard=request.critical)
        except KeyboardInterrupt as exc:
            stop = stopping.stopped_by(exc)
            stopped, code = stop.reason, stop.exit_code
        except RunFailed as exc:
            stopped, code = str(exc), 1
        except OSError as exc:  # trajectory.csv could not be written on (a full disk, a device gone)
            stopped, code = f"failed writing {getattr(exc, 'filename', None) or 'an output'}: {exc.strerror or exc}", 2
        except ImportError as exc:  # a stop that landed in a native module's import, which made it an ImportError
            behind = stopping.stop_behind(exc)
            if behind is None:
                raise
            stop = stopping.stopped_by(behind)
            stopped, code = stop.reason, stop.exit_code
    return sim.trace, stopped, code


def _progress(sim, path: str, quiet: bool):
    """The run's progress callback: a line per :data:`LOG_EVERY` s (a log), or a bar (a terminal), or (quiet) none.

    Whichever, a run whose pace says it will take longer than :data:`LONG_RUN` is told so once,
    with the estimate, after its first :data:`PACE_AFTER` seconds.
    """
    label = f"{Path(path).name} [{sim.method}]"
    show = (
        None if quiet else (_log_progress(label, sim.m.simulation.duration) if not sys.stderr.isatty() else _bar(label))
    )
    start, told = time.monotonic(), [False]

    def tick(fraction: float) -> None:
        if show is not None:
            show(fraction)
        elapsed = time.monotonic() - start
        if not told[0] and elapsed > PACE_AFTER and fraction > 0:
            told[0] = True
            total = elapsed / fraction
            if total > LONG_RUN:
                click.echo(
                    f"note: {label}: at this pace the run takes about {total / 3600:.1f} h "
                    "(a stop signal, Ctrl-C, ends it and keeps every step run)",
                    err=True,
                )

    return tick


#: a run expected to take longer than this [s] says so
LONG_RUN = 3600.0
#: after this much wall time [s] the pace is judged
PACE_AFTER = 5.0


def _bar(label: str):
    """A progress bar on stderr, drawn as the run goes (a share of 1000)."""
    done = [0]

    def tick(fraction: float) -> None:
        n = int(1000 * fraction)
        if n > done[0]:
            click.echo(f"\r{label} {n / 10:5.1f} %", err=True, nl=False)
            done[0] = n
        if n >= 1000:
            click.echo("", err=True)

    return tick


def _write_outputs(stages, summary: dict, summary_path: Path, *, quiet: bool) -> tuple[list[str], int]:
    """Each ``(file name, make)`` of ``stages`` in turn; a stop signal ends them and is written in the summary.

    Returns the files written and the exit code of a stop (0 if none). A file the disk
    refuses (full, gone) is said, the next ones are still tried, and the exit code is 2.
    """
    from .sim.files import write_summary

    written, code = [], 0
    with stopping.immediate():
        try:
            for name, make in stages:
                if not quiet:
                    click.echo(f"writing {name} ...", err=True)
                try:
                    make()
                except OSError as exc:
                    why = exc.strerror or exc
                    click.echo(f"error: {summary_path.parent / name}: cannot write it ({why})", err=True)
                    code = 2
                    continue
                written.append(name)
        except KeyboardInterrupt as exc:
            stop = stopping.stopped_by(exc)
            summary["stopped"] = stop.reason
            summary["interrupted_in"] = name  # the simulation had ended: every step is in trajectory.csv
            write_summary(summary, summary_path)
            return written, stop.exit_code
    return written, code


#: seconds of wall time between two progress lines written to a log
LOG_EVERY = 10.0


def _log_progress(label: str, duration: float):
    """A progress callback for a non-terminal stderr: a line at most every :data:`LOG_EVERY` s."""
    start = last = time.monotonic()

    def tick(fraction: float) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= LOG_EVERY:
            last = now
            rate = fraction * duration / (now - start)
            click.echo(
                f"{label} {100 * fraction:.0f} %, t = {fraction * duration:.1f} s, {rate:.0f}x real time", err=True
            )

    return tick


def _report(summary: dict) -> str:
    r = summary["result"]
    parts = [f"{summary['method']:<12}"]
    if r:
        parts.append(f"final state {r['final_state']}")
    if "final_error" in r:
        parts.append(f"error {1000 * r['final_error']:.1f} mm ({'reached' if r['goal_reached'] else 'not reached'})")
    for name, c in r.get("min_clearance", {}).items():
        parts.append(f"min clearance to {name} {100 * c:.2f} cm")
        if name in r.get("inside_safe_distance", {}):
            parts.append(f"(warning: {1000 * r['inside_safe_distance'][name]:.1f} mm inside its safe distance)")
    if "collisions" in r:  # an IR-SIM world's, by its flags
        parts.append(f"arrived {r['arrived']}/{r['robots']}, collisions {r['collisions']}")
        if "min_body_gap" in r:
            parts.append(f"closest bodies {100 * r['min_body_gap']:.1f} cm apart")
    if "formation_error" in r:
        parts.append(f"formation RMS error {1000 * r['formation_error']:.1f} mm")
    if "min_robot_distance" in r:
        parts.append(f"closest robots {100 * r['min_robot_distance']:.2f} cm")
        if r.get("inside_robot_distance"):
            parts.append(f"(warning: {1000 * r['inside_robot_distance']:.1f} mm inside their safe distance)")
    if "kicks" in r:
        parts.append(f"kicks {r['kicks']}, {'scored' if r['scored'] else 'not scored'}")
    t = summary["timing"]
    if t["mean_step_time"] is not None:
        parts.append(f"{1e6 * t['mean_step_time']:.0f} us/step")
        p50, p99, top = (1e6 * t[f"step_time_{q}"] for q in ("p50", "p99", "max"))
        parts.append(f"(p50 {p50:.0f}, p99 {p99:.0f}, max {top:.0f})")
    if "mean_world_step_time" in t:
        per_robot, world = 1e6 * t["controller_time_per_robot"], 1e6 * t["mean_world_step_time"]
        engine = {"irsim": "IR-SIM's", "mujoco": "MuJoCo's"}.get(summary.get("engine", ""), "the world's")
        parts.append(f"({per_robot:.0f} us per robot; {engine} step {world:.0f} us)")
    w = summary.get("world", {})
    if "wheel_slip" in w:
        slip = max(s["max"] for s in w["wheel_slip"].values())
        parts.append(f"wheel slip up to {100 * slip:.1f} cm/s, {w['collisions']} collisions")
    if t["realtime_factor"] is not None:
        parts.append(f"{t['realtime_factor']:.0f}x real time")
    lines = ["  ".join(parts)]
    solver = summary["solver_report"]
    if solver["recovered_qps"]:
        lines.append(
            f"  solver: {solver['recovered_qps']} QPs missed by the first back-end and recovered, in "
            f"{solver['steps_with_recovery']} steps; first: {solver['recovery_examples'][0]}"
        )
    if solver["failed_steps"]:
        lines.append(f"  solver: {solver['failed_steps']} steps not solved; first: {solver['failure_examples'][0]}")
    if summary["stopped"]:
        lines.append(f"  stopped after {summary['steps']} steps: {summary['stopped']}")
    for breach in summary["safety"]["breaches"]:
        lines.append(f"  SAFETY: {breach}")
    return "\n".join(lines)


@main.command()
@click.argument("mission", type=click.Path(dir_okay=False))
@click.option(
    "--out", type=click.Path(file_okay=False), help="Output directory.  [default: out/<the mission file's name>]"
)
@click.option("--seed", type=click.IntRange(min=0), help="Override simulation.seed.")
@click.option("--coordination", type=click.Choice(METHODS), help="Override coordination.method.")
@click.option("--solver", help="Override coordination.solver (a qpsolvers name).")
@click.option("--animation/--no-animation", default=None, help="Write animation.gif (default: the file's outputs).")
@click.option(
    "--log",
    "logs",
    multiple=True,
    type=click.Choice(["mcap", "rerun"]),
    help="Also write the run as run.mcap (Foxglove) or run.rrd (Rerun); repeatable.",
)
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE", help=_SET_HELP)
@click.option("--quiet", is_flag=True, help="No progress bar.")
def run(mission, out, seed, coordination, solver, animation, logs, sets, quiet) -> None:
    """Run MISSION; write trajectory.csv (as it goes), summary.json and figures to --out.

    Ctrl-C or a step no back-end can solve stops the run: what was simulated is
    written, summary.json says why it stopped, and the exit status is 130 or 1. Robots that collide (the
    world's judgement) fail the run too (exit 1); a safe distance entered is said (summary.json's safety).
    """
    from .mission import load_mission
    from .sim import simulation_for
    from .sim.folder import held

    with _bad_input_exits_2():
        spec = load_mission(mission, sets)
        sim = simulation_for(spec, seed=seed, coordination=coordination, solver=solver)
    _warn(spec, mission)
    _refuse_unused_solver(solver, sim, coordination, mission)
    folder = _out_folder(out, mission)
    with _bad_input_exits_2(), held(folder) as cleared:
        if cleared and not quiet:
            click.echo(f"note: {folder}: the previous run's {', '.join(cleared)} replaced", err=True)
        code = _run_into(folder, spec, sim, mission, quiet=quiet, sets=sets, animation=animation, logs=logs)
    if code:
        sys.exit(code)


def _run_into(folder: Path, spec, sim, mission: str, *, quiet: bool, sets, animation, logs) -> int:
    """The run, its trajectory streamed, its summary and figures written to ``folder``; the exit code."""
    from .sim import outputs_for
    from .sim.summary import summarize

    drawn = outputs_for(spec)
    try:
        writer = drawn.trajectory_writer(spec, folder / "trajectory.csv")
    except OSError as exc:
        raise InputError(f"--out {folder}: cannot write trajectory.csv ({exc.strerror or exc})") from None
    # one stop request from the first step to the summary: a signal waits for a step's row, and for
    # the file's last rows and the summary, so that both are whole and the summary says where it stopped
    with stopping.deferred() as request:
        stopped, code = "an internal error", 1  # what the file is closed with if the run itself raises
        try:
            trace, stopped, code = _simulate(sim, mission, quiet, on_row=writer, request=request)
        finally:
            try:
                with request.critical():
                    stopped, code = _closed(writer, sim.trace, stopped, code)
            except KeyboardInterrupt as exc:  # a stop that waited for the last rows (they are whole): it ends the run
                stop = stopping.stopped_by(exc)
                stopped, code = stopped or stop.reason, stop.exit_code
        summary = None
        try:
            with request.critical():  # a stop waits for the summary's making, then is recorded in it
                summary = summarize(spec, trace, sim.method, sim.solver_name, sim.seed, stopped=stopped)
        except KeyboardInterrupt as exc:
            if summary is None:  # a second signal, at once: no summary to record it in
                raise
            stop = stopping.stopped_by(exc)
            summary["stopped"] = summary["stopped"] or stop.reason
            code = stop.exit_code
        summary["overrides"] = list(sets)  # what the run changed from the file
        code = _summary_written(summary, folder, len(trace.t), request) or code
    written = ["trajectory.csv"] + (["summary.json"] if code != 2 else [])
    if code < 128 and code != 2:  # not stopped by a signal, the disk not full: the figures and logs
        stages = _stages(spec, drawn, trace, sim, folder, animation=animation, logs=logs)
        more, stop = _write_outputs(stages, summary, folder / "summary.json", quiet=quiet)
        written += more
        code = code or stop
    click.echo(_report(summary))
    click.echo(f"wrote {', '.join(written)} to {folder}")
    if summary["safety"]["collided"] and not code:
        click.echo("failed: robots collided (exit 1)", err=True)
        code = 1
    return code


def _closed(writer, trace, stopped: str | None, code: int) -> tuple[str | None, int]:
    """``writer`` closed (its last whole steps written); a disk that refuses them stops the run (exit 2)."""
    try:
        writer.close()
    except OSError as exc:
        return stopped or f"failed writing trajectory.csv: {exc.strerror or exc}", code or 2
    return stopped, code


def _stages(spec, drawn, trace, sim, folder: Path, *, animation, logs) -> list:
    """``(file name, make)`` of each figure and log the run writes after its summary."""
    stages = []
    if trace.t and spec.outputs.figures:
        stages.append(("figure.png", lambda: drawn.figure(spec, {sim.method: trace}, folder / "figure.png")))
    if trace.t and (animation or (animation is None and spec.outputs.animation)):
        stages.append(("animation.gif", lambda: drawn.animation(spec, trace, folder / "animation.gif")))
    for kind, name in (("mcap", "run.mcap"), ("rerun", "run.rrd")):
        if kind in logs:
            stages.append((name, lambda kind=kind, name=name: _write_log(kind, spec, trace, folder / name)))
    return stages


def _summary_written(summary: dict, folder: Path, steps: int, request: stopping.Deferred) -> int:
    """``summary.json`` written whole (a stop signal waits for it, then is recorded in it); the exit code it adds.

    A disk that refuses it (full, gone) is said with what was kept; exit 2.
    """
    from .sim.files import write_summary

    path = folder / "summary.json"
    try:
        try:
            with request.critical():
                write_summary(summary, path)
        except KeyboardInterrupt as exc:  # raised once the summary was whole: say so in it
            stop = stopping.stopped_by(exc)
            summary["stopped"] = summary["stopped"] or stop.reason
            summary["interrupted_in"] = "summary.json"
            with request.critical():
                write_summary(summary, path)
            return stop.exit_code
    except OSError as exc:
        click.echo(
            f"error: --out {folder}: cannot write summary.json ({exc.strerror or exc}); kept: trajectory.csv, "
            f"{steps} steps",
            err=True,
        )
        return 2
    return 0


@main.command()
@click.argument("mission", type=click.Path(dir_okay=False))
@click.option(
    "--coordination",
    default="nsb,layered,motor_schema",
    show_default=True,
    help="Comma-separated methods to run side by side.",
)
@click.option(
    "--out", type=click.Path(file_okay=False), help="Output directory.  [default: out/<the mission file's name>]"
)
@click.option("--seed", type=click.IntRange(min=0), help="Override simulation.seed.")
@click.option("--solver", help="QP back-end for hqp and weighted.")
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE", help=_SET_HELP)
@click.option("--quiet", is_flag=True, help="No progress bar.")
def compare(mission, coordination, out, seed, solver, sets, quiet) -> None:
    """Run MISSION under several coordination schemes; one figure with them side by side."""
    from .mission import load_mission
    from .sim import simulation_for
    from .sim.folder import held

    methods = [m.strip() for m in coordination.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise click.BadParameter(
            f"expected names among {', '.join(METHODS)}, found {coordination!r}", param_hint="--coordination"
        )
    with _bad_input_exits_2():
        spec = load_mission(mission, sets)
        sims = {m: simulation_for(spec, seed=seed, coordination=m, solver=solver) for m in methods}
    if solver is not None:
        using = [m for m, sim in sims.items() if sim.solver_name is not None]
        if not using:
            _no_qp(solver, ", ".join(methods), "--coordination")
        if len(using) < len(methods):
            click.echo(f"note: --solver {solver} applies to {', '.join(using)}; the others are closed forms", err=True)
    folder = _out_folder(out, mission)
    with _bad_input_exits_2(), held(folder):
        code = _compare_into(folder, spec, sims, mission, quiet=quiet)
    if code:
        sys.exit(code)


def _compare_into(folder: Path, spec, sims: dict, mission: str, *, quiet: bool) -> int:
    """Every method's run, compare.json and compare.png in ``folder``; the exit code."""
    from .sim import outputs_for
    from .sim.files import strict_json, write_atomically
    from .sim.summary import summarize

    runs, code = {}, 0
    for m, sim in sims.items():
        trace, stopped, c = _simulate(sim, mission, quiet)
        runs[m] = (sim, trace, stopped)
        code = code or c
        if c > 128:
            break  # a stop signal stops the whole comparison
    summaries = {
        m: summarize(spec, tr, sim.method, sim.solver_name, sim.seed, stopped=stopped)
        for m, (sim, tr, stopped) in runs.items()
    }
    for s in summaries.values():
        click.echo(_report(s))
    traces = {m: tr for m, (_, tr, _) in runs.items() if tr.t}
    write_atomically(folder / "compare.json", strict_json(summaries))
    written = ["compare.json"]
    if traces:
        with stopping.immediate():
            try:
                outputs_for(spec).figure(spec, traces, folder / "compare.png")
                written.insert(0, "compare.png")
            except KeyboardInterrupt as exc:
                stop = stopping.stopped_by(exc)
                for summary in summaries.values():
                    summary["stopped"] = summary["stopped"] or stop.reason
                    summary["interrupted_in"] = "compare.png"
                write_atomically(folder / "compare.json", strict_json(summaries))
                code = code or stop.exit_code
    click.echo(f"wrote {', '.join(written)} to {folder}")
    return code


@main.command()
@click.argument("mission", type=click.Path(dir_okay=False))
@click.option("--seeds", default="0:10", show_default=True, help="Seeds: 0:30 (0 to 29), 0-29, 3,5,8, or a mix.")
@click.option(
    "--grid", "grids", multiple=True, metavar="KEY.PATH=V1,V2,...", help="Sweep a key over values (repeatable)."
)
@click.option(
    "--out", type=click.Path(file_okay=False), help="Output directory.  [default: out/<the mission file's name>]"
)
@click.option("--coordination", type=click.Choice(METHODS), help="Override coordination.method.")
@click.option("--solver", help="Override coordination.solver (a qpsolvers name).")
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE", help=_SET_HELP)
@click.option("--workers", default=1, show_default=True, type=click.IntRange(min=1), help="Local worker processes.")
@click.option("--dask", "dask_address", help="Run on a Dask cluster: its scheduler address (tcp://host:8786).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def sweep(mission, seeds, grids, out, coordination, solver, sets, workers, dask_address, quiet) -> None:
    """Run MISSION for every seed and grid value; sweep.csv (a row per run), report.md, sweep.png.

    A second call with the same --out skips the runs already in sweep.csv (made with
    the same file, overrides, method and back-end: sweep.json records them). Ctrl-C
    stops the sweep: the runs that ended are written, the exit status is 130.
    """
    from .sim import sweep as sweeps
    from .sim.folder import held

    with _bad_input_exits_2():
        grid, spec, probe, jobs = _sweep_plan(mission, seeds, grids, sets, coordination, solver)
    _refuse_unused_solver(solver, probe, coordination, mission)
    workers = _workers(workers)
    folder = _out_folder(out, mission)
    table, grid_keys = folder / "sweep.csv", [k for k, _ in grid]
    with _bad_input_exits_2(), held(folder, clear=("report.md", "sweep.png")):
        settings = sweeps.settings_of(
            mission, sets, coordination, solver, grid_keys=grid_keys, reads=sweeps.files_read(spec)
        )
        todo, writer = sweeps.resume(table, jobs, grid_keys, settings)
        code = _sweep_runs(mission, table, jobs, todo, writer, workers=workers, dask_address=dask_address, quiet=quiet)
        _sweep_report(mission, folder, table, jobs, grid_keys, probe, code)


def _sweep_plan(mission: str, seeds: str, grids, sets, coordination, solver):
    """The grid (every value checked against the schema), the mission, a probe run and the jobs of every seed."""
    from .mission import load_mission
    from .sim import simulation_for
    from .sim import sweep as sweeps

    seed_list = sweeps.parse_seeds(seeds)
    grid = [sweeps.parse_grid(g) for g in grids]
    for key, values in grid:
        if key == "simulation.seed":
            raise InputError("--grid simulation.seed: the seeds are --seeds' (the grid would be overridden)")
        for value in values:  # every value checked against the schema before anything runs
            load_mission(mission, [*sets, f"{key}={value}"])
    spec = load_mission(mission, sets)
    probe = simulation_for(spec, coordination=coordination, solver=solver)  # the method and back-end, checked
    jobs = sweeps.jobs_of(mission, seed_list, grid, overrides=sets, coordination=coordination, solver=solver)
    return grid, spec, probe, jobs


def _workers(asked: int) -> int:
    """``--workers``, at most one per core: more would only share the cores and multiply the memory."""
    import os

    cores = os.cpu_count() or 1
    if asked > cores:
        click.echo(f"note: --workers {asked}: this machine has {cores} cores; {cores} workers run", err=True)
        return cores
    return asked


def _sweep_runs(mission: str, table: Path, jobs, todo, writer, *, workers: int, dask_address, quiet: bool) -> int:
    """The runs not yet in ``table``, each row appended as it ends; the exit code (a stop signal's, else 0)."""
    from .sim import sweep as sweeps

    if len(todo) < len(jobs):
        click.echo(f"resuming: {len(jobs) - len(todo)} of {len(jobs)} runs already in {table}", err=True)
    code, last = 0, time.monotonic()
    try:
        with _bad_input_exits_2():  # a row that does not fit the file's columns (the mission changed)
            for k, row in enumerate(sweeps.run(todo, workers=workers, dask=dask_address)):
                writer.write(row)
                if not quiet and time.monotonic() - last >= LOG_EVERY:  # on a terminal and into a log alike
                    last = time.monotonic()
                    click.echo(f"{Path(mission).name} sweep: {k + 1} of {len(todo)} runs", err=True)
    except KeyboardInterrupt as exc:
        code = stopping.stopped_by(exc).exit_code  # the runs that ended are in sweep.csv
    finally:
        writer.close()
    return code


def _sweep_report(mission: str, folder: Path, table: Path, jobs, grid_keys, probe, code: int) -> None:
    """report.md (and, for one grid key, sweep.png) of the rows that are this sweep's runs."""
    from .sim import sweep as sweeps

    rows = sweeps.finished_rows(table, jobs, grid_keys)
    (folder / "report.md").write_text(sweeps.report(rows, grid_keys, Path(mission).name), encoding="utf-8")
    written = ["sweep.csv", "report.md"]
    if len(grid_keys) == 1 and rows:
        sweeps.plot(rows, grid_keys[0], folder / "sweep.png")
        written.append("sweep.png")
    click.echo(f"{probe.method}: {sweeps.counts(rows)}" if rows else "no run ended")
    click.echo(f"wrote {', '.join(written)} ({len(rows)} of {len(jobs)} runs) to {folder}")
    if code:
        sys.exit(code)


@main.command()
@click.argument("missions", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE", help=_SET_HELP)
def validate(missions, sets) -> None:
    """Check mission files (with --set as hqp run takes them); report every problem with file, line and key path."""
    from .mission import MissionError, load_mission

    bad = 0
    for path in missions:
        try:
            spec = load_mission(path, sets)
            _warn(spec, path)
            click.echo(f"ok: {path}")
        except MissionError as exc:
            bad += 1
            click.echo(str(exc), err=True)
    if bad:
        sys.exit(2)


@main.command()
def schema() -> None:
    """Print the mission-file reference (Markdown), generated from the schema."""
    from .mission.reference import markdown

    click.echo(markdown(), nl=False)
    click.echo("")


@main.command()
@click.option(
    "--out",
    default="out/bench",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder of results.csv, report.md and the plots; an existing results.csv is resumed.",
)
@click.option("--quick", is_flag=True, help="A small sweep (seconds).")
@click.option(
    "--set",
    "sets",
    multiple=True,
    type=click.Choice(SETS),
    help="Problem sets (repeatable; default all).",
)
@click.option("--solver", "solvers", multiple=True, help="Back-ends for method hqp (repeatable).")
@click.option(
    "--preset",
    "presets",
    multiple=True,
    type=click.Choice(["default", "low", "mid", "high"]),
    help="Accuracy presets (repeatable).",
)
@click.option("--workers", default=2, show_default=True, type=click.IntRange(min=1), help="Local processes.")
@click.option("--dask", "dask_address", help="Run the cells on the Dask scheduler at this address instead.")
@click.option(
    "--compare",
    "compare_with",
    type=click.Path(dir_okay=False, exists=True),
    help="An older results.csv: the report shows what changed.",
)
def bench(out, quick, sets, solvers, presets, workers, dask_address, compare_with) -> None:
    """Compare QP back-ends and methods on hierarchical control problems; write results.csv and report.md."""
    from .backends import installed_solvers
    from .bench import run_benchmark
    from .bench.runner import check_resumable
    from .errors import SolverNotFound

    with _bad_input_exits_2():
        for s in solvers:
            if s not in installed_solvers():
                raise SolverNotFound(s, installed_solvers())
        check_resumable(Path(out) / "results.csv")  # a file of another version's columns is not resumed
    command = "hqp bench " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["bench"] else "hqp bench"
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if not sys.stderr.isatty():
            return
        if bar is None:
            bar = click.progressbar(length=total, label="cells", file=sys.stderr)
            bar.__enter__()
        bar.update(1)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        report = run_benchmark(
            out,
            quick=quick,
            sets=tuple(sets) or SETS,
            solvers=list(solvers) or None,
            presets=list(presets) or None,
            workers=workers,
            dask=dask_address,
            compare_with=compare_with,
            progress=progress,
            command=command.strip(),
        )
    if bar is not None:
        bar.__exit__(None, None, None)
    click.echo(f"wrote {Path(out) / 'results.csv'} and {report}")


@main.command()
@click.option("--repeat", default=15, show_default=True, type=click.IntRange(min=3), help="Timed batches.")
@click.option("--number", default=200, show_default=True, type=click.IntRange(min=1), help="Calls per batch.")
@click.option("--solver", "solvers", multiple=True, help="Only these back-ends (repeatable).")
def overhead(repeat: int, number: int, solvers: tuple[str, ...]) -> None:
    """Time hqp.solve against the bare computation it wraps, on the paper's 2-variable case."""
    from .bench.overhead import MISSION, format_report, run
    from .bench.tail import measure as measure_tail

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # qpsolvers' sparse-conversion notices
        with _bad_input_exits_2():
            rows = run(
                repeat=repeat,
                number=number,
                solvers=list(solvers) or None,
                progress=lambda what: click.echo(f"timing {what} ...", err=True),
            )
    click.echo(format_report(rows))
    if MISSION.is_file():  # the paper's mission, in the repository: its runs' tail (hqp.bench.tail)
        click.echo("timing the tail of move_to_goal's runs ...", err=True)
        click.echo("\n" + "\n".join(measure_tail(MISSION, max(repeat, 5), fresh=max(3, repeat // 2)).lines()))


@main.command()
@click.option(
    "--sizes", default="10,30,100,300,1000", show_default=True, help="Team sizes N (robots), comma-separated."
)
@click.option("--repeat", default=5, show_default=True, type=click.IntRange(min=1), help="Timed solves per size.")
@click.option(
    "--dense-up-to", default=300, show_default=True, type=click.IntRange(min=0), help="Largest N for the dense path."
)
@click.option("--out", type=click.Path(file_okay=False), help="Also write scaling.csv and scaling.png here.")
@click.option(
    "--density/--no-density", default=True, show_default=True, help="Also: both paths as the rows fill up (n = 200)."
)
@click.option(
    "--missions",
    "missions",
    default=None,
    help="Instead: the flock mission's loop at these team sizes (comma-separated), central and decentralised.",
)
@click.option(
    "--central-up-to", default=100, show_default=True, type=click.IntRange(min=0), help="--missions: largest central N."
)
@click.option(
    "--duration", default=1.0, show_default=True, type=click.FloatRange(min=0.05), help="--missions: simulated [s]."
)
def scaling(
    sizes: str,
    repeat: int,
    dense_up_to: int,
    out: str | None,
    density: bool,
    missions: str | None,
    central_up_to: int,
    duration: float,
) -> None:
    """Time the dense and the sparse cascade on team hierarchies of N robots; growth exponents, crossover.

    With --missions, the mission loop instead: missions/flock.yaml scaled to each N, run central (up to
    --central-up-to robots) and decentralised, each in a process of its own.
    """
    from .bench import scaling as sc

    if missions is not None:
        _mission_scaling(_team_sizes(missions, "--missions"), central_up_to, duration)
        return
    team = _team_sizes(sizes, "--sizes")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = sc.measure(team, repeat=repeat, dense_up_to=dense_up_to, progress=lambda m: click.echo(m, err=True))
    click.echo(sc.format_report(rows))
    if density:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fill = sc.density_crossover(progress=lambda m: click.echo(m, err=True))
        click.echo("")
        click.echo(sc.format_density(fill))
    if out is not None:
        import csv
        import dataclasses

        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        with (folder / "scaling.csv").open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=[fl.name for fl in dataclasses.fields(sc.Size)])
            writer.writeheader()
            writer.writerows(dataclasses.asdict(r) for r in rows)
        sc.plot(rows, folder / "scaling.png")
        click.echo(f"wrote scaling.csv, scaling.png to {folder}")


def _team_sizes(text: str, option: str) -> list[int]:
    try:
        team = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise click.BadParameter(f"expected whole numbers, found {text!r}", param_hint=option) from None
    if not team or team[0] < 2:
        raise click.BadParameter(f"expected team sizes >= 2, found {text!r}", param_hint=option)
    return team


def _mission_scaling(team: list[int], central_up_to: int, duration: float) -> None:
    from importlib.util import find_spec

    from .bench import mission_scaling as ms

    mission = Path(__file__).resolve().parent.parent / "missions" / "flock.yaml"
    if not mission.is_file():
        raise click.ClickException(f"{mission}: not found (--missions runs the repository's flock mission)")
    runs = [
        (f"flock of {robots}, {solving}", lambda r=robots, s=solving: ms.run_one(mission, r, s, duration))
        for robots in team
        for solving in ("central", "decentralised")
        if not (solving == "central" and robots > central_up_to)
    ]
    if find_spec("irsim") is None:
        click.echo("IR-SIM is not installed: no IR-SIM step to compare (pip install 'hqp-control[irsim]')", err=True)
    else:
        runs += [
            (f"IR-SIM's own step, {r} robots", lambda r=r: ms.run_irsim(r, duration))
            for r in team
            if r <= ms.IRSIM_UP_TO
        ]
    rows = []
    for what, measure in runs:
        click.echo(f"{what} ...", err=True)
        try:
            rows.append(measure())
        except RuntimeError as exc:  # a child run that failed: the rows before it, its last line of error (exit 1)
            if rows:
                click.echo(ms.format_missions(rows))
            raise click.ClickException(str(exc)) from None
    click.echo(ms.format_missions(rows))


@main.command()
@click.option("--seeds", default="1,2,3", show_default=True, help="World seeds, comma-separated (one world each).")
@click.option("--family", "families", multiple=True, help="Only these families (repeatable; default: all).")
@click.option("--driver", "drivers", multiple=True, help="Only these drivers (repeatable; default: all).")
@click.option("--out", default="worlds_bench", show_default=True, type=click.Path(file_okay=False), help="Folder.")
def worlds(seeds: str, families: tuple[str, ...], drivers: tuple[str, ...], out: str) -> None:
    """Generated IR-SIM worlds under hqp, nsb, strict and IR-SIM's own behaviours (docs/irsim.md).

    Writes the worlds' files, worlds.csv (a line per run), worlds.md (the table) and
    worlds.png to --out.
    """
    from importlib.util import find_spec

    from .bench import worlds as wb

    if find_spec("irsim") is None:
        click.echo("error: hqp worlds needs the 'irsim' extra: pip install 'hqp-control[irsim]'", err=True)
        sys.exit(2)
    try:
        picked = [int(x) for x in seeds.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected whole numbers, found {seeds!r}", param_hint="--seeds") from None
    for given, known, hint in ((families, wb.FAMILIES, "--family"), (drivers, wb.DRIVERS, "--driver")):
        unknown = [g for g in given if g not in known]
        if unknown:
            raise click.BadParameter(f"{unknown[0]!r}: expected one of {', '.join(known)}", param_hint=hint)
    if not picked:
        raise click.BadParameter("expected at least one seed", param_hint="--seeds")
    folder = Path(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = wb.run_benchmark(
            picked,
            families or wb.FAMILIES,
            drivers or wb.DRIVERS,
            folder=folder,
            progress=lambda m: click.echo(m, err=True),
        )
    table = wb.summary_table(rows)
    wb.write_csv(rows, folder / "worlds.csv")
    (folder / "worlds.md").write_text(table + "\n", encoding="utf-8")
    wb.plot(rows, folder / "worlds.png")
    click.echo(table)
    click.echo(f"wrote worlds.csv, worlds.md, worlds.png and the worlds' files to {folder}")


@main.command("first-use")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1), help="Fresh processes per row.")
@click.option("--solver", "solvers", multiple=True, help="Only these back-ends (repeatable; default: installed).")
def first_use(repeat: int, solvers: tuple[str, ...]) -> None:
    """Time a fresh process's import and first solve, per back-end, against a numpy-only process."""
    from .backends import installed_solvers
    from .bench.first_use import format_report, run

    names = list(solvers) or [s for s in installed_solvers() if not s.startswith("qpsolvers:")]
    unknown = [s for s in names if s not in installed_solvers()]
    if unknown:
        click.echo(f"error: --solver: {unknown[0]!r} is not installed; installed: {installed_solvers()}", err=True)
        sys.exit(2)
    rows = run(names, repeat, progress=lambda what: click.echo(f"first use of {what} ...", err=True))
    click.echo(format_report(rows))


@main.command()
@click.option("--sizes", default="60,100", show_default=True, help="Team sizes N (robots), comma-separated.")
@click.option("--load", default=2, show_default=True, type=click.IntRange(min=0), help="Busy processes meanwhile.")
def threads(sizes, load) -> None:
    """Dense team hierarchies with OpenBLAS's own threads against the engine's default, under load."""
    from . import threads as blas
    from .bench import threads as bench

    try:
        team = [int(x) for x in sizes.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, found {sizes!r}", param_hint="--sizes") from None
    if not team or min(team) < 2:
        raise click.BadParameter(f"expected team sizes of 2 robots or more, found {sizes!r}", param_hint="--sizes")
    with _bad_input_exits_2():
        default = blas.default_threads()
    rows = bench.run(team, load=load, progress=lambda what: click.echo(what + " ...", err=True))
    click.echo(bench.format_report(rows, load, default))
