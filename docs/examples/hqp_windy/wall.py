r"""A straight wall as an obstacle geometry: the half-plane :math:`\hat n^T (p - p_0) \le 0` is solid.

Its signed distance is exact and smooth everywhere: :math:`\sigma = \hat n^T (p - p_0)`,
:math:`\nabla\sigma = \hat n` (``normal`` points away from the wall, into the free side).
"""

from __future__ import annotations

import numpy as np

from hqp.geometry import Geometry


class Wall(Geometry):
    """The wall through ``point`` [m] whose free side is toward ``normal`` (any length; made unit)."""

    def __init__(self, point, normal) -> None:
        self.point = np.asarray(point, dtype=np.float64)
        n = np.asarray(normal, dtype=np.float64)
        self.normal = n / np.linalg.norm(n)

    def signed_distance(self, p):
        return float(self.normal @ (np.asarray(p, dtype=np.float64) - self.point)), self.normal
