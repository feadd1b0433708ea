"""Shortest-path follower (like Habitat's ShortestPathFollower): privileged next actions.

``follower_for(env)`` follows an ImageNavEnv's current episode (the oracle baseline, the env's
goal-direction labels); SPTM steers to its waypoints with a ``ShortestPathFollower``. Its
evaluation, the upper bound baselines are compared with, is ``python -m memnav.eval oracle``
(``memnav.eval.oracle_run``).
"""

from __future__ import annotations

import math

import numpy as np
import skfmm

from memnav.envs.motion import Action, Pose, wrap_angle
from memnav.envs.navgrid import NavGrid, steepest_neighbour


class ShortestPathFollower:
    """Next action toward the goal along a shortest path that keeps clear of corners.

    Geodesics hug obstacles, and a straight 0.25 m step toward a point on such a path clips
    corners; so the follower descends a travel-time field whose speed drops within
    ``clearance`` metres of obstacles (fast marching with scikit-fmm). It aims at the point
    ``lookahead`` metres down that field, turns when the heading error exceeds half a turn
    step, moves forward otherwise, and STOPs once the true geodesic distance
    (``goal_field``) is below ``stop_distance``.
    """

    def __init__(self, grid: NavGrid, goal_field: np.ndarray, goal: tuple[float, float],
                 turn_angle: float, stop_distance: float, lookahead: float = 0.6,
                 clearance: float = 0.3):
        self.grid, self.goal_field = grid, goal_field
        self.half_turn = math.radians(turn_angle) / 2
        self.stop_distance = stop_distance
        self.steps = max(1, int(round(lookahead / grid.res)))
        edt = grid.clearance * grid.res
        speed = np.clip(edt / clearance, 0.1, 1.0)
        phi = np.ones(grid.island.shape)
        goal_cell = grid.to_cell(*goal)
        phi[goal_cell] = -1.0
        travel = skfmm.travel_time(np.ma.MaskedArray(phi, ~grid.island), speed, dx=grid.res)
        self.field = travel.filled(np.inf)
        # the zero contour runs around the goal's cell, whose own travel time can tie with or
        # exceed a neighbour's: pinned to 0, descent ends there (``target``'s contract)
        self.field[goal_cell] = 0.0

    def target(self, x: float, y: float) -> tuple[float, float]:
        """The farthest point, up to ``lookahead`` down the field, in straight view; at least
        the next cell down the field (even where the line to it grazes an obstacle: aiming at
        the own cell's centre would point anywhere), and the own cell only on the goal's."""
        i, j = self.grid.to_cell(x, y)
        best_pt = self.grid.to_world(i, j)
        for k in range(self.steps):
            nxt = steepest_neighbour(self.field, i, j)
            if nxt is None:
                break
            i, j = nxt
            pt = self.grid.to_world(i, j)
            if k and not self._visible((x, y), pt):
                break
            best_pt = pt
        return best_pt

    def _visible(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        n = max(2, int(math.dist(a, b) / (0.5 * self.grid.res)) + 1)
        t = np.linspace(0.0, 1.0, n)
        return bool(self.grid.navigable(a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t).all())

    def act(self, pose: Pose) -> int:
        i, j = self.grid.to_cell(pose.x, pose.y)
        if self.goal_field[i, j] < self.stop_distance:
            return int(Action.STOP)
        tx, ty = self.target(pose.x, pose.y)
        err = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.yaw)
        if err > self.half_turn:
            return int(Action.TURN_LEFT)
        if err < -self.half_turn:
            return int(Action.TURN_RIGHT)
        return int(Action.MOVE_FORWARD)


def follower_for(env) -> ShortestPathFollower:
    """The follower for an ImageNavEnv's current episode (privileged information); it STOPs
    under ``expert_stop_fraction`` of the episode's success radius."""
    cfg = env.config
    return ShortestPathFollower(env.scene.grid, env.goal_field, env.episode.goal[:2],
                                cfg.motion.turn_angle,
                                stop_distance=cfg.expert_stop_fraction * env.success_radius)
