"""An independent certificate of the lexicographic optimum, written apart from hqp's code.

For a candidate ``u`` and each level ``k``: the least cost level ``k`` could reach while
every level above keeps what ``u`` gives it. One QP per level over ``(u, w)`` in the
original variables (no null-space parameterisation, no back-end hqp's default path
uses): the levels above keep their equality residuals and the values of the
inequality rows they violate as *explicit* equality constraints (an orthonormal row
basis, scipy), the rows they meet stay met (``<= max(h, G u) + delta``), the hard
constraints hold (relaxed by ``delta``).

Why the violated rows are equalities: a level's residual vector at its optimum is
unique (its cost is strictly convex in that vector), so every point that keeps the
level optimal has the same ``g_i u`` on each violated row. Holding them as the
inequality ``g_i u <= h_i + w_i`` instead makes a set with no interior, on which the
interior-point reference itself stalls.

The QPs go to Clarabel (interior point; "almost solved" is taken when the point's
constraints hold), then quadprog, PIQP and ProxQP, at tight tolerances; when none meets
the constraints to FEASIBLE, the same QP with the equalities eliminated (``u = u_0 + N y``,
``N`` a scipy null-space basis) goes down the same chain. A QP none of them solves is an
error that lists each one's miss (never a silent pass).
"""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
import scipy.linalg

#: an inequality row violated by more than this (relative to 1 + |h|) at u is held as an equality
VIOLATED = 1e-8
#: a reference point may violate its constraints by this much (relative to 1 + its largest
#: right-hand side). A violation makes the certificate stricter, never looser: where the rows
#: above are nearly degenerate, a held row relaxed by 4e-9 bought a lower level 5e-5 of cost
#: (seed 37 of the random set), so the bound is as tight as Clarabel reaches (it stops at
#: 7e-10 on some of them)
FEASIBLE = 1e-9


def level_cost(A, b, G, h, u):
    res = A @ u - b
    viol = np.maximum(G @ u - h, 0.0)
    return 0.5 * float(res @ res + viol @ viol)


def _violation(problem, x):
    v = 0.0
    if problem.G is not None:
        v = max(v, float(np.max(problem.G @ x - problem.h, initial=0.0)))
    if problem.A is not None:
        v = max(v, float(np.max(np.abs(problem.A @ x - problem.b), initial=0.0)))
    if problem.lb is not None:
        v = max(v, float(np.max(problem.lb - x)), float(np.max(x - problem.ub)))
    return v


def _eliminated(problem):
    """The QP with its equality rows eliminated: ``x = x0 + N y``; returns it and ``(x0, N)``."""
    A, b = problem.A, problem.b
    x0 = np.linalg.lstsq(A, b, rcond=None)[0]
    N = scipy.linalg.null_space(A)
    P = N.T @ problem.P @ N
    q = N.T @ (problem.P @ x0 + problem.q)
    G = h = None
    rows, rhs = [], []
    if problem.G is not None:
        rows.append(problem.G @ N)
        rhs.append(problem.h - problem.G @ x0)
    if problem.lb is not None:
        finite = np.isfinite(problem.lb)
        rows.append(-N[finite])
        rhs.append(x0[finite] - problem.lb[finite])
    if problem.ub is not None:
        finite = np.isfinite(problem.ub)
        rows.append(N[finite])
        rhs.append(problem.ub[finite] - x0[finite])
    if rows:
        G, h = np.vstack(rows), np.concatenate(rhs)
    return qpsolvers.Problem(0.5 * (P + P.T), q, G, h), (x0, N)


#: the reference chain, tried in order on the QP and then on its equality-eliminated form:
#: two interior-point methods, an active-set method and a proximal method, so a QP one of
#: them stalls on (a CPU's kernels change where an ill-conditioned one stops) goes to another
REFERENCE = ["clarabel", "quadprog", "piqp", "proxqp"]


def _solve_accurately(problem):
    misses = []
    x = _first_accurate(problem, REFERENCE, misses)
    if x is None and problem.A is not None:
        reduced, (x0, N) = _eliminated(problem)
        y = _first_accurate(reduced, REFERENCE, misses, tag="eliminated ")
        if y is not None:
            v = _violation(problem, x0 + N @ y)
            if v <= FEASIBLE * _scale(problem):
                x = x0 + N @ y
            else:
                misses.append(f"eliminated answer violates the QP by {v:.1e}")
    if x is None:
        raise AssertionError("reference QP not solved by any reference solver: " + "; ".join(misses))
    return x


def _scale(problem):
    return (
        1.0 + max(float(np.max(np.abs(v), initial=0.0)) for v in (problem.h, problem.b) if v is not None)
        if (problem.h is not None or problem.b is not None)
        else 1.0
    )


def _first_accurate(problem, solvers, misses, tag=""):
    """The first answer among ``solvers`` that meets the QP's constraints to FEASIBLE; misses are noted."""
    attempts = {
        "clarabel": dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=500),
        "quadprog": {},
        "piqp": dict(eps_abs=1e-10, eps_rel=0.0, check_duality_gap=True, max_iter=1000),
        "proxqp": dict(eps_abs=1e-11, eps_rel=0.0, max_iter=100_000, check_duality_gap=True),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for solver in solvers:
            try:
                sol = qpsolvers.solve_problem(problem, solver=solver, **attempts[solver])
            except Exception as error:  # a reference that raises is one more miss, said below
                misses.append(f"{tag}{solver} raised {type(error).__name__}")
                continue
            x = sol.x
            if x is None or not np.all(np.isfinite(x)):
                misses.append(f"{tag}{solver} gave no finite x")
                continue
            almost = solver == "clarabel" and str(sol.extras.get("status")) == "AlmostSolved"
            v = _violation(problem, x)
            if (sol.found or almost) and v <= FEASIBLE * _scale(problem):
                return x
            misses.append(f"{tag}{solver} found={sol.found} violation {v:.1e}")
    return None


def conditional_optima(levels, n, u, lb=None, ub=None, G0=None, h0=None, delta=0.0, eps=1e-10):
    """For each level k, the least cost it could reach while the levels above keep what ``u`` gives them.

    ``u`` is lexicographically optimal within ``tol`` iff it is feasible and each level's
    cost at ``u`` is at most the returned optimum + ``tol``: a certificate that does not
    depend on how sensitive a lower level is to tiny changes of the levels above it.
    """
    held_eq = np.zeros((0, n))
    held_G, held_h = [], []
    best = []
    for A, b, G, h in levels:
        _m, p = A.shape[0], G.shape[0]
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
        fixed = [held_eq, A]
        if p:
            v = G @ u - h
            violated = v > VIOLATED * (1 + np.abs(h))
            fixed.append(G[violated])
            if (~violated).any():
                held_G.append(G[~violated])
                held_h.append(np.maximum(h, G @ u)[~violated] + delta)
        stacked = np.vstack(fixed)
        if stacked.shape[0]:
            norms = np.linalg.norm(stacked, axis=1)
            stacked = stacked[norms > 0] / norms[norms > 0, None]
            held_eq = scipy.linalg.orth(stacked.T, rcond=1e-10).T if stacked.shape[0] else held_eq
    return np.array(best)
