"""Accuracy presets per back-end, in the style of qpbenchmark, and the tolerances they deliver.

``tolerance`` is what the cascade accepts as constraint violation from that
back-end and the amount by which it relaxes held inequality rows. The values were
measured here on the test hierarchies (see ``docs/engine.md``): a first-order
method like OSQP at its default ``eps = 1e-3`` cannot hold a higher level to the
precision an active-set method gives, so its ``high`` preset tightens ``eps`` and
polishes, and its tolerance is looser.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

from .base import Preset

ACCURACIES = ("default", "low", "mid", "high")
#: the optimality gap every level's answer is certified within at each accuracy, relative to
#: 1 + the level's cost (:mod:`hqp.methods.certificate`); the benchmark judges at the same values
GAP = {"default": 1e-5, "low": 1e-3, "mid": 1e-5, "high": 1e-7}


def _ipm(gap: str, feas: str, extra: dict | None = None) -> dict[str, Preset]:
    extra = extra or {}
    return {
        "default": Preset(dict(extra), 1e-6),
        "low": Preset({gap: 1e-3, feas: 1e-3, **extra}, 1e-3),
        "mid": Preset({gap: 1e-6, feas: 1e-6, **extra}, 1e-6),
        "high": Preset({gap: 1e-9, feas: 1e-9, **extra}, 1e-7),
    }


#: HiGHS's limits per QP (its banner off)
_HIGHS_LIMITS = {"output_flag": False, "qp_iteration_limit": 10_000, "time_limit": 1.0}


def _gap(tol: float) -> dict:
    """ProxQP's settings that make it stop only when its duality gap is below ``tol`` too."""
    return {"check_duality_gap": True, "eps_duality_gap_abs": tol, "eps_duality_gap_rel": 0.0}


PRESETS: dict[str, dict[str, Preset]] = {
    "daqp": {
        "default": Preset({}, 1e-6),
        "low": Preset({"primal_tol": 1e-3}, 1e-3),
        "mid": Preset({"primal_tol": 1e-6}, 1e-6),
        "high": Preset({"primal_tol": 1e-10}, 1e-8),
    },
    # DAQP's hierarchical mode takes no proximal iterations (exit flag -8 with eps_prox > 0)
    "daqp_hierarchical": {
        "default": Preset({}, 1e-6),
        "low": Preset({"primal_tol": 1e-3}, 1e-3),
        "mid": Preset({"primal_tol": 1e-6}, 1e-6),
        "high": Preset({"primal_tol": 1e-10}, 1e-8),
    },
    "quadprog": {acc: Preset({}, 1e-8) for acc in ACCURACIES},
    "osqp": {
        "default": Preset({"verbose": False}, 1e-3),
        "low": Preset({"verbose": False, "eps_abs": 1e-3, "eps_rel": 1e-3}, 1e-3),
        "mid": Preset({"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True}, 1e-5),
        "high": Preset(
            {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 100_000}, 1e-6
        ),
    },
    # ProxQP stops on its primal and dual residuals alone unless told to check the duality
    # gap; on the cascade's nearly singular Hessians it then reports "solved" with a gap of
    # up to 3e-4 (a level's cost that far above its optimum). Its default infeasibility
    # thresholds (1e-4) misfire at eps_abs = 1e-9. Its iterations are bounded at 1000 (it
    # needs under 200 when it converges here; at its default 10000 one random hierarchy's
    # level took 55 s to reach the limit): a stall is a miss, and recovery answers.
    "proxqp": {
        "default": Preset({"max_iter": 1000, **_gap(1e-6)}, 1e-6),
        "low": Preset({"eps_abs": 1e-3, "eps_rel": 0.0, "max_iter": 1000}, 1e-3),
        "mid": Preset({"eps_abs": 1e-6, "eps_rel": 0.0, "max_iter": 1000, **_gap(1e-7)}, 1e-6),
        "high": Preset(
            {
                "eps_abs": 1e-9,
                "eps_rel": 0.0,
                "eps_primal_inf": 1e-14,
                "eps_dual_inf": 1e-14,
                "max_iter": 1000,
                **_gap(1e-8),
            },
            1e-7,
        ),
    },
    # qpsolvers calls proxsuite's one-shot solve(), which takes no infeasibility thresholds.
    # It is left on proxsuite's dense solver, as qpsolvers picks it for dense data: asked
    # for the sparse one (backend="sparse") with dense matrices, it ran for minutes on a
    # 100-variable team level that the direct path's sparse solver takes 0.06 s for. So this
    # path is accurate but not reproducible bit for bit (docs/engine.md).
    "qpsolvers:proxqp": {
        "default": Preset({"max_iter": 1000, **_gap(1e-6)}, 1e-6),
        "low": Preset({"eps_abs": 1e-3, "eps_rel": 0.0, "max_iter": 1000}, 1e-3),
        "mid": Preset({"eps_abs": 1e-6, "eps_rel": 0.0, "max_iter": 1000, **_gap(1e-7)}, 1e-6),
        "high": Preset({"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 1000, **_gap(1e-8)}, 1e-7),
    },
    "piqp": _ipm("eps_abs", "eps_rel", {"verbose": False}),
    "clarabel": _ipm("tol_gap_abs", "tol_feas", {"verbose": False}),
    # HiGHS's active-set QP solver loops on nearly singular Hessians (the corridor mission's
    # levels: it solves them in 2 ms once regularised by 1e-6, and gives up after 20-40 ms at
    # 1e-10): its iterations and time are bounded so that it misses instead of hanging, and
    # recovery answers. It is exact when it answers; at feasibility tolerances of 1e-9 it
    # reports "not found" on 3 of 4 random hierarchies (1e-8: 1 in 3, 1e-7: 1 in 7, measured
    # here), so "high" asks for 1e-7.
    "highs": {
        **_ipm("primal_feasibility_tolerance", "dual_feasibility_tolerance", _HIGHS_LIMITS),
        "high": Preset(
            {"primal_feasibility_tolerance": 1e-7, "dual_feasibility_tolerance": 1e-7, **_HIGHS_LIMITS}, 1e-7
        ),
    },
}

#: preset for a qpsolvers back-end this table does not know: its own defaults
UNKNOWN = {acc: Preset({}, 1e-6) for acc in ACCURACIES}


@cache
def preset_for(solver: str, accuracy: str, *, path: str = "direct") -> Preset:
    """The preset of ``solver`` (a qpsolvers name) at ``accuracy``.

    The qpsolvers path and DAQP's hierarchical mode may have presets of their own.
    """
    table = PRESETS.get(f"qpsolvers:{solver}") if path == "qpsolvers" else None
    if path == "hierarchical":
        table = PRESETS["daqp_hierarchical"]
    return replace((table or PRESETS.get(solver, UNKNOWN))[accuracy], gap=GAP[accuracy])
