"""BLAS threads during a solve, and the dense or sparse path chosen by size and density."""

import numpy as np
import pytest
from threadpoolctl import threadpool_info

import hqp
from hqp import threads
from hqp.backends import QP, Backend, QPResult, make_backend
from hqp.bench.problems import team_hierarchy_levels
from hqp.bench.scaling import random_sparse_levels


class Counting(Backend):
    """DAQP, noting how many BLAS threads each call ran under."""

    name = "counting"

    def __init__(self):
        super().__init__()
        self.inner = make_backend("daqp", "high", {})[0]
        self.seen: list[int] = []

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        self.seen.append(max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"))
        return self.inner.solve(qp, slot)


def blas_threads_now() -> int:
    return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")


def test_a_large_solve_runs_on_one_blas_thread_and_gives_the_threads_back():
    before = blas_threads_now()
    levels, lb, ub = team_hierarchy_levels(10)  # n = 20: at or above the limit's size
    backend = Counting()
    hqp.solve([hqp.Level(A=lv.A, b=lv.b, G=lv.G, h=lv.h) for lv in levels], solver=backend, lb=lb, ub=ub)
    assert set(backend.seen) == {1}
    assert blas_threads_now() == before


def test_blas_left_as_it_is_on_request_and_for_small_solves():
    before = blas_threads_now()
    levels, lb, ub = team_hierarchy_levels(10)
    backend = Counting()
    hqp.HierarchySolver("hqp", backend, blas_threads=None).solve(levels, lb=lb, ub=ub)
    assert set(backend.seen) == {before}
    small = Counting()
    hqp.solve([hqp.Level(A=np.eye(2), b=[1.0, 2.0])], solver=small, lb=[-1, -1], ub=[1, 1])
    assert set(small.seen) == {before}  # two inputs: under the limit's size, no context entered


def test_the_process_default_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv("HQP_BLAS_THREADS", "all")
    assert hqp.HierarchySolver("hqp").blas_threads is None
    monkeypatch.setenv("HQP_BLAS_THREADS", "2")
    assert hqp.HierarchySolver("hqp").blas_threads == 2
    monkeypatch.setenv("HQP_BLAS_THREADS", "many")
    with pytest.raises(hqp.InputError, match="HQP_BLAS_THREADS: expected a number of threads or 'all', found 'many'"):
        hqp.HierarchySolver("hqp")
    with pytest.raises(hqp.InputError, match="blas_threads must be an integer >= 1 or None"):
        hqp.HierarchySolver("hqp", blas_threads=0)


def test_auto_takes_the_sparse_path_for_sparse_rows_only():
    auto = hqp.HierarchySolver("hqp")
    team, lb, ub = team_hierarchy_levels(100)  # n = 200, pair and formation rows of 2 to 4 nonzeros
    assert auto.uses_sparse(hqp.problem.build_hierarchy(team, lb=lb, ub=ub))
    dense, lb, ub = random_sparse_levels(200, 200)  # every row full
    assert not auto.uses_sparse(hqp.problem.build_hierarchy(dense, lb=lb, ub=ub))
    thin, lb, ub = random_sparse_levels(200, 4)
    assert auto.uses_sparse(hqp.problem.build_hierarchy(thin, lb=lb, ub=ub))
    small, lb, ub = random_sparse_levels(60, 2)  # below 100 variables: dense, however sparse
    assert not auto.uses_sparse(hqp.problem.build_hierarchy(small, lb=lb, ub=ub))


def test_the_limit_is_only_taken_from_its_size_on():
    assert threads.limit(threads.LIMIT_FROM - 1, 1).__class__.__name__ == "nullcontext"
    assert threads.limit(threads.LIMIT_FROM, None).__class__.__name__ == "nullcontext"


def test_the_limit_sets_each_library_and_gives_its_own_count_back_after_an_error():
    before = blas_threads_now()
    seen = []

    def limited_then_failing():
        with threads.limit(threads.LIMIT_FROM, 1):
            seen.append(blas_threads_now())
            with threads.limit(threads.LIMIT_FROM, 2):  # inside a limit: the outer one stands
                seen.append(blas_threads_now())
            raise RuntimeError("inside")

    with pytest.raises(RuntimeError, match="inside"):
        limited_then_failing()
    assert seen == [1, 1]
    assert blas_threads_now() == before


def test_the_compiled_small_cascade_and_the_sparse_one_take_no_limit_the_general_one_does(monkeypatch):
    from hqp.methods import compiled_cascade

    levels, lb, ub = team_hierarchy_levels(10)  # n = 20, dense: the compiled cascade's when it is built
    hierarchy = hqp.problem.build_hierarchy(levels, lb=lb, ub=ub)
    solver = hqp.HierarchySolver("hqp", "daqp")
    assert solver._calls_no_blas(hierarchy) == compiled_cascade.available()
    expected = "small (compiled)" if compiled_cascade.available() else "dense"
    assert solver.solve(levels, lb=lb, ub=ub).cascade == expected
    monkeypatch.setenv("HQP_COMPILED", "0")
    assert not hqp.HierarchySolver("hqp", "daqp")._calls_no_blas(hierarchy)  # the general cascade: BLAS
    assert not hqp.HierarchySolver("hqp", "quadprog")._calls_no_blas(hierarchy)


def test_a_stop_while_the_limit_is_set_gives_back_what_it_set(monkeypatch):
    """A signal that lands between two libraries' counts: the first's given back, no limit left marked as set."""

    class Library:
        def __init__(self, count, fail=False):
            self.count, self.fail = count, fail

        def get_num_threads(self):
            return self.count

        def set_num_threads(self, count):
            if self.fail:
                raise KeyboardInterrupt
            self.count = count

    first, second = Library(2), Library(2, fail=True)
    monkeypatch.setattr(threads, "_blas_libraries", lambda: (first, second))
    with pytest.raises(KeyboardInterrupt):
        threads.limit(threads.LIMIT_FROM, 1).__enter__()
    assert first.count == 2
    assert threads.limit(threads.LIMIT_FROM, 1).__class__.__name__ != "nullcontext"  # not marked as inside one
    unknown = Library(None)
    monkeypatch.setattr(threads, "_blas_libraries", lambda: (unknown,))
    with threads.limit(threads.LIMIT_FROM, 1):
        assert unknown.count is None  # a library that cannot say its count is left alone
