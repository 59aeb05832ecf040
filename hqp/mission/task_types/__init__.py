"""Task types of mission files: one module each, registered once, read by everything else.

A task type is a :class:`TaskType` subclass — the keys its ``tasks.NAME`` entry takes
(a pydantic model with ``type: Literal["..."]``), the cross-references it needs, how
it becomes an :class:`hqp.tasks.Task`, and what the simulator and the outputs ask of
it (its goal, its error, what it keeps apart) — decorated with :func:`register`. The
schema's ``tasks`` union, the loader's checks, the reference page (``hqp schema``),
the simulator and the figures all read :data:`TASK_TYPES`; every module of this
package is imported here, and every module an installed package declares in the
``hqp.task_types`` entry-point group (:mod:`hqp.plugins`), so adding a task type to
missions is adding one module (see ``keep_heading.py``, the shortest, and
``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
import pkgutil

from ... import plugins
from .base import TASK_TYPES, TaskType, member_indices, register

__all__ = ["TASK_TYPES", "TaskType", "member_indices", "register"]


def _import_all() -> None:
    """The shipped task types (every module here), then those of installed plug-ins (:mod:`hqp.plugins`)."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name != "base":
            importlib.import_module(f"{__name__}.{info.name}")
    plugins.load("hqp.task_types")


_import_all()
