"""Worlds: what a run steps. One module each, registered by the ``simulation.engine`` that names it.

* :mod:`hqp.worlds.kinematic` (``engine: hqp``) — the robot models integrated exactly,
  a ball, vision frames and a radio link;
* :mod:`hqp.worlds.irsim` (``engine: irsim``) — an IR-SIM environment steps the robots
  (the [irsim] extra).

A new world is a :class:`World` subclass decorated with :func:`register` (in this
package or in your own code); ``docs/architecture.md`` shows one written outside it.
"""

from .base import (
    BUILT_IN,
    WORLDS,
    Row,
    Sensed,
    World,
    check_engine,
    engine_of,
    engines,
    register,
    world_class,
    world_for,
)

__all__ = [
    "BUILT_IN",
    "WORLDS",
    "Row",
    "Sensed",
    "World",
    "check_engine",
    "engine_of",
    "engines",
    "register",
    "world_class",
    "world_for",
]
