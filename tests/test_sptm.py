"""SPTM: graph construction, localisation and planning on a tiny trajectory, and the agent
on a real house with a (tiny, untrained) reachability network."""

import math

import numpy as np
import torch

from memnav.eval.sptm import SPTMConfig, build_graph, localise, pairwise, path_to
from scipy.sparse.csgraph import dijkstra


def _circle(n=20, radius=3.0):
    a = torch.arange(n) * 2 * math.pi / n
    return torch.stack([radius * torch.cos(a), radius * torch.sin(a)], 1)


def compare(q, nodes):  # "reachable" iff within 1.5 m: a stand-in for R with known answers
    return torch.sigmoid(4 * (1.5 - torch.cdist(q, nodes)))


def test_loop_closure_becomes_a_shortcut():
    nodes = _circle()  # a walk around a circle: consecutive nodes 0.94 m apart
    cfg = SPTMConfig(min_shortcut_gap=5, edges_per_node=1.0)
    adj = build_graph(pairwise(compare, nodes, chunk=7), cfg)
    edges = {tuple(sorted(e)) for e in zip(*adj.nonzero())}
    temporal = {(i, i + 1) for i in range(19)}
    assert temporal <= edges
    assert edges - temporal == {(0, 19)}  # the only pair close in space but far in time
    assert (adj != adj.T).nnz == 0
    _, pred = dijkstra(adj, directed=False, indices=17, unweighted=True, return_predecessors=True)
    assert path_to(pred, 2, 17) == [2, 1, 0, 19, 18, 17]  # through the loop closure


def test_edge_budget_and_threshold():
    nodes = _circle()
    scores = pairwise(compare, nodes)
    assert np.allclose(scores, scores.T, atol=1e-6)
    none = build_graph(scores, SPTMConfig(min_shortcut_gap=5, edge_threshold=0.99))
    assert none.nnz == 2 * 19  # temporal edges only
    capped = build_graph(scores, SPTMConfig(min_shortcut_gap=2, edges_per_node=0.05))
    assert capped.nnz == 2 * (19 + 1)  # round(0.05 * 20) = 1 shortcut, the top-scoring one


def test_localisation_and_disconnected_paths():
    nodes = _circle()
    assert localise(compare, nodes[7] + torch.tensor([0.1, -0.1]), nodes) == 7
    from scipy import sparse
    two = sparse.csr_matrix(([1.0, 1.0], ([0, 1], [1, 0])), shape=(3, 3))
    _, pred = dijkstra(two, directed=False, indices=0, unweighted=True, return_predecessors=True)
    assert path_to(pred, 1, 0) == [1, 0] and path_to(pred, 2, 0) is None


def test_sptm_agent_runs_and_auto_stops(tmp_path):
    from memnav.envs.imagenav import ImageNavEnv
    from memnav.envs.render import CameraConfig
    from memnav.eval.harness import eval_config, run_episodes
    from memnav.eval.sptm import SPTMAgent
    from memnav.models.reachability import ReachabilityNet

    torch.manual_seed(0)
    net = ReachabilityNet(backbone="small", norm="group", hidden=32)
    env = ImageNavEnv(eval_config("test", num_scenes=1, episodes_per_scene=3,
                                  difficulties=("easy",),
                                  camera=CameraConfig(views=4, height=32, width=32)))
    agent = SPTMAgent(net, SPTMConfig(explore_steps=120, subsample=4), tmp_path)
    rebuilt = SPTMAgent(net, SPTMConfig(explore_steps=120, subsample=4, follower_cache=0),
                        tmp_path)
    try:
        results = run_episodes(agent, env, 3, seed=0)
        again = run_episodes(rebuilt, env, 3, seed=0)
    finally:
        env.close()
    # kept waypoint followers act as freshly built ones
    assert agent.follower_hits > 0 and rebuilt.follower_hits == 0
    assert [r["trajectory"] for r in results] == [r["trajectory"] for r in again]
    n_nodes, n_edges = next(iter(agent.graph_sizes.values()))
    assert n_nodes == 31 and n_edges >= 30  # 121 frames, every 4th; at least the temporal chain
    for r in results:  # the granted auto-stop: a STOP within 1 m is always a success
        assert r["success"] == (r["distance_to_goal"] < 1.0)
        assert r["episode_length"] <= 500
