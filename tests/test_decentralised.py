"""Decentralised solving: each robot's share of the team's rows, the team-wide estimate, the flock run both ways.

The shares are checked against the central pair rows (:class:`hqp.tasks.RobotClearance`,
``RobotAvoidance``) on the same robots; the team-wide estimate against ``method="nsb"`` on
the team's own levels; the decentralised flock against the central one, from the trace.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import hqp
import hqp.tasks.team as team_module
from hqp.cli import main
from hqp.mission import load_mission
from hqp.sim import simulation_for
from hqp.sim.decentralised import DecentralisedControl
from hqp.sim.team_outputs import closest_pair
from hqp.tasks import (
    Barycenter,
    Formation,
    PointState,
    RobotAvoidance,
    RobotClearance,
    Spread,
    TeamState,
    stack,
)
from hqp.tasks.shares import NeighbourAvoidance, NeighbourClearance, team_velocity

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
FLOCK = MISSIONS / "flock.yaml"
OBSTACLES = np.array([[1.20, 0.25], [1.30, -0.20], [1.60, 0.05], [1.90, 0.30], [1.90, -0.25]])

finite = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, (2, 2), elements=st.floats(-0.1, 0.1)),
    arrays(np.float64, (2, 2, 2), elements=finite),
)
def test_each_robot_half_of_a_pair_row_sums_to_the_central_row(positions, jacobians):
    """Robot i's row beside robot j's is the central pair row; their right-hand sides add up to its own."""
    d = float(np.hypot(*(positions[0] - positions[1])))
    if d < 1e-6 or d >= 0.19:
        return
    points = [PointState(positions[k], jacobians[k]) for k in range(2)]
    team = TeamState.from_points(points)
    kw = {"safe_distance": 0.07, "detection_distance": 0.19, "gain": 2.0}
    central = RobotClearance(**kw).rows(team)
    halves = [NeighbourClearance(**kw, neighbours=positions[[1 - k]]).rows(points[k]) for k in range(2)]
    np.testing.assert_allclose(np.hstack([halves[0].G, halves[1].G]), central.G, atol=1e-12)
    np.testing.assert_allclose(halves[0].h + halves[1].h, central.h, atol=1e-12)
    central = RobotAvoidance(**kw).rows(team)  # the rows before the approaching rule
    halves = [NeighbourAvoidance(**kw, neighbours=positions[[1 - k]]).rows(points[k]) for k in range(2)]
    np.testing.assert_allclose(np.hstack([halves[0].A, halves[1].A]), central.A, atol=1e-12)
    np.testing.assert_allclose(halves[0].b + halves[1].b, central.b, atol=1e-12)


def test_a_neighbour_beyond_the_detection_distance_has_no_row():
    point = PointState(np.zeros(2), np.eye(2))
    near = np.array([[0.3, 0.0], [0.0, 0.08]])
    task = NeighbourClearance(safe_distance=0.05, detection_distance=0.10, neighbours=near)
    rows = task.rows(point)
    np.testing.assert_allclose(rows.G, [[0.0, 1.0]])  # -r_hat with r_hat = (0, -1): only the one at 8 cm
    np.testing.assert_allclose(rows.h, [0.5 * 1.0 * (0.08 - 0.05)])


@pytest.mark.parametrize("seed", [3, 11])
def test_team_velocity_is_eq6_over_the_team_levels(seed):
    """The shared estimate against method nsb on the team tasks' own levels, J_p = I (a different code path)."""
    rng = np.random.default_rng(seed)
    N = 7
    p = rng.uniform(-0.5, 0.5, (N, 2))
    offsets = rng.uniform(-0.3, 0.3, (N, 2))
    for levels in (
        [[Spread(variance=0.05, gain=0.5)], [Barycenter(goal=(2.0, -1.0), gain=0.3)]],
        [[Formation(offsets=offsets, gain=1.0)], [Barycenter(goal=(1.0, 1.0), gain=0.3)]],
    ):
        expected = hqp.solve(stack(TeamState.holonomic(p), levels), method="nsb").u.reshape(N, 2)
        np.testing.assert_allclose(team_velocity(levels, p), expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(64, 240), st.integers(0, 2**32 - 1), st.booleans())
def test_close_pairs_by_the_tree_are_those_of_all_pairs(N, seed, radii):
    """From TREE_FROM robots the pairs come from a k-d tree: the same pairs, order and numbers as all pairs."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 1.2, (N, 2))
    team = TeamState.holonomic(p)
    task = RobotClearance(safe_distance=0.05, detection_distance=0.12, radii=rng.uniform(0, 0.03, N) if radii else None)
    by_tree = task._close(team)
    saved = team_module.TREE_FROM
    team_module.TREE_FROM = 10**9
    try:
        by_all = task._close(team)
    finally:
        team_module.TREE_FROM = saved
    assert by_tree[0] == by_all[0]
    assert np.array_equal(by_tree[1], by_all[1]) and np.array_equal(by_tree[2], by_all[2])  # noqa: PT018


def test_closest_pair_against_all_distances():
    rng = np.random.default_rng(8)
    for _ in range(20):
        p = rng.uniform(0, 1, (rng.integers(2, 60), 2))
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        assert closest_pair(p) == pytest.approx(d[np.triu_indices(len(p), 1)].min(), rel=1e-12)


def _run(solving: str, duration: float):
    spec = load_mission(FLOCK, [f"coordination.solving={solving}", f"simulation.duration={duration}"])
    return np.array(simulation_for(spec).run().point)


def _margins(points: np.ndarray) -> tuple[float, float]:
    obstacle = float(np.linalg.norm(points[:, :, None, :] - OBSTACLES[None, None], axis=3).min())
    robots = min(closest_pair(p) for p in points)
    return obstacle, robots


def test_decentralised_flock_keeps_its_margins_and_follows_the_central_one():
    """12 s of the flock (the crossing of the obstacles begins): both margins kept, the barycenter near the central."""
    central, decentral = _run("central", 12.0), _run("decentralised", 12.0)
    obstacle, robots = _margins(decentral)
    assert obstacle >= 0.10 - 5e-4
    assert robots >= 0.07 - 5e-4
    gap = np.hypot(*(central.mean(axis=1) - decentral.mean(axis=1)).T).max()
    assert gap <= 0.30  # docs/teams.md: the halves of the pair rows slow the flock down, by about a tenth
    advance = decentral[-1].mean(axis=0)[0] - decentral[0].mean(axis=0)[0]
    assert advance >= 0.8 * (central[-1].mean(axis=0)[0] - central[0].mean(axis=0)[0])


@pytest.mark.slow
def test_decentralised_flock_arrives_where_the_central_one_does():
    central, decentral = _run("central", 60.0), _run("decentralised", 60.0)
    assert np.hypot(*(decentral[-1].mean(axis=0) - [3.0, 0.0])) <= 0.02
    assert np.hypot(*(decentral[-1].mean(axis=0) - central[-1].mean(axis=0))) <= 0.005
    obstacle, robots = _margins(decentral)
    assert obstacle >= 0.10 - 5e-4
    assert robots >= 0.07 - 5e-4


@pytest.mark.parametrize(
    ("mission", "sets", "expected"),
    [
        ("move_to_goal.yaml", [], "decentralised solving needs a team"),
        ("formation.yaml", ["coordination.method=layered"], "decentralised solving takes method hqp, nsb, strict"),
    ],
)
def test_decentralised_solving_refuses_what_it_cannot_split(mission, sets, expected):
    args = ["validate", str(MISSIONS / mission), "--set", "coordination.solving=decentralised"]
    for s in sets:
        args += ["--set", s]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    assert "coordination.solving" in res.output and expected in res.output  # noqa: PT018


def test_an_override_to_a_literal_scheme_is_refused(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            *("run", str(MISSIONS / "formation.yaml"), "--set", "coordination.solving=decentralised"),
            *("--coordination", "motor_schema", "--out", str(tmp_path), "--quiet"),
        ],
    )
    assert res.exit_code == 2, res.output
    assert "decentralised solving" in res.output


def _flock_near_obstacles(steps: int, batch: bool):
    """The 30-robot flock started 15 cm from o1 (its row in from the first step), ``steps`` steps."""
    spec = load_mission(
        FLOCK,
        [
            "coordination.solving=decentralised",
            "team.pattern.center=[0.75, 0.0]",
            f"simulation.duration={steps * 0.05}",
        ],
    )
    sim = simulation_for(spec)
    sim.control = DecentralisedControl(spec, "hqp", None, batch=batch)
    trace = sim.run()
    return np.array(trace.point), trace.active


def test_all_robots_at_once_give_each_robot_its_own_hierarchys_answer():
    """The block-diagonal batch (sparse cascade, piqp) against each robot's own cascade (daqp), step by step."""
    one_by_one, active = _flock_near_obstacles(10, batch=False)
    at_once, active_at_once = _flock_near_obstacles(10, batch=True)
    assert any("avoid_o1" in a for a in active)  # the obstacle rows are exercised
    assert active == active_at_once
    assert np.abs(at_once - one_by_one).max() <= 1e-7  # [m] after 10 steps: the back-ends' tolerances


def test_a_state_the_batch_cannot_build_is_solved_robot_by_robot_and_said(tmp_path):
    spec = load_mission(MISSIONS / "formation.yaml", ["coordination.solving=decentralised"])
    control = DecentralisedControl(spec, "nsb", None)
    assert all(b is None for b in control.batches.values())
    assert set(control.solving.values()) == {"robot by robot (a hierarchy each)"}
    with pytest.raises(hqp.InputError, match="cannot be solved at once: method nsb"):
        DecentralisedControl(spec, "nsb", None, batch=True)
    res = CliRunner().invoke(
        main,
        [
            *("run", str(FLOCK), "--set", "coordination.solving=decentralised"),
            *("--set", "simulation.duration=0.2", "--out", str(tmp_path), "--quiet"),
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["solving"] == {"cross": "all robots at once (one block-diagonal sparse hierarchy)"}


def test_a_robot_state_with_nan_is_an_error_naming_the_robot_not_a_traceback():
    spec = load_mission(FLOCK, ["coordination.solving=decentralised"])
    control = DecentralisedControl(spec, "hqp", None, batch=True)
    batch = control.batches["cross"]
    P = np.array([[0.1 * i, 0.0] for i in range(30)])
    P[3, 0] = np.nan
    J = np.tile(np.eye(2), (30, 1, 1))
    for tracker in control.states["cross"].trackers:
        tracker.velocity = np.zeros(2)
    with pytest.raises(hqp.InputError, match="robot 3: its control point or its Jacobian is not finite"):
        batch.solve(P, J)
    # and from the robots' poses, through the step: a NaN heading gives a NaN Jacobian
    poses = np.array([[0.1 * i, 0.0, 0.0] for i in range(30)])
    poses[5, 2] = np.nan
    with pytest.raises(hqp.InputError, match="robot 5: its control point or its Jacobian is not finite"):
        control._batch_step(batch, control.states["cross"], *control._team_points(poses)[:2], None)


def test_a_holonomic_robot_capped_at_its_speed_by_itself_is_said_in_the_trace():
    """Each robot caps its own velocity at v_max (none knows the team's fastest); the step's least factor is kept."""
    spec = load_mission(MISSIONS / "formation.yaml", ["coordination.solving=decentralised", "simulation.duration=2.0"])
    trace = simulation_for(spec).run()
    assert trace.saturated, "the formation's first steps ask more than v_max of some robot"
    assert all(0.0 < scale < 1.0 for _, scale in trace.saturated)
    v_max = spec.team.robot.v_max
    pose = np.array(trace.pose)  # (steps, robots, 3): each robot's speed from its poses, dt apart
    speed = np.hypot(*np.diff(pose[:, :, :2], axis=0).transpose(2, 0, 1)) / spec.simulation.dt
    assert speed.max() <= v_max * (1 + 1e-6)


def test_a_neighbour_task_with_its_distances_the_wrong_way_round_is_refused():
    with pytest.raises(hqp.InputError, match="needs safe_distance <= detection_distance"):
        NeighbourClearance(safe_distance=0.2, detection_distance=0.1)
    with pytest.raises(hqp.InputError, match="share: expected a finite number > 0"):
        NeighbourAvoidance(share=0.0)
