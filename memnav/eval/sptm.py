"""SPTM baseline (Savinov et al. 2018) adapted as in the paper's appendix D.

Per scene, once: a random policy explores (``explore_steps`` actions of the agent's own
action set, no STOP); every ``subsample``-th frame becomes a graph node, embedded by the
stage-1 reachability network g. Edges: temporal ones between consecutive nodes, plus the
``edges_per_node * N`` top-scoring shortcut pairs by symmetric reachability
``(R(i, j) + R(j, i)) / 2`` at least ``min_shortcut_gap`` nodes apart and above
``edge_threshold`` (paper: 100k edges for a 10k-step exploration, i.e. 10 per node).

Per episode: the goal panorama is localised at the node of highest R(goal, node); the
current observation likewise (every ``replan_every`` steps or when a waypoint is reached);
the waypoint is the node ``lookahead`` hops down the shortest graph path to the goal node.
Deviation, documented: SPTM's learned locomotion network is replaced by an ideal local
controller — the shortest-path follower toward the waypoint's recorded pose — so this
baseline measures SPTM's memory, localisation and planning, not a locomotion policy. As the
paper grants SPTM, the episode ends with STOP as soon as the agent is within
``auto_stop`` metres (geodesic) of the goal.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from memnav.envs.motion import Action
from memnav.envs.oracle import ShortestPathFollower
from memnav.envs.random_walk import WalkConfig, collect, load
from memnav.lru import LRU

Compare = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""``(B, D)`` queries x ``(N, D)`` nodes -> ``(B, N)`` reachability scores in [0, 1]."""


@dataclass(frozen=True)
class SPTMConfig:
    """SPTM options (paper-scale exploration; CPU runs pass fewer steps)."""

    explore_steps: int = 10000
    """Random-policy exploration actions per scene (paper: 10k)."""
    subsample: int = 1
    """Keep every k-th exploration frame as a node (pairwise scoring is O(N^2))."""
    edges_per_node: float = 10.0
    """Shortcut edges added, per node (paper: 100k for 10k frames)."""
    min_shortcut_gap: int = 5
    """Shortcuts only join nodes at least this many nodes apart in time."""
    edge_threshold: float = 0.5
    """Minimum symmetric reachability of a shortcut."""
    lookahead: int = 3
    """Waypoint: this many hops down the shortest graph path."""
    replan_every: int = 10
    """Re-localise at least every this many steps."""
    waypoint_radius: float = 0.5
    """A waypoint counts as reached within this geodesic distance (m)."""
    auto_stop: float = 1.0
    """STOP automatically within this geodesic distance of the goal (paper's advantage)."""
    follower_cache: int = 128
    """Waypoint followers kept per scene, least recently used out (each costs two
    fast-marching solves to build; 0: rebuilt at every replan)."""
    seed: int = 0


def pairwise(compare: Compare, nodes: torch.Tensor, chunk: int = 32) -> np.ndarray:
    """``S[i, j] = R(node_i, node_j)`` for all pairs, computed in chunks of rows."""
    rows = [compare(nodes[k:k + chunk], nodes) for k in range(0, len(nodes), chunk)]
    return torch.cat(rows).cpu().numpy()


def build_graph(scores: np.ndarray, config: SPTMConfig) -> sparse.csr_matrix:
    """Unweighted undirected graph: temporal edges plus the top shortcut edges."""
    n = len(scores)
    sym = (scores + scores.T) / 2
    i, j = np.triu_indices(n, k=config.min_shortcut_gap)
    s = sym[i, j]
    keep = s >= config.edge_threshold
    i, j, s = i[keep], j[keep], s[keep]
    top = np.argsort(-s, kind="stable")[:int(round(config.edges_per_node * n))]
    src = np.concatenate([np.arange(n - 1), i[top]])
    dst = np.concatenate([np.arange(1, n), j[top]])
    adj = sparse.coo_matrix((np.ones(len(src)), (src, dst)), shape=(n, n)).tocsr()
    return ((adj + adj.T) > 0).astype(np.float64).tocsr()


def localise(compare: Compare, query: torch.Tensor, nodes: torch.Tensor) -> int:
    """The node of highest R(query, node)."""
    return int(compare(query[None], nodes)[0].argmax())


def path_to(predecessors: np.ndarray, start: int, goal: int) -> list[int] | None:
    """Node path start -> goal from a Dijkstra run rooted at ``goal`` (None: disconnected)."""
    path = [start]
    while path[-1] != goal:
        nxt = predecessors[path[-1]]
        if nxt < 0:
            return None
        path.append(int(nxt))
    return path


def reach_compare(net) -> Compare:
    """A ``Compare`` from a ``ReachabilityNet``."""
    @torch.no_grad()
    def compare(q: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
        return net.compare(q, nodes.unsqueeze(0).expand(len(q), -1, -1))
    return compare


class SPTMAgent:
    """Args:
        reach: the frozen stage-1 ``ReachabilityNet`` (g and f).
        config: ``SPTMConfig``. cache: where exploration walks are stored.
        device: where embeddings are computed.
    """

    name = "sptm"

    def __init__(self, reach, config: SPTMConfig, cache: Path, device="cpu"):
        self.net = reach.eval().requires_grad_(False).to(device)
        self.config, self.cache, self.device = config, Path(cache), device
        self.compare = reach_compare(self.net)
        self.scene = None
        self.graph_sizes: dict[str, tuple[int, int]] = {}
        self.follower_hits = 0  # replans served by a kept follower

    @torch.no_grad()
    def _embed(self, panos: np.ndarray) -> torch.Tensor:
        out = [self.net.embed(torch.as_tensor(np.asarray(panos[k:k + 64]), device=self.device))
               for k in range(0, len(panos), 64)]
        return torch.cat(out)

    def _explore(self, env) -> None:
        c = self.config
        walk = WalkConfig(steps=c.explore_steps, forward_step=env.config.motion.forward_step,
                          turn_angle=env.config.motion.turn_angle, seed=c.seed)
        traj = load(collect(env.episode.scene_id, walk, env.config.camera, self.cache,
                            progress=False))
        keep = np.arange(0, len(traj.poses), c.subsample)
        self.node_pose = traj.poses[keep]
        self.nodes = self._embed(traj.observations[keep])
        self.adj = build_graph(pairwise(self.compare, self.nodes), c)
        self._followers: LRU[ShortestPathFollower] = LRU(c.follower_cache)  # scene's nodes
        self.graph_sizes[env.episode.scene_id] = (self.adj.shape[0], int(self.adj.nnz // 2))

    def reset(self, env, obs, info) -> None:
        if info["scene_id"] != self.scene:
            self.scene = info["scene_id"]
            self._explore(env)
        goal = self._embed(obs["goal"][None])[0]
        self.goal_node = localise(self.compare, goal, self.nodes)
        _, self.pred = dijkstra(self.adj, directed=False, indices=self.goal_node,
                                unweighted=True, return_predecessors=True)
        self.follower, self.t = None, 0
        self.rng = np.random.default_rng([self.config.seed, len(self.graph_sizes), self.goal_node])

    def _plan(self, env, obs) -> None:
        here = localise(self.compare, self._embed(obs["rgb"][None])[0], self.nodes)
        path = path_to(self.pred, here, self.goal_node)
        self.last_plan = (here, path)
        if path is None:
            self.follower = None
            return
        wp = int(path[min(self.config.lookahead, len(path) - 1)])
        self.follower = self._follower(env, wp)
        self.at_goal_node = wp == self.goal_node

    def _follower(self, env, node: int) -> ShortestPathFollower:
        """The follower to node ``node``'s pose (stateless, so a kept one acts the same)."""
        follower = self._followers.get(node)
        if follower is None:
            x, y = float(self.node_pose[node][0]), float(self.node_pose[node][1])
            grid = env.scene.grid
            field = grid.distance_field(x, y).filled(np.inf)
            follower = ShortestPathFollower(grid, field, (x, y), env.config.motion.turn_angle,
                                            stop_distance=self.config.waypoint_radius)
            self._followers.put(node, follower)
        else:
            self.follower_hits += 1
        return follower

    def act(self, env, obs, info) -> int:
        if info["distance_to_goal"] < self.config.auto_stop:
            return int(Action.STOP)
        if self.follower is None or self.t % self.config.replan_every == 0:
            self._plan(env, obs)
        self.t += 1
        if self.follower is None:  # not connected to the goal node: explore at random
            return int(self.rng.integers(1, len(Action)))
        a = int(self.follower.act(env.pose))
        if a == Action.STOP:  # waypoint reached
            if self.at_goal_node:
                return int(Action.STOP)  # at the goal node yet not near the goal: give up
            self._plan(env, obs)
            a = int(self.follower.act(env.pose)) if self.follower is not None else 1
            if a == Action.STOP:
                a = int(Action.MOVE_FORWARD)
        return a
