"""Names that mean one thing: the renamed ones still read, with a warning, and give what the new ones give."""

import re
from pathlib import Path

import numpy as np
import pytest

import hqp
from hqp.mission import parse_mission
from hqp.mission.loader import warnings_of
from hqp.tasks import Constraint, Limit, MoveToGoal, PointState, SpeedPolygon

ROOT = Path(__file__).parent.parent
MOVE = (ROOT / "missions" / "move_to_goal.yaml").read_text()
POINT = PointState(np.array([0.1, 0.0]), np.eye(2))


def test_a_limit_gives_a_constraint_and_an_old_style_limit_still_reads():
    polygon = SpeedPolygon(v_max=0.1, sides=8)
    G, h = polygon.constraint(POINT)
    assert isinstance(polygon.constraint(POINT), Constraint)
    # every vertex of the inscribed polygon is on the circle |u| = v_max, and inside the rows
    angles = (np.arange(8) + 0.5) * 2 * np.pi / 8
    vertices = 0.1 * np.column_stack((np.cos(angles), np.sin(angles)))
    assert np.all(h[:, None] + 1e-12 >= G @ vertices.T)

    class Old(Limit):  # a user's limit written before the rename
        def rows(self, point):
            return np.array([[1.0, 0.0]]), np.array([0.05])

    with pytest.warns(DeprecationWarning, match="constraint"):
        old = Old().constraint(POINT)
    assert old.G.tolist() == [[1.0, 0.0]]
    assert old.h.tolist() == [0.05]
    with pytest.warns(DeprecationWarning, match="constraint"):
        u = hqp.Controller([MoveToGoal(goal=(1.0, 0.0))], method="hqp", limits=[Old()]).solve(POINT).u
    assert u[0] == pytest.approx(0.05, abs=1e-9)  # the old limit binds: u_x <= 0.05 [m/s]


def test_a_level_report_says_violation_and_slack_still_reads():
    level = hqp.Level(G=[[1.0, 0.0]], h=[-1.0])  # u_x <= -1
    sol = hqp.solve([hqp.Level(A=np.eye(2), b=[0.0, 0.0]), level], method="hqp")
    assert np.allclose(sol.levels[1].violation, np.maximum(0.0, sol.u[0] + 1.0))
    with pytest.warns(DeprecationWarning, match="violation"):
        np.testing.assert_array_equal(sol.levels[1].slack, sol.levels[1].violation)


def test_the_status_is_an_enum_and_reads_as_its_old_text():
    sol = hqp.solve([hqp.Level(A=np.eye(2), b=[1.0, 0.0])], method="nsb", lb=[-0.5, -1], ub=[0.5, 1])
    assert sol.status is hqp.Status.SATURATED
    assert sol.status == "optimal (saturated)"
    assert sol.saturated
    assert hqp.solve([hqp.Level(A=np.eye(2), b=[0.1, 0.0])], method="nsb").status is hqp.Status.OPTIMAL
    assert not sol.activation_unsettled


def test_coordination_alphas_and_the_old_weights_give_the_same_mission():
    new = parse_mission(MOVE)
    assert new.coordination.alphas == {"obstacle_avoidance": 1.2, "move_to_goal": 0.4}
    assert not any("coordination.weights" in w for w in warnings_of(new))
    old = parse_mission(re.sub(r"^  alphas:", "  weights:", MOVE, count=1, flags=re.M))
    assert old.coordination.alphas == new.coordination.alphas
    assert "coordination.weights: now coordination.alphas" in warnings_of(old)[0]
    with pytest.raises(hqp.InputError, match="alphas or weights"):
        parse_mission(MOVE.replace("coordination:\n", "coordination:\n  weights: {move_to_goal: 1.0}\n", 1))
