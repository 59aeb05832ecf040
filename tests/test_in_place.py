"""HierarchySolver.solve's in-place entry (the compiled cascade reads the arguments where they lie).

Two promises: where it takes a hierarchy, its answer is the checked hierarchy's to the bit; and it
takes nothing that :func:`hqp.problem.build_hierarchy` would refuse or make into something else
(those reach the Python path, which says what is wrong).
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse
from strategies import hierarchies, make_case

import hqp
from hqp.methods import compiled_cascade
from hqp.methods.compiled_cascade import (
    COMPILED_UP_TO,
    Declined,
    compiled_settings,
    compiled_setup,
    solve_compiled_cascade,
)
from hqp.problem import build_hierarchy
from hqp.solution import SMALL_COMPILED
from hqp.solver import EPSILON

pytestmark = pytest.mark.skipif(not compiled_cascade.available(), reason=compiled_cascade.STATUS)

SOLVER = hqp.HierarchySolver("hqp", "daqp")
PRESET = SOLVER._attempts.preset
NATIVE = compiled_settings(SOLVER._attempts.backend.settings)


SETUP = compiled_setup(NATIVE, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=SOLVER.rcond)


def _in_place(levels, lb=None, ub=None, G=None, h=None):
    """The in-place entry's answer as a CascadeResult (as the views' entry gives it), its Declined or None."""
    out = compiled_cascade.solve_levels(levels, lb, ub, G, h, SETUP)
    return compiled_cascade.result(out, levels, None) if type(out) is tuple else out


def _checked(levels, lb=None, ub=None, G=None, h=None):
    hierarchy = build_hierarchy(levels, lb=lb, ub=ub, G=G, h=h)
    return solve_compiled_cascade(hierarchy, NATIVE, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=SOLVER.rcond)


def _assert_same_answer(read, checked):
    """The in-place entry's outcome is the checked hierarchy's: the same decline, or u to the bit and the same
    levels' records."""
    assert read is not None
    assert type(read) is type(checked)
    if isinstance(checked, Declined):
        assert read == checked
        return
    assert read.u.tobytes() == checked.u.tobytes()
    assert (read.level_solvers, read.optimised, read.iterations) == (
        checked.level_solvers,
        checked.optimised,
        checked.iterations,
    )


def _scaled_levels(case, exponents, weighted):
    """The case's levels with each level's rows times 2^e (badly scaled on purpose), some with row weights."""
    out = []
    for k, ((A, b, G, h), e) in enumerate(zip(case.rows, exponents)):
        weights = np.linspace(0.5, 2.0, A.shape[0] + G.shape[0]) if weighted and k % 2 == 0 else None
        s = 2.0**e
        out.append(hqp.Level(A=A * s, b=b * s, G=G * s, h=h * s, row_weights=weights, name=f"L{k}"))
    return out


@settings(max_examples=200, deadline=None)
@given(
    case=hierarchies(hard_rows=True, max_n=12),
    exponents=st.lists(st.integers(-30, 30), min_size=4, max_size=4),
    weighted=st.booleans(),
)
def test_where_it_takes_a_hierarchy_its_answer_is_the_checked_hierarchys_to_the_bit(case, exponents, weighted):
    levels = _scaled_levels(case, exponents, weighted)
    args = (levels, case.lb, case.ub, case.G0, case.h0)
    read, checked = _in_place(*args), _checked(*args)
    _assert_same_answer(read, checked)  # float64 arrays, finite: it takes every one of these
    if isinstance(checked, Declined):
        return
    # and through the solver's two entries (both read in place now; the comparison above is the one with the
    # levels' views): the answer, its cascade and its records carried into the Solution alike
    sol, ref = (
        SOLVER.solve(levels, lb=case.lb, ub=case.ub, G=case.G0, h=case.h0),
        SOLVER.solve_hierarchy(build_hierarchy(*args[:1], lb=case.lb, ub=case.ub, G=case.G0, h=case.h0)),
    )
    assert sol.u.tobytes() == ref.u.tobytes()
    assert (sol.cascade, sol.declined, sol.level_solvers, sol.recovered) == (
        ref.cascade,
        ref.declined,
        ref.level_solvers,
        ref.recovered,
    )
    assert sol.cascade == SMALL_COMPILED
    assert tuple(sol.inputs) == tuple(levels)


def _base():
    case = make_case(np.random.default_rng(20261221), hard_rows=True, max_n=4)
    while case.lb is None or case.G0 is None:  # a case with bounds and hard rows, to spoil each
        case = make_case(np.random.default_rng(case.n * 7919 + len(case.rows)), hard_rows=True, max_n=4)
    return case


CASE = _base()
N = CASE.n


def _spoiled():
    """Arguments build_hierarchy refuses, or takes only by making them into something else: (name, kwargs)."""
    lv = CASE.levels()
    ok = {"levels": lv, "lb": CASE.lb, "ub": CASE.ub, "G": CASE.G0, "h": CASE.h0}
    nan_lb = CASE.lb.copy()
    nan_lb[0] = np.nan
    wrong_lb, wrong_ub = CASE.lb.copy(), CASE.ub.copy()
    wrong_lb[-1], wrong_ub[0] = np.inf, -np.inf
    crossed = CASE.ub.copy()
    crossed[0] = CASE.lb[0] - 1.0
    nan_h = CASE.h0.copy()
    nan_h[0] = np.nan
    other_width = hqp.Level(A=np.ones((1, N + 1)), b=[0.0])

    class Mine(hqp.Level):
        pass

    sub = Mine(A=np.ones((1, N)), b=[1.0])
    sparse_level = hqp.Level.from_arrays(sparse.csr_matrix(np.ones((1, N))), np.ones(1), np.zeros((0, N)), np.zeros(0))
    nan_level = hqp.Level.from_arrays(np.full((1, N), np.nan), np.ones(1), np.zeros((0, N)), np.zeros(0), check=False)
    return [
        ("NaN in lb", {**ok, "lb": nan_lb}),
        ("lb +inf", {**ok, "lb": wrong_lb}),
        ("ub -inf", {**ok, "ub": wrong_ub}),
        ("lb above ub", {**ok, "ub": crossed}),
        ("lb as a list", {**ok, "lb": CASE.lb.tolist()}),
        ("lb float32", {**ok, "lb": CASE.lb.astype(np.float32)}),
        ("lb a column", {**ok, "lb": CASE.lb.reshape(-1, 1)}),
        ("lb of another length", {**ok, "lb": np.append(CASE.lb, -1.0)}),
        ("lb a scalar", {**ok, "lb": -1.0}),
        ("lb without ub", {**ok, "ub": None}),
        ("lb not contiguous", {**ok, "lb": np.repeat(CASE.lb, 2)[::2]}),
        ("G without h", {**ok, "h": None}),
        ("G one row as a vector", {**ok, "G": CASE.G0[0], "h": CASE.h0[:1]}),
        ("G masked", {**ok, "G": np.ma.masked_array(CASE.G0, mask=np.zeros_like(CASE.G0, dtype=bool))}),
        ("NaN in h", {**ok, "h": nan_h}),
        ("G of another width", {**ok, "G": np.ones((1, N + 1)), "h": np.ones(1)}),
        ("a level of another width", {**ok, "levels": [*lv, other_width]}),
        ("not a Level", {**ok, "levels": [*lv, "rows"]}),
        ("a Level subclass", {**ok, "levels": [*lv, sub]}),
        ("a sparse level", {**ok, "levels": [*lv, sparse_level]}),
        ("a NaN level (check=False)", {**ok, "levels": [*lv, nan_level]}),
        ("no levels", {**ok, "levels": []}),
        ("one Level, not a list", {**ok, "levels": lv[0]}),
        ("too many inputs", {"levels": [hqp.Level(A=np.eye(COMPILED_UP_TO + 1), b=np.ones(COMPILED_UP_TO + 1))]}),
    ]


@pytest.mark.parametrize(("what", "kwargs"), _spoiled(), ids=[w for w, _ in _spoiled()])
def test_what_the_check_would_refuse_or_change_is_left_to_it(what, kwargs):
    kwargs = dict(kwargs)
    levels = kwargs.pop("levels")
    assert _in_place(levels, kwargs.get("lb"), kwargs.get("ub"), kwargs.get("G"), kwargs.get("h")) is None
    # the solver's answer, or its error, is then the checked path's
    expected, error = _checked_outcome(levels, kwargs)
    if error is not None:
        with pytest.raises(type(error)) as raised:
            SOLVER.solve(levels, **kwargs)
        assert str(raised.value) == str(error)
        return
    sol = SOLVER.solve(levels, **kwargs)
    np.testing.assert_array_equal(sol.u, expected.u)
    assert sol.cascade == expected.cascade


def _checked_outcome(levels, kwargs):
    """The checked path's Solution, or the error it raises."""
    try:
        return SOLVER.solve_hierarchy(build_hierarchy(levels, **kwargs)), None
    except hqp.HQPError as exc:
        return None, exc


@pytest.mark.parametrize(
    "sides",
    ["an entry of each side", "lb infinite everywhere", "ub infinite everywhere", "both infinite everywhere"],
)
def test_a_sides_own_infinity_is_taken_and_answered_as_the_checked_box(sides):
    """lb -inf or ub +inf: that input unbounded on that side (a control point with no omega_max, say). The entry
    takes them, and its answer is the checked hierarchy's through the levels' views, to the bit; infinite
    everywhere on both sides, the check makes no box of them, and neither does the entry."""
    lb, ub = CASE.lb.copy(), CASE.ub.copy()
    if sides == "an entry of each side":
        lb[0], ub[-1] = -np.inf, np.inf
    if sides in ("lb infinite everywhere", "both infinite everywhere"):
        lb[:] = -np.inf
    if sides in ("ub infinite everywhere", "both infinite everywhere"):
        ub[:] = np.inf
    levels = CASE.levels()
    read, checked = _in_place(levels, lb, ub, CASE.G0, CASE.h0), _checked(levels, lb, ub, CASE.G0, CASE.h0)
    _assert_same_answer(read, checked)
    if sides == "both infinite everywhere":  # and that is the unbounded hierarchy's answer
        free = _in_place(levels, None, None, CASE.G0, CASE.h0)
        assert type(free) is type(read)
        if not isinstance(free, Declined):
            assert free.u.tobytes() == read.u.tobytes()


def test_the_unspoiled_arguments_are_taken():
    """The spoiled cases above are refused for what was spoiled: the same arguments as they were are taken."""
    assert _in_place(CASE.levels(), CASE.lb, CASE.ub, CASE.G0, CASE.h0) is not None
    assert _in_place(tuple(CASE.levels()), CASE.lb, CASE.ub, None, None) is not None


def test_levels_from_a_generator_are_checked_and_solved_as_a_list():
    lv = CASE.levels()
    assert _in_place((level for level in lv), CASE.lb, CASE.ub, None, None) is None
    sol = SOLVER.solve((level for level in lv), lb=CASE.lb, ub=CASE.ub)
    assert sol.u.tobytes() == SOLVER.solve(lv, lb=CASE.lb, ub=CASE.ub).u.tobytes()


def test_a_decline_is_solved_by_the_general_cascade_and_said():
    from hqp.bench.overhead import BOUND, paper_levels

    levels, lb, ub = paper_levels(), np.full(2, -BOUND), np.full(2, BOUND)
    tight = hqp.HierarchySolver("hqp", "daqp", iter_limit=1)
    sol = tight.solve(levels, lb=lb, ub=ub)
    ref = tight.solve_hierarchy(build_hierarchy(levels, lb=lb, ub=ub))
    assert sol.cascade == ref.cascade == "dense (the small cascade declined)"
    assert sol.declined == ref.declined
    assert sol.declined.startswith("level 0: DAQP's exit flag -")
    np.testing.assert_array_equal(sol.u, ref.u)


_MUTATIONS = (
    "nan",
    "inf",
    "-inf",
    "float32",
    "list",
    "column",
    "longer",
    "shorter",
    "strided",
    "none",
    "scalar",
)


def _mutated(value, how, rng):
    """``value`` (an array) spoiled one way."""
    if how == "none":
        return None
    if how == "scalar":
        return float(value.flat[0]) if value.size else 0.0
    if how == "list":
        return value.tolist()
    if how == "float32":
        return value.astype(np.float32)
    if how == "column":
        return value.reshape(-1, 1) if value.ndim == 1 else value.reshape(value.shape[0], value.shape[1], 1)
    if how == "longer":
        return np.concatenate([value, value[:1]]) if value.shape[0] else np.zeros((1, *value.shape[1:]))
    if how == "shorter":
        return value[:-1]
    if how == "strided":
        return np.repeat(value, 2, axis=0)[::2]  # the same values, not contiguous
    out = value.copy()
    if out.size:
        out.flat[int(rng.integers(out.size))] = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf}[how]
    return out


@settings(max_examples=300, deadline=None)
@given(
    case=hierarchies(hard_rows=True, max_n=6),
    which=st.sampled_from(["lb", "ub", "G", "h"]),
    how=st.sampled_from(_MUTATIONS),
    seed=st.integers(0, 2**16),
)
def test_it_never_takes_arguments_the_check_refuses(case, which, how, seed):
    """Any one bound or hard-row argument spoiled: where build_hierarchy refuses it, the entry does not take it."""
    kwargs = {"lb": case.lb, "ub": case.ub, "G": case.G0, "h": case.h0}
    if kwargs[which] is None:
        return
    kwargs[which] = _mutated(kwargs[which], how, np.random.default_rng(seed))
    levels = case.levels()
    try:
        build_hierarchy(levels, **kwargs)
    except hqp.InputError:
        assert _in_place(levels, kwargs["lb"], kwargs["ub"], kwargs["G"], kwargs["h"]) is None
        with pytest.raises(hqp.InputError):
            SOLVER.solve(levels, **kwargs)
        return
    # taken by the check: the solver's answer is the checked path's, whichever path read it
    sol = SOLVER.solve(levels, **kwargs)
    ref = SOLVER.solve_hierarchy(build_hierarchy(levels, **kwargs))
    assert sol.u.tobytes() == ref.u.tobytes()
    assert (sol.cascade, sol.recovered) == (ref.cascade, ref.recovered)


@pytest.mark.parametrize("compiled", ["1", "0"])
@pytest.mark.parametrize("n", [3, 12])
def test_one_side_of_the_box_holds_on_the_small_cascades(n, compiled, monkeypatch):
    """lb alone, or ub alone: the other side is infinite (until 2026-12-21 the compiled cascade dropped an ub given
    alone, and the Python one failed on it with an AttributeError)."""
    monkeypatch.setenv("HQP_COMPILED", compiled)
    solver = hqp.HierarchySolver("hqp", "daqp")
    levels = [hqp.Level(A=np.eye(n), b=np.ones(n))]  # u = 1 asked; the closed form of one side is the clipped 1
    for kwargs, expected in (({"ub": np.full(n, 0.5)}, 0.5), ({"lb": np.full(n, 1.5)}, 1.5)):
        for sol in (solver.solve(levels, **kwargs), solver.solve_hierarchy(build_hierarchy(levels, **kwargs))):
            np.testing.assert_allclose(sol.u, np.full(n, expected), atol=1e-9)
            if n <= 8 or compiled == "1":
                assert sol.cascade.startswith("small"), sol.cascade


def test_more_levels_than_a_call_keeps_on_the_stack_are_read_and_solved():
    """Past 16 levels the extension's per-call state is allocated: the same answer both entries, and the
    lexicographic optimum as the general cascade on Clarabel finds it (another back-end, another cascade)."""
    rng = np.random.default_rng(5)
    levels = [
        hqp.Level(A=rng.normal(size=(1, 6)), b=rng.normal(size=1), G=rng.normal(size=(1, 6)), h=rng.normal(size=1))
        for _ in range(40)
    ]
    lb, ub = -np.ones(6), np.ones(6)
    sol = SOLVER.solve(levels, lb=lb, ub=ub)
    assert sol.cascade == SMALL_COMPILED
    ref = SOLVER.solve_hierarchy(build_hierarchy(levels, lb=lb, ub=ub))
    assert sol.u.tobytes() == ref.u.tobytes()
    other = hqp.HierarchySolver("hqp", "clarabel").solve(levels, lb=lb, ub=ub)
    np.testing.assert_allclose(sol.costs, other.costs, atol=1e-6)


RETRY = compiled_cascade.compiled_retry(SOLVER._attempts.backend)
RAW = compiled_setup(NATIVE, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=SOLVER.rcond, retry=RETRY)
MADE = compiled_setup(
    NATIVE, PRESET.tolerance, PRESET.gap, epsilon=EPSILON, rcond=SOLVER.rcond, retry=RETRY, solver="daqp"
)


def _assert_made_as_the_answer_says(levels, lb, ub, G, h):
    """The extension's Solution (a setup with a Reply) against the Answer tuple of the same solve, field by field:
    the values the Python path built from that tuple, the dataclass's defaults for the rest."""
    raw = compiled_cascade.solve_levels(levels, lb, ub, G, h, RAW)
    sol = compiled_cascade.solve_levels(levels, lb, ub, G, h, MADE)
    if type(raw) is not tuple:
        assert sol == raw  # declined, or not read in place: the same either way
        return False
    u, codes, _, iterations, retried = raw
    used, optimised = compiled_cascade.labels(codes)
    expected = {
        "method": "hqp",
        "solver": "daqp",
        "status": hqp.Status.OPTIMAL,
        "inputs": tuple(levels),
        "optimised": list(optimised),
        "iterations": iterations,
        "recovered": compiled_cascade.recoveries(retried, levels, RETRY),
        "level_solvers": used,
        "cascade": SMALL_COMPILED,
    }
    assert type(sol) is hqp.Solution
    assert sol.u.tobytes() == u.tobytes()
    assert sol.u.dtype == np.float64
    for f in dataclasses.fields(hqp.Solution):
        if f.name in ("u", "build_time", "solve_time"):
            continue
        want = expected.get(f.name, f.default)
        assert getattr(sol, f.name) == want, f.name
        assert type(getattr(sol, f.name)) is type(want), f.name
    assert (sol.solve_time > 0.0) == ("daqp" in used)  # DAQP's own time
    assert sol.build_time == 0.0  # the caller's to set
    assert [r.name for r in sol.levels] == [lv.name or f"level {k}" for k, lv in enumerate(levels)]
    return bool(retried)


@settings(max_examples=100, deadline=None)
@given(case=hierarchies(hard_rows=True, max_n=12), exponents=st.lists(st.integers(-30, 30), min_size=4, max_size=4))
def test_the_solution_the_extension_makes_is_the_one_its_answer_gives(case, exponents):
    levels = _scaled_levels(case, exponents, weighted=True)
    _assert_made_as_the_answer_says(levels, case.lb, case.ub, case.G0, case.h0)


def test_the_solution_the_extension_makes_records_its_retries_as_recoveries():
    from hqp.bench.problems import feasible_problem

    retried = 0
    for seed in range(92000, 92040):  # seeds no other test uses; DAQP misses some of their levels
        hr = feasible_problem(seed).hierarchies[0]
        bounds = hr.bounds()
        retried += _assert_made_as_the_answer_says(
            hr.as_levels(), bounds.get("lb"), bounds.get("ub"), bounds.get("G"), bounds.get("h")
        )
    assert retried >= 3, retried  # the records are made, not only allowed
