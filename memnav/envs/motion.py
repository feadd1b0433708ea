"""Discrete agent motion on a NavGrid, sliding along obstacles like Habitat's allow_sliding.

A forward step is taken in small sub-steps. A sub-step that would leave the navigable island
is projected onto the obstacle's tangent (the component against the clearance gradient is
removed); if that is blocked too, the agent stops there. The agent therefore never ends inside
an obstacle or off its island, and a collision is reported whenever the motion was altered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from memnav.envs.navgrid import NavGrid


class Action(IntEnum):
    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


@dataclass(frozen=True)
class MotionConfig:
    """Step sizes of the discrete actions (paper: 0.25 m / 10 deg; reachability data: 1 m / 30)."""

    forward_step: float = 0.25
    """Metres moved by MOVE_FORWARD when nothing is in the way."""
    turn_angle: float = 10.0
    """Degrees turned by TURN_LEFT (counter-clockwise) and TURN_RIGHT."""
    allow_sliding: bool = True
    """A blocked MOVE_FORWARD slides along the obstacle (Habitat's and the paper's default).
    False is Habitat's ``allow_sliding=False``: a move that would hit an obstacle does not
    happen at all (the pose stays, the collision flag is set), so a policy cannot shortcut
    along walls (Monaci et al. 2025)."""

    def __post_init__(self):
        if self.forward_step <= 0 or self.turn_angle <= 0:
            raise ValueError(f"MotionConfig: forward_step and turn_angle must be > 0, got "
                             f"{self.forward_step}, {self.turn_angle}")


@dataclass(frozen=True)
class Pose:
    """Agent pose: metres in the MuJoCo world frame, yaw in radians from +x, CCW."""

    x: float
    y: float
    yaw: float


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class Mover:
    """Applies actions on one grid; caches the clearance gradient used for sliding."""

    def __init__(self, grid: NavGrid, config: MotionConfig | None = None):
        self.grid = grid
        self.config = config or MotionConfig()
        gy, gx = np.gradient(grid.clearance)
        norm = np.hypot(gx, gy) + 1e-9
        self._normal = np.stack([gx / norm, gy / norm], -1)  # points away from obstacles

    def step(self, pose: Pose, action: int) -> tuple[Pose, bool]:
        """The pose after ``action`` and whether the motion collided (slid or stopped)."""
        cfg = self.config
        if action == Action.STOP:
            return pose, False
        if action == Action.TURN_LEFT:
            return Pose(pose.x, pose.y, wrap_angle(pose.yaw + math.radians(cfg.turn_angle))), False
        if action == Action.TURN_RIGHT:
            return Pose(pose.x, pose.y, wrap_angle(pose.yaw - math.radians(cfg.turn_angle))), False
        if action != Action.MOVE_FORWARD:
            raise ValueError(f"action: expected 0..3 (STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT),"
                             f" got {action!r}")
        return self._forward(pose)

    def _forward(self, pose: Pose) -> tuple[Pose, bool]:
        grid = self.grid
        n_sub = max(1, int(math.ceil(self.config.forward_step / (0.5 * grid.res))))
        step = self.config.forward_step / n_sub
        d = np.array([math.cos(pose.yaw), math.sin(pose.yaw)]) * step
        x, y, collided = pose.x, pose.y, False
        for _ in range(n_sub):
            if grid.is_navigable(x + d[0], y + d[1]):
                x, y = x + d[0], y + d[1]
                continue
            collided = True
            if not self.config.allow_sliding:
                return pose, True
            i, j = grid.to_cell(x, y)
            n = self._normal[i, j]
            into = float(d @ n)
            tangent = d - min(into, 0.0) * n if into < 0 else d
            # remaining motion keeps its tangential part only: slide along the surface;
            # at corners, where the normal is ill-defined, fall back to the axis components
            for cand in (tangent, np.array([d[0], 0.0]), np.array([0.0, d[1]])):
                if np.linalg.norm(cand) > 1e-9 and grid.is_navigable(x + cand[0], y + cand[1]):
                    x, y = x + cand[0], y + cand[1]
                    d = cand
                    break
            else:
                break
        return Pose(x, y, pose.yaw), collided
