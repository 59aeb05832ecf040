"""The mission-file reference page, generated from the schema (``hqp schema``), so it cannot drift."""

from __future__ import annotations

import types
import typing
from typing import Any, Literal

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from ..worlds.mujoco_model import MujocoOptions
from . import irsim_schema, schema
from .task_types import TASK_TYPES
from .task_types.team import ShapeSpec

#: the sections, in the order of a mission file, then the nested blocks
ORDER = [
    schema.MissionSpec,
    schema.RobotSpec,
    schema.ControlPointSpec,
    schema.TeamSpec,
    schema.RobotBase,
    schema.MemberSpec,
    schema.PatternSpec,
    schema.WorldSpec,
    schema.ObstacleSpec,
    schema.FieldSpec,
    schema.GoalSpec,
    schema.BallSpec,
    *TASK_TYPES.values(),
    ShapeSpec,
    schema.CoordinationSpec,
    schema.SupervisorSpec,
    schema.StateSpec,
    schema.TransitionSpec,
    schema.Condition,
    schema.ReachedSpec,
    schema.SimulationSpec,
    schema.SensorSpec,
    schema.LinkSpec,
    MujocoOptions,
    schema.OutputSpec,
    irsim_schema.IrsimMissionSpec,
    irsim_schema.IrsimSimulationSpec,
    irsim_schema.IrsimControllerSpec,
    irsim_schema.IrsimCoordinationSpec,
]
TITLES = {
    schema.MissionSpec: "top level",
    schema.RobotSpec: "robot",
    schema.ControlPointSpec: "robot.control_point",
    schema.TeamSpec: "team (instead of robot)",
    schema.RobotBase: "team.robot (robot's keys without pose)",
    schema.MemberSpec: "team.robots[]",
    schema.PatternSpec: "team.pattern",
    schema.WorldSpec: "world",
    schema.ObstacleSpec: "world.obstacles[]",
    schema.FieldSpec: "world.field",
    schema.GoalSpec: "world.goal",
    schema.BallSpec: "world.ball",
    **{cls: f"tasks.NAME (type: {name})" for name, cls in TASK_TYPES.items()},
    ShapeSpec: "tasks.NAME.pattern (formation)",
    schema.CoordinationSpec: "coordination",
    schema.SupervisorSpec: "supervisor",
    schema.StateSpec: "supervisor.states.NAME",
    schema.TransitionSpec: "supervisor.transitions[]",
    schema.Condition: "a condition (when:)",
    schema.ReachedSpec: "reached:",
    schema.SimulationSpec: "simulation",
    schema.SensorSpec: "simulation.sensors",
    schema.LinkSpec: "simulation.link",
    MujocoOptions: "simulation.options (engine: mujoco)",
    schema.OutputSpec: "outputs",
    irsim_schema.IrsimMissionSpec: "an IR-SIM mission (simulation.engine: irsim): top level",
    irsim_schema.IrsimSimulationSpec: "IR-SIM mission: simulation",
    irsim_schema.IrsimControllerSpec: "IR-SIM mission: controller",
    irsim_schema.IrsimCoordinationSpec: "IR-SIM mission: coordination",
}


def _type(tp: Any) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Annotated:
        base = _type(args[0])
        for meta in args[1:]:
            for bound, sign in (("gt", ">"), ("ge", ">=")):
                for m in getattr(meta, "metadata", [meta]):
                    if getattr(m, bound, None) is not None:
                        base += f" {sign} {getattr(m, bound)}"
        return base
    if origin is Literal:
        return " \\| ".join(f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        parts = [_type(a) for a in args if a is not type(None)]
        return " \\| ".join(parts) + (" or none" if type(None) in args else "")
    if origin is list:
        return f"list of {_type(args[0])}"
    if origin is dict:
        return f"mapping of name to {_type(args[1])}"
    if origin is tuple:
        return "[" + ", ".join(_type(a) for a in args) + "]"
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return f"[{TITLES.get(tp, tp.__name__)}](#{_anchor(tp)})"
    return {float: "number", int: "integer", str: "text", bool: "true/false"}.get(tp, getattr(tp, "__name__", str(tp)))


def _anchor(model: type[BaseModel]) -> str:
    return model.__name__.lower()


def _default(field: Any) -> str:
    if field.default is not PydanticUndefined:
        return "required" if field.is_required() else f"`{field.default!r}`".replace("None", "none")
    if field.default_factory is not None:
        return "(empty)" if field.default_factory in (list, dict) else "(defaults below)"
    return "**required**"


def markdown() -> str:
    """The whole reference page."""
    out = [
        "# Mission file reference",
        "",
        "Generated from the schema (`hqp/mission/schema.py`, and one module per task type in",
        "`hqp/mission/task_types/`) by `hqp schema > docs/mission_reference.md`;",
        "a test fails when this page and the schema disagree. Units are SI: m, s, rad, m/s, rad/s.",
        "Unknown keys are errors. A mission file is data: it is read with YAML's safe loader.",
        "",
    ]
    for model in ORDER:
        out += [f"({_anchor(model)})=", f"## {TITLES[model]}", "", (model.__doc__ or "").strip().splitlines()[0], ""]
        out += ["| key | type | default | meaning |", "| --- | --- | --- | --- |"]
        for name, field in model.model_fields.items():
            key = field.alias or name
            desc = (field.description or "").replace("|", "\\|")
            kind = _type(field.annotation)
            for meta in field.metadata:
                for bound, sign in (("gt", ">"), ("ge", ">="), ("le", "<=")):
                    if getattr(meta, bound, None) is not None:
                        kind += f", {sign} {getattr(meta, bound)}"
            out.append(f"| `{key}` | {kind} | {_default(field)} | {desc} |")
        out.append("")
    return "\n".join(out)
