"""Random hierarchies for property tests: conflicts, dependent rows, inequalities, bounds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

import hqp


@dataclass
class Case:
    n: int
    rows: list  # (A, b, G, h) per level
    lb: np.ndarray | None
    ub: np.ndarray | None
    G0: np.ndarray | None
    h0: np.ndarray | None

    def levels(self):
        return [hqp.Level(A=A, b=b, G=G, h=h, name=f"L{k}") for k, (A, b, G, h) in enumerate(self.rows)]


def make_case(rng, *, inequalities=True, bounds=True, hard_rows=True, max_n=6, max_levels=4) -> Case:
    """A random hierarchy: 2..max_n variables, 1..max_levels levels, some rows dependent."""
    n = int(rng.integers(2, max_n + 1))
    K = int(rng.integers(1, max_levels + 1))
    rows, previous = [], []
    for _ in range(K):
        m = int(rng.integers(0, 4))
        p = int(rng.integers(0, 3)) if inequalities else 0
        if m + p == 0:
            m = 1
        A = rng.standard_normal((m, n))
        if m and rng.random() < 0.5:  # a row dependent on rows above or beside it
            pool = np.vstack([*previous, A[:-1]])
            if pool.shape[0]:
                A[-1] = rng.standard_normal(pool.shape[0]) @ pool
        if m > 1 and rng.random() < 0.3:  # rank deficiency inside the level
            A[0] = A[-1] * rng.uniform(0.5, 2.0)
        rows.append((A, rng.standard_normal(m) * 2.0, rng.standard_normal((p, n)), rng.standard_normal(p)))
        previous.append(A)
    lb = ub = None
    if bounds and rng.random() < 0.5:
        lb, ub = -rng.uniform(0.3, 2.0, n), rng.uniform(0.3, 2.0, n)
    G0 = h0 = None
    if hard_rows and rng.random() < 0.5:
        G0, h0 = rng.standard_normal((2, n)), rng.uniform(0.1, 1.0, 2)  # u = 0 strictly feasible
    return Case(n, rows, lb, ub, G0, h0)


@st.composite
def hierarchies(draw, **flags):
    return make_case(np.random.default_rng(draw(st.integers(0, 2**32 - 1))), **flags)
