"""hqp.solve keeps a solver per thread and arguments: each call starts cold, as a new solver's would."""

import threading

import numpy as np
from strategies import make_case

import hqp


def _cases(seed, count=6):
    rng = np.random.default_rng(seed)
    return [make_case(rng, hard_rows=False, max_n=10) for _ in range(count)]


def test_each_one_shot_call_is_a_new_solvers_answer_bit_for_bit():
    # OSQP warm-starts a persistent solver from its last answer: a kept solver not reset would differ
    cases = _cases(17)
    for solver in ("osqp", "daqp"):
        for case in cases + cases[::-1]:
            kept = hqp.solve(case.levels(), solver=solver, lb=case.lb, ub=case.ub)
            fresh = hqp.HierarchySolver("hqp", solver).solve(case.levels(), lb=case.lb, ub=case.ub)
            assert kept.u.tobytes() == fresh.u.tobytes(), solver
            assert kept.level_solvers == fresh.level_solvers


def test_a_warm_solver_differs_so_the_test_above_can_fail():
    """The same sequence through one persistent OSQP solver does not give a fresh solver's bits everywhere."""
    cases = _cases(17)
    warm = hqp.HierarchySolver("hqp", "osqp")
    same = []
    for case in cases + cases[::-1]:
        u = warm.solve(case.levels(), lb=case.lb, ub=case.ub).u
        fresh = hqp.HierarchySolver("hqp", "osqp").solve(case.levels(), lb=case.lb, ub=case.ub).u
        same.append(u.tobytes() == fresh.tobytes())
    assert not all(same)


def test_unhashable_options_and_other_threads_get_their_own_solver():
    case = _cases(3, 1)[0]
    expected = hqp.HierarchySolver("hqp", "daqp", fallbacks=["quadprog"]).solve(case.levels(), lb=case.lb, ub=case.ub)
    listed = hqp.solve(case.levels(), solver="daqp", fallbacks=["quadprog"], lb=case.lb, ub=case.ub)  # a list
    np.testing.assert_array_equal(listed.u, expected.u)
    results = []

    def other():
        results.append(hqp.solve(case.levels(), solver="daqp", lb=case.lb, ub=case.ub).u)

    thread = threading.Thread(target=other)
    thread.start()
    thread.join()
    np.testing.assert_array_equal(results[0], expected.u)
