"""Plug-ins from other packages: task types and worlds an installed distribution declares as entry points.

A package adds to hqp by naming its modules in its ``pyproject.toml``::

    [project.entry-points."hqp.task_types"]
    keep_out = "my_package.keep_out"      # a module with a @register'ed TaskType

    [project.entry-points."hqp.worlds"]
    gazebo = "my_package.gazebo_world"    # a module with a @register("gazebo") World

hqp imports them when it first needs the registry (the mission schema its task types,
a run its worlds). A plug-in that fails to import is left out and said so (a warning
naming it and why), so that one broken package does not break hqp.
"""

from __future__ import annotations

import warnings
from functools import cache
from importlib.metadata import entry_points

#: the entry-point groups hqp reads
GROUPS = ("hqp.task_types", "hqp.worlds")


class PluginWarning(UserWarning):
    """A plug-in could not be loaded; hqp goes on without it."""


@cache
def load(group: str) -> tuple[str, ...]:
    """Import every entry point of ``group`` (once); the names of those loaded."""
    if group not in GROUPS:
        raise ValueError(f"unknown plug-in group {group!r}; hqp reads {', '.join(GROUPS)}")
    loaded = []
    for point in entry_points(group=group):
        try:
            point.load()
        except Exception as exc:  # a third party's module: anything can go wrong in it
            warnings.warn(
                f"hqp plug-in {point.name!r} ({point.value}, group {group}) was not loaded: "
                f"{type(exc).__name__}: {exc}",
                PluginWarning,
                stacklevel=2,
            )
            continue
        loaded.append(point.name)
    return tuple(loaded)


def names(group: str) -> tuple[str, ...]:
    """The entry points' names of ``group``, without importing them."""
    return tuple(point.name for point in entry_points(group=group))
