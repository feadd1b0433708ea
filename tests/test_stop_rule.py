"""The goal-bearing STOP rule: replaying stored trajectories scores exactly what running the
wrapped agent scores."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from memnav.envs.imagenav import ImageNavEnv
from memnav.envs.motion import Action
from memnav.envs.render import CameraConfig
from memnav.eval.agents import PolicyAgent, RandomAgent
from memnav.eval.harness import eval_config, run_episode
from memnav.eval.stop_rule import NearGoalStop, NearGoalVeto, replay, replay_episode, stop_scores
from memnav.models.agent import AgentConfig, MemoryAgent
from memnav.models.bearing import BearingNet
from memnav.models.near_goal import NearGoalNet

COMPARED = ("success", "spl", "soft_spl", "distance_to_goal", "path_length", "episode_length",
            "stopped", "trajectory")


@pytest.fixture(scope="module")
def env():
    e = ImageNavEnv(eval_config("val", num_scenes=1, episodes_per_scene=6,
                                difficulties=("easy", "medium"),
                                camera=CameraConfig(views=4, height=16, width=16), max_steps=30))
    yield e
    e.close()


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return BearingNet("small", "batch", views=4).eval()


def _run(env, wrap=None, n=6):
    """n episodes of a random walker reseeded per episode (so a cut episode leaves the next
    ones as they were), wrapped by ``wrap`` if given."""
    rows, (obs, info) = [], env.reset(seed=4)
    for k in range(n):
        if k:
            obs, info = env.reset()
        agent = RandomAgent(seed=k, stop_prob=0.02, forward_prob=0.6)
        rows.append(run_episode(agent if wrap is None else wrap(agent), env, obs, info))
    return rows


@pytest.fixture(scope="module")
def detector():
    torch.manual_seed(1)
    return NearGoalNet("small", "batch", views=4).eval()


@pytest.mark.parametrize("signal", ["bearing", "detector"])
def test_replay_equals_running_the_wrapped_agent(env, net, detector, signal):
    """For thresholds that never fire, fire mid-episode and fire at once, the replayed cut of
    the unwrapped episodes equals the wrapped agent's episodes field by field: with the
    goal-bearing network's distance (fires under) and the near-goal detector's probability
    (fires above)."""
    plain = _run(env)
    net = net if signal == "bearing" else detector
    replayed = replay(env, net, plain)
    assert [len(r.predicted) for r in replayed] == [r["episode_length"] for r in plain]
    pooled = np.concatenate([r.predicted for r in replayed])
    assert pooled.std() > 0  # the network's prediction varies along the walks
    # mid-way between two distinct scores: no pose sits on the threshold itself
    levels = np.unique(pooled)
    q = int(len(levels) * (0.2 if signal == "bearing" else 0.8))
    mid = float(levels[q - 1] + levels[q]) / 2
    if signal == "bearing":
        never, at_once = -math.inf, pooled.max() + 1
    else:
        never, at_once = math.inf, pooled.min() - 1e-3
    cut_inside = 0
    for below in (never, mid, float(at_once)):
        live = _run(env, lambda a: NearGoalStop(a, net, below))
        cut = [r.cut(below) for r in replayed]
        for a, b in zip(live, cut):
            for k in COMPARED:
                if isinstance(a[k], float):
                    assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-12), (below, k)
                else:
                    assert a[k] == b[k], (below, k, a[k], b[k])
        cut_inside += sum(1 < c["episode_length"] < p["episode_length"]
                          for c, p in zip(cut, plain))
        if below == never:
            assert cut == plain
        if below == at_once:
            assert all(c["episode_length"] == 1 and c["path_length"] == 0 for c in cut)
    assert cut_inside >= 1  # some episode was cut after its start and before its end


def test_a_cut_episode_is_scored_where_it_stops(env, net):
    """Success, SPL and the distance come from the pose where the rule fires; the row says
    the rule cut it and drops what it cannot know (collisions, memory positions)."""
    row = _run(env, n=1)[0]
    rep = replay_episode(env, net, dict(row, memory_episodic=[[0.0, 0.0]]))
    t = len(rep.predicted) // 2
    rep.predicted[:] = 10.0
    rep.predicted[t] = 0.0
    for near in (True, False):  # the same cut, inside and outside the success radius
        rep.radius = rep.true[t] + (0.1 if near else -0.1)
        c = rep.cut(0.5)
        assert c["episode_length"] == t + 1 and c["stopped"] and c["stop_rule"] == 0.5
        assert c["distance_to_goal"] == rep.true[t] and c["success"] is near
        walked = sum(math.dist(a[:2], b[:2]) for a, b in zip(row["trajectory"][:t],
                                                              row["trajectory"][1:t + 1]))
        assert c["path_length"] == pytest.approx(walked)
        shortest = rep.true[0]
        assert c["spl"] == pytest.approx(shortest / max(shortest, walked) if near else 0.0)
        assert "collisions" not in c and "memory_episodic" not in c
        assert c["trajectory"][-1] == c["trajectory"][-2] == row["trajectory"][t]


def test_stop_scores_are_the_detector_at_the_stop_pose(env, detector):
    """At the pose where an episode chose STOP the score is the replay's score there (the
    same render, goal and net); an episode that did not stop has none; a pooled row's
    ``end_pose`` gives the same score; a stop pose of another env is an error."""
    plain = _run(env, n=3)
    replayed = replay(env, detector, plain)
    cuts = [r.cut(-1.0) if k < 2 else r.row for k, r in enumerate(replayed)]  # 2 stop at once
    cuts[2] = dict(cuts[2], stopped=False, success=False)
    scores = stop_scores(env, detector, cuts)
    assert scores[:2] == pytest.approx([r.predicted[0] for r in replayed[:2]], abs=1e-6)
    assert math.isnan(scores[2])
    t = len(replayed[0].predicted) // 2  # a stop mid-walk
    mid = dict(replayed[0].row, stopped=True, distance_to_goal=float(replayed[0].true[t]),
               trajectory=replayed[0].row["trajectory"][:t + 1])
    assert stop_scores(env, detector, [mid])[0] == pytest.approx(replayed[0].predicted[t],
                                                                   abs=1e-6)
    pooled = {k: v for k, v in mid.items() if k != "trajectory"} | {
        "end_pose": mid["trajectory"][-1]}
    assert stop_scores(env, detector, [pooled]) == stop_scores(env, detector, [mid])
    with pytest.raises(ValueError, match="not the env it ran in"):
        stop_scores(env, detector, [dict(mid, distance_to_goal=mid["distance_to_goal"] + 0.5)])
    with pytest.raises(ValueError, match="neither a trajectory nor an end_pose"):
        stop_scores(env, detector, [{k: v for k, v in mid.items() if k != "trajectory"}])


def test_failures_cli_scores_the_stop_poses_of_a_pooled_file(tmp_path, env, detector,
                                                            near_goal_ckpt):
    """``pool`` keeps each episode's last pose; ``failures --detector-checkpoint`` re-renders
    it and adds the detector's medians at the short and the successful stops."""
    rows = [r.cut(-1.0) for r in replay(env, detector, _run(env, n=2))]  # both STOP at once
    assert all(r["stopped"] for r in rows)
    raw, pooled = tmp_path / "raw.json", tmp_path / "pooled.json"
    raw.write_text(json.dumps({"split": "val", "method": "walker", "episodes": rows}))
    run = [sys.executable, "-m", "memnav.eval"]
    proc = subprocess.run(run + ["pool", "--episodes", str(raw), "--out", str(pooled)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    kept = json.loads(pooled.read_text())["episodes"]
    assert [e["end_pose"] for e in kept] == [r["trajectory"][-1] for r in rows]
    proc = subprocess.run(run + ["failures", "--episodes", f"walker={pooled}",
                                 "--detector-checkpoint", near_goal_ckpt, "--size", "16"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    header, *lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("| ")]
    assert "p(near) at short stops" in header
    overall = next(ln for ln in lines if ln.startswith("| walker | overall |"))
    assert 0.0 <= float(overall.split(" | ")[-2]) <= 1.0  # the short stops' median p


def _stopper() -> MemoryAgent:
    """A small policy whose most likely action is always STOP (its actor's STOP bias)."""
    torch.manual_seed(2)
    agent = MemoryAgent(AgentConfig(backbone="small", size=16, hidden=16, head_hidden=0,
                                    augment=False)).eval()
    with torch.no_grad():
        agent.policy.actor.bias[int(Action.STOP)] += 100.0
    return agent


def test_the_veto_refuses_every_stop_under_the_threshold(env, detector):
    """Under a threshold of 0 no STOP is refused: the episodes are the policy's own (STOP at
    once). Above every probability every STOP is refused: the episode runs to the step limit,
    each step takes the policy's most likely other action, which is also the next step's
    previous-action input, and the row counts the refusals."""
    def rows(threshold):
        wrap = lambda a: NearGoalVeto(a, detector, threshold)  # noqa: E731
        out, (obs, info) = [], env.reset(seed=4)
        agent = wrap(PolicyAgent(_stopper()))
        for k in range(2):
            if k:
                obs, info = env.reset()
            out.append(run_episode(agent, env, obs, info))
        return out, agent

    plain, agent = rows(0.0)
    assert [r["episode_length"] for r in plain] == [1, 1] and all(r["stopped"] for r in plain)
    assert [r["vetoed_stops"] for r in plain] == [0, 0]
    vetoed, agent = rows(1.0)
    assert [r["episode_length"] for r in vetoed] == [env.config.max_steps] * 2
    assert not any(r["stopped"] for r in vetoed)
    assert [r["vetoed_stops"] for r in vetoed] == [env.config.max_steps] * 2
    logits = agent.agent.logits
    other = int(torch.where(torch.arange(len(logits)) == int(Action.STOP), -math.inf,
                            logits).argmax())
    assert int(agent.agent.acting.prev_action[0]) == other != int(Action.STOP)


def test_the_veto_takes_only_a_near_goal_detector(net, detector):
    policy = PolicyAgent(_stopper())
    with pytest.raises(TypeError, match="near-goal detector"):
        NearGoalVeto(policy, net, 0.9)  # a goal-bearing network
    with pytest.raises(ValueError, match="probability in"):
        NearGoalVeto(policy, detector, 1.5)
    with pytest.raises(TypeError, match="cannot replace its action"):
        NearGoalVeto(RandomAgent(seed=0), detector, 0.9)


def test_the_wrapper_stops_only_under_the_threshold(net):
    """STOP exactly where the prediction is under the threshold; otherwise the wrapped agent acts,
    and the goal is encoded once per episode."""
    calls = []

    class Inner:
        name = "inner"

        def reset(self, env, obs, info):
            calls.append("reset")

        def act(self, env, obs, info):
            calls.append("act")
            return int(Action.TURN_LEFT)

    pred, encoded = torch.zeros(1, 3), []
    net = BearingNet("small", "batch", views=4)
    net.encode = lambda pano: encoded.append(len(pano)) or torch.zeros(len(pano), 4, 8)
    net.head = lambda a, g: pred
    agent = NearGoalStop(Inner(), net, threshold=1.0)
    obs = {"rgb": np.zeros((4, 8, 8, 3), np.uint8), "goal": np.zeros((4, 8, 8, 3), np.uint8)}
    agent.reset(None, obs, {})
    for metres, want in [(3.0, Action.TURN_LEFT), (1.01, Action.TURN_LEFT), (0.99, Action.STOP)]:
        pred[:] = torch.tensor([[1.0, 0.0, metres / 3]])
        assert agent.act(None, obs, {}) == want, metres
    assert calls == ["reset", "act", "act"]
    assert encoded == [1, 1, 1, 1]  # the goal once, then one panorama a step
    with pytest.raises(ValueError, match="threshold"):
        NearGoalStop(Inner(), net, threshold=math.nan)
    with pytest.raises(ValueError, match="threshold"):  # inf is the detector's "never"
        NearGoalStop(Inner(), net, threshold=math.inf)


def test_replay_names_an_episode_that_does_not_match_its_env(env, net):
    row = _run(env, n=1)[0]
    with pytest.raises(ValueError, match="not the env it ran in"):
        replay_episode(env, net, dict(row, distance_to_goal=row["distance_to_goal"] + 0.5))
    with pytest.raises(ValueError, match="no trajectory"):
        replay_episode(env, net, {k: v for k, v in row.items() if k != "trajectory"})


def test_stop_rule_cli_writes_tables_and_episodes(tmp_path, env, bearing_ckpt):
    """``memnav.eval stop-rule`` replays a stored run for several thresholds and saves one
    episodes file per threshold that ``table`` reads."""
    rows = _run(env, n=2)
    path = tmp_path / "episodes.json"
    path.write_text(json.dumps({"split": "val", "method": "walker", "episodes": rows}))
    args = [sys.executable, "-m", "memnav.eval", "stop-rule", "--episodes", str(path),
            "--bearing-checkpoint", bearing_ckpt, "--below", "-1000", "1000", "--size", "16",
            "--save", str(tmp_path / "cut"), "--json", str(tmp_path / "d.json")]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "walker + STOP under 1000 m" in proc.stdout
    never = json.loads((tmp_path / "cut" / "below_-1000.json").read_text())["episodes"]
    at_once = json.loads((tmp_path / "cut" / "below_1000.json").read_text())["episodes"]
    assert [e["episode_length"] for e in never] == [e["episode_length"] for e in rows]
    assert [e["episode_length"] for e in at_once] == [1, 1]
    dist = json.loads((tmp_path / "d.json").read_text())["episodes"]
    assert [len(d["predicted"]) for d in dist] == [e["episode_length"] for e in rows]
    bad = subprocess.run(args[:5] + [str(tmp_path / "nope.json")] + args[6:], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode != 0 and "nope.json" in bad.stderr


def test_stop_rule_cli_replays_the_near_goal_detector(tmp_path, env, near_goal_ckpt):
    """With ``--detector-checkpoint`` the thresholds are probabilities: above 1 it never
    fires, under 0 it fires at once; one file per threshold (``above_<p>.json``)."""
    rows = _run(env, n=2)
    path = tmp_path / "episodes.json"
    path.write_text(json.dumps({"split": "val", "method": "walker", "episodes": rows}))
    args = [sys.executable, "-m", "memnav.eval", "stop-rule", "--episodes", str(path),
            "--detector-checkpoint", near_goal_ckpt, "--threshold", "1.5", "-0.5", "--size",
            "16", "--save", str(tmp_path / "cut")]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "walker + STOP at p(near) > -0.5" in proc.stdout
    never = json.loads((tmp_path / "cut" / "above_1.5.json").read_text())["episodes"]
    at_once = json.loads((tmp_path / "cut" / "above_-0.5.json").read_text())["episodes"]
    assert [e["episode_length"] for e in never] == [e["episode_length"] for e in rows]
    assert [e["episode_length"] for e in at_once] == [1, 1]
