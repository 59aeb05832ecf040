"""An independent certificate of the lexicographic optimum, written apart from hqp's code.

Each level is one QP over ``(u, w)`` in the original variables (no null-space
parameterisation): the equality rows of the levels above are *explicit* equality
constraints (reduced to an orthonormal row basis with scipy), their inequality rows
are held at their slack; the back-end is Clarabel (an interior-point method hqp's
fast paths do not use) at tight tolerances, ProxQP as a fallback.
"""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
import scipy.linalg


def level_cost(A, b, G, h, u):
    res = A @ u - b
    viol = np.maximum(G @ u - h, 0.0)
    return 0.5 * float(res @ res + viol @ viol)


# interior point first (a method hqp's fast paths do not use), then a proximal method
_ATTEMPTS = [
    ("clarabel", dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=500)),
    ("clarabel", dict(tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8, max_iter=500)),
    ("proxqp", dict(eps_abs=1e-10, eps_rel=0.0, max_iter=100_000)),
]


def _solve_accurately(problem):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for solver, settings in _ATTEMPTS:
            sol = qpsolvers.solve_problem(problem, solver=solver, **settings)
            if sol.found and sol.x is not None:
                return sol.x
    raise AssertionError("reference QP not solved by any reference solver")


def conditional_optima(levels, n, u, lb=None, ub=None, G0=None, h0=None, delta=1e-9, eps=1e-12):
    """For each level k, the least cost it could reach while the levels above keep what ``u`` gives them.

    The higher levels' equality rows are held at ``A_j u`` and their inequality rows at
    ``max(h_j, G_j u) + delta``; hard constraints are relaxed by ``delta`` too. ``u`` is
    lexicographically optimal within ``tol`` iff it is feasible and each level's cost at ``u``
    is at most the returned optimum + ``tol``: a certificate that does not depend on how
    sensitive a lower level is to tiny changes of the levels above it.
    """
    held_eq = np.zeros((0, n))
    held_G, held_h = [], []
    best = []
    for A, b, G, h in levels:
        m, p = A.shape[0], G.shape[0]
        nx = n + p
        P = np.zeros((nx, nx))
        P[:n, :n] = A.T @ A + eps * np.eye(n)
        P[n:, n:] = np.eye(p)
        q = np.concatenate([-(A.T @ b), np.zeros(p)])
        rows = [np.hstack([G, -np.eye(p)])] if p else []
        rhs = [h] if p else []
        for Gj, hj in zip(held_G, held_h):
            rows.append(np.hstack([Gj, np.zeros((Gj.shape[0], p))]))
            rhs.append(hj)
        if G0 is not None:
            rows.append(np.hstack([G0, np.zeros((G0.shape[0], p))]))
            rhs.append(np.maximum(h0, G0 @ u) + delta)
        Aeq = beq = None
        if held_eq.shape[0]:
            Aeq = np.hstack([held_eq, np.zeros((held_eq.shape[0], p))])
            beq = held_eq @ u
        lbx = None if lb is None else np.concatenate([np.minimum(lb, u) - delta, np.full(p, -np.inf)])
        ubx = None if ub is None else np.concatenate([np.maximum(ub, u) + delta, np.full(p, np.inf)])
        problem = qpsolvers.Problem(
            P, q, np.vstack(rows) if rows else None, np.concatenate(rhs) if rhs else None, Aeq, beq, lbx, ubx
        )
        x = _solve_accurately(problem)
        best.append(level_cost(A, b, G, h, x[:n]))
        if m:
            held_eq = scipy.linalg.orth(np.vstack([held_eq, A]).T, rcond=1e-10).T
        if p:
            held_G.append(G)
            held_h.append(np.maximum(h, G @ u) + delta)
    return np.array(best)
