import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from memnav.envs.motion import Action, MotionConfig, Mover, Pose
from memnav.envs.navgrid import GridConfig, NavGrid
from test_navgrid import _room, _scene


@pytest.fixture(scope="module")
def room_mover():
    # a 6 x 4 m room with a 1 x 1 m pillar in the middle
    grid = NavGrid.from_model(*_scene(_room(6.0, 4.0) + [(2.5, 1.5, 3.5, 2.5)]))
    return Mover(grid)


def test_forward_and_turns_in_open_space(room_mover):
    p = Pose(1.0, 0.8, 0.0)
    q, hit = room_mover.step(p, Action.MOVE_FORWARD)
    assert (q.x, q.y, hit) == (pytest.approx(1.25), pytest.approx(0.8), False)
    q, hit = room_mover.step(p, Action.TURN_LEFT)
    assert q.yaw == pytest.approx(math.radians(10)) and (q.x, q.y) == (p.x, p.y) and not hit
    q, _ = room_mover.step(p, Action.TURN_RIGHT)
    assert q.yaw == pytest.approx(math.radians(-10))
    assert room_mover.step(p, Action.STOP) == (p, False)
    with pytest.raises(ValueError, match="action"):
        room_mover.step(p, 7)


def test_walking_into_a_wall_collides_and_stops_outside_it(room_mover):
    p = Pose(5.7, 2.0, 0.0)  # 0.3 m from the east wall, facing it
    q, hit = room_mover.step(p, Action.MOVE_FORWARD)
    assert hit and q.x < 6.0 - 0.18 + 0.05 and room_mover.grid.is_navigable(q.x, q.y)


def test_sliding_along_a_wall(room_mover):
    # 45 degrees into the south wall: the agent slides east along it
    p = Pose(1.0, 0.25, -math.pi / 4)
    q, hit = room_mover.step(p, Action.MOVE_FORWARD)
    assert hit
    assert q.x - p.x > 0.12, "the tangential part of the motion is kept"
    assert q.y >= 0.18 - 0.05 and room_mover.grid.is_navigable(q.x, q.y)


def test_larger_steps_for_reachability_data():
    grid = NavGrid.from_model(*_scene(_room(6.0, 4.0)))
    m = Mover(grid, MotionConfig(forward_step=1.0, turn_angle=30.0))
    q, _ = m.step(Pose(1.0, 2.0, 0.0), Action.MOVE_FORWARD)
    assert q.x == pytest.approx(2.0)
    assert m.step(Pose(1.0, 2.0, 0.0), Action.TURN_LEFT)[0].yaw == pytest.approx(math.pi / 6)


@settings(max_examples=60, deadline=None)
@given(start=st.integers(0, 10_000), actions=st.lists(st.sampled_from(list(Action)), max_size=80))
def test_sliding_never_penetrates(room_mover, start, actions):
    cells = np.argwhere(room_mover.grid.island)
    i, j = cells[start % len(cells)]
    x, y = room_mover.grid.to_world(int(i), int(j))
    pose = Pose(x, y, (start % 360) * math.pi / 180)
    for a in actions:
        pose, _ = room_mover.step(pose, a)
        assert room_mover.grid.is_navigable(pose.x, pose.y), (pose, a)


@settings(max_examples=200, deadline=None)
@given(start=st.integers(0, 10_000), yaw=st.floats(-math.pi, math.pi))
def test_without_sliding_a_blocked_move_does_not_happen(room_mover, start, yaw):
    """Habitat's allow_sliding=False: from any pose of the island, MOVE_FORWARD either goes
    the whole step straight ahead (as with sliding, no collision) or leaves the pose as it
    was with the collision flag set; sliding on is unchanged by the option."""
    cells = np.argwhere(room_mover.grid.island)
    i, j = cells[start % len(cells)]
    g = room_mover.grid
    p = Pose(g.origin[0] + (j + 0.5) * g.res, g.origin[1] + (i + 0.5) * g.res, yaw)
    stiff = Mover(g, MotionConfig(allow_sliding=False))
    q, hit = stiff.step(p, Action.MOVE_FORWARD)
    slid, slid_hit = room_mover.step(p, Action.MOVE_FORWARD)
    if hit:
        assert q == p and slid_hit  # a blocked move: no motion at all
    else:
        assert (q.x, q.y) == (pytest.approx(p.x + 0.25 * math.cos(yaw)),
                              pytest.approx(p.y + 0.25 * math.sin(yaw)))
        assert (q, hit) == (slid, slid_hit)
    assert stiff.step(p, Action.TURN_LEFT) == room_mover.step(p, Action.TURN_LEFT)


def test_without_sliding_walking_into_a_wall_stays_put(room_mover):
    stiff = Mover(room_mover.grid, MotionConfig(allow_sliding=False))
    p = Pose(1.0, 0.25, -math.pi / 4)  # where sliding carries the agent east along the wall
    assert stiff.step(p, Action.MOVE_FORWARD) == (p, True)
    assert room_mover.step(p, Action.MOVE_FORWARD)[0].x - p.x > 0.12


def test_grid_config_validation():
    with pytest.raises(ValueError, match="height_band"):
        GridConfig(height_band=(1.0, 0.5))
    with pytest.raises(ValueError, match="forward_step"):
        MotionConfig(forward_step=0)
