"""The simulation loop: one for every mission, over a world (:mod:`hqp.worlds`) and a control (:mod:`hqp.sim.control`).

Each control step ``t = k dt``: the world says what the robots sense, the control turns
it into commands (timed: the controller's step), the world's flags (arrived, collided)
are recorded, the commands are sent, the world's true row goes into the trace — whole,
so a run stopped at any moment leaves lists of one length — and the world moves on to
``t + dt``. A step whose stack cannot be solved follows ``coordination.on_solver_failure``:
``stop`` raises :class:`~hqp.sim.trace.RunFailed`, ``hold`` repeats the last commands,
``zero`` stops the robots; both record the failure.

A world and a seed give the same run, byte for byte: everything random is the world's,
drawn from one generator seeded by the run.

Before the first timed step of a run of up to :data:`WARM_UP_ROBOTS` robots, a spare
control — built as the run's, sharing none of its state — is stepped on the first
sensing and dropped (:meth:`Simulation._warm_up`): the first steps then find the step's
code specialised by the interpreter and its code and data in the CPU's caches, as a
robot's controller is warmed up before it is switched on.
Its time is the trace's ``warm_up_time`` (``summary.json``'s ``timing``); the run's
steps are the same, byte for byte, with or without it (``Simulation(warm_up=False)``).

Python's garbage collector is held off during each control step and let run after it:
a collection that falls due inside a step runs once the step is timed, with the world's
work, as a controller on a robot keeps its control step free of the collector. And the
objects that existed before the run (a process's imports: about 110 000 under ``hqp
run``) are frozen for the run (:func:`gc.freeze`, undone at its end): a full collection
then walks the run's own objects only, where it walked them all and left the next step
to find the CPU's caches cold (move_to_goal's step 183 under ``hqp run``: 85-170 µs
against 22). The run's wall time and real-time factor still hold every collection.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from typing import Any

from ..errors import HQPError, WorldError
from ..worlds import World, check_engine, world_for
from .control import BuiltinIrsimControl, Control, MissionControl, run_settings
from .decentralised import DecentralisedControl
from .trace import RunFailed, Trace


def control_for(mission: Any, method: str, solver: str | None) -> Control:
    """The control of ``mission``: its tasks and supervisor (one hierarchy, or one per robot), or IR-SIM's built-in."""
    if getattr(mission, "tasks", None) is None:
        return BuiltinIrsimControl(mission, method, solver)
    if mission.coordination.solving == "decentralised":
        return DecentralisedControl(mission, method, solver)
    return MissionControl(mission, method, solver)


_NO_GUARD = nullcontext()

#: the spare's steps at most (CPython 3.11 specialises a function's code from its eighth call) and its time
#: budget [s]: no more steps once spent (a large team's step is long, and its cold start a small part of it)
WARM_UP_STEPS, WARM_UP_BUDGET = 10, 0.02
#: the most robots a run warms up for: a 100-robot flock's first step is already its median one (6.1 against
#: 6.0 ms), and at 1000 robots the warm-up's one step and spare cost 160-190 ms for nothing
WARM_UP_ROBOTS = 50


def _unguarded() -> AbstractContextManager:
    """The context of a step's row without a guard: one nullcontext for the whole run, not one a step."""
    return _NO_GUARD


class Simulation:
    """A mission ready to run (any mission: one robot, a team, an IR-SIM world); overrides of the file's settings.

    Attributes:
        m: the mission.
        method, solver_name, seed: the run's coordination method, QP back-end (``None`` for
            the closed forms, which use none) and seed.
        control: the controller side (:mod:`hqp.sim.control`).
        trace: what :meth:`run` recorded, filled step by step.

    """

    def __init__(
        self,
        mission: Any,
        *,
        seed: int | None = None,
        coordination: str | None = None,
        solver: str | None = None,
        warm_up: bool = True,
    ) -> None:
        self.m = mission
        self.warm_up = warm_up  #: step a spare control before the first timed step (module docstring)
        check_engine(mission)
        self.method, self.solver_name, self.seed = run_settings(mission, seed, coordination, solver)
        self.control: Control = control_for(mission, self.method, self.solver_name)
        self.trace = Trace(names=[])

    # what the tools and the tests read of a mission's control
    @property
    def coordinator(self) -> Any:
        """The mission's :class:`~hqp.sim.coordination.Coordinator` (``use_solver`` swaps its back-end)."""
        return self.control.coordinator  # type: ignore[attr-defined]

    @property
    def lb(self) -> Any:
        return self.control.lb  # type: ignore[attr-defined]

    @property
    def ub(self) -> Any:
        return self.control.ub  # type: ignore[attr-defined]

    @property
    def cp(self) -> Any:
        """The first robot's control point."""
        return self.control.control_points[0]  # type: ignore[attr-defined]

    @property
    def drive(self) -> Any:
        """The first robot's wheels (its preset's; ``None`` without one)."""
        return self.control.drives[0]  # type: ignore[attr-defined]

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        on_row: Callable[[Trace], None] | None = None,
        guard: Callable[[], AbstractContextManager] | None = None,
    ) -> Trace:
        """Simulate the mission; ``self.trace`` holds every complete step, also after an exception.

        ``on_row(trace)`` is called after each step's row is appended (to stream it),
        ``progress`` with the share of the mission done. ``guard()`` makes the context a
        step's row is appended and handed on in (a stop signal waits for it:
        :meth:`hqp.stopping.Deferred.critical`), so that the trace and what ``on_row``
        wrote end on a whole step whenever the run is stopped.
        """
        world = world_for(self.m, self.seed)
        try:
            self.control.attach(world)
            self.trace = Trace(names=list(world.names), radii=list(world.radii), judged=world.judges)
            self.trace.solving = dict(getattr(self.control, "solving", {}))
            self._loop(world, progress, on_row, guard or _unguarded)
        finally:
            self.trace.world_report = world.report()
            world.close()
        return self.trace

    def _loop(self, world: World, progress: Callable | None, on_row: Callable | None, guard: Callable) -> None:
        control, trace = self.control, self.trace
        policy = getattr(self.m.coordination, "on_solver_failure", "stop")
        duration = world.steps * world.dt
        commands = control.zeros()
        collector = gc.isenabled()  # the garbage collector waits out each control step (module docstring)
        freeze = collector and gc.get_freeze_count() == 0  # (one frozen by the caller is the caller's to undo)
        if freeze:
            gc.freeze()  # the objects from before the run, left out of its collections (module docstring)
        start = time.perf_counter()
        try:
            for k in range(world.steps + 1):
                t = k * world.dt
                sensed = world.sense(t)
                if k == 0 and self.warm_up and len(trace.names) <= WARM_UP_ROBOTS:
                    trace.warm_up_time = self._warm_up(world, sensed)
                if collector:
                    gc.disable()
                tick = time.perf_counter()
                try:
                    step = control.step(sensed, world.truth())
                except HQPError as exc:
                    if policy == "stop":
                        raise RunFailed(t, str(exc), trace) from exc
                    trace.failures.append((t, str(exc)))
                    active = f"({policy}: solver failed)"
                    commands = control.zeros() if policy == "zero" else commands
                else:
                    commands, active = step.commands, step.active
                    trace.note(t, step)
                step_time = time.perf_counter() - tick
                if collector:
                    gc.enable()
                arrived, collided = world.flags()
                if arrived or collided:  # (most steps neither: no call)
                    trace.flag(t, arrived, collided)
                last = k == world.steps
                if control.finished(len(trace.arrived), len(trace.names)):
                    commands, last = control.zeros(), True
                world.send(t, commands, last=last)
                row, goals = world.row(t), control.goals(sensed)
                with guard():  # the row whole, in the trace and in what on_row writes
                    trace.append(row, control.state, active, step_time)
                    trace.goals.append(goals)
                    trace.kicks = world.kicks()
                    if on_row is not None:
                        on_row(trace)
                if progress is not None:
                    progress(t / duration)
                if last:
                    break
                self._advance(world, t)
        finally:
            trace.wall_time = time.perf_counter() - start
            if collector:
                gc.enable()
            if freeze:
                gc.unfreeze()

    def _warm_up(self, world: World, sensed: Any) -> float:
        """A spare control stepped on the first sensing, its commands dropped; the time it took [s].

        At most :data:`WARM_UP_STEPS` steps, and none once :data:`WARM_UP_BUDGET` is spent.
        A step the spare cannot solve ends the warm-up: the run's first step, which solves the
        same stack, then fails by the run's policy and says so.
        """
        start = time.perf_counter()
        spare = control_for(self.m, self.method, self.solver_name)
        spare.attach(world)
        truth = world.truth()
        for _ in range(WARM_UP_STEPS):
            try:
                spare.step(sensed, truth)
            except HQPError:
                break
            if time.perf_counter() - start > WARM_UP_BUDGET:
                break
        return time.perf_counter() - start

    def _advance(self, world: World, t: float) -> None:
        try:
            if not world.timed:
                world.advance(t)
                return
            tick = time.perf_counter()
            world.advance(t)
            self.trace.world_step_times.append(time.perf_counter() - tick)
        except WorldError as exc:  # the trace ends on the last whole step, before the world failed
            raise RunFailed(t, str(exc), self.trace) from exc
