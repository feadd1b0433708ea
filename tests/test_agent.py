"""MemoryAgent: one acting step for evaluation and PPO collection, checkpoints without
Lightning, and the truncation bootstrap of the collector."""

import dataclasses
import json
import zlib
from pathlib import Path

import gymnasium as gym
import lightning as L
import numpy as np
import pytest
import torch

from memnav.envs.imagenav import ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.eval.agents import PolicyAgent
from memnav.eval.harness import eval_config, run_episodes
from memnav.lit.ppo import PPOModule
from memnav.lit.reachability import ReachabilityModule
from memnav.lit.rollout import Collector, RolloutBuffer, RolloutShape
from memnav.models.agent import AgentConfig, MemoryAgent

DATA = Path(__file__).with_name("data")
CAMERA = CameraConfig(views=4, height=32, width=32)


def fixed_weights(module: torch.nn.Module, prefixes=("policy.", "reach.")) -> None:
    """Overwrites every float parameter and buffer of ``module`` with values drawn from a
    generator seeded by the tensor's name from ``prefixes`` on, so code whose networks carry
    the same names (the code before and after issue 14's restructure) gets the same network:
    uniform(-1, 1) * sqrt(3 / fan_in) for matrices, 1 +- 0.1 for norm scales, +-0.1 for
    biases, BatchNorm running statistics 0 / 1 (non-persistent buffers, such as the input
    normalisation, keep their values). ``tests/data/fixed_eval_before.json`` holds
    what the code before the restructure did with it."""
    with torch.no_grad():
        for name, t in module.state_dict(keep_vars=True).items():  # what a checkpoint holds
            key = name
            for p in prefixes:
                if p in key:
                    key = key[key.index(p):]
                    break
            if not t.is_floating_point():
                continue
            g = torch.Generator().manual_seed(zlib.crc32(key.encode()))
            leaf = key.rsplit(".", 1)[-1]
            if leaf == "running_var":
                t.fill_(1.0)
            elif leaf == "running_mean":
                t.zero_()
            elif t.dim() >= 2:
                t.copy_((torch.rand(t.shape, generator=g) * 2 - 1) * (3.0 / t[0].numel()) ** 0.5)
            elif "norm" in key or ".n1." in key or ".n2." in key or leaf == "weight":
                t.copy_(1.0 + 0.1 * (torch.rand(t.shape, generator=g) * 2 - 1))
            else:
                t.copy_(0.1 * (torch.rand(t.shape, generator=g) * 2 - 1))


@pytest.fixture(scope="module")
def stage1(tmp_path_factory) -> str:
    m = ReachabilityModule(backbone="small", norm="batch", hidden=32, pair_features="symmetric")
    path = tmp_path_factory.mktemp("stage1") / "reach.ckpt"
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path)


def fixed_module(stage1: str, **model) -> PPOModule:
    """The network of ``fixed_eval_before.json``: long-term memory, R(x_t, goal), 4 x 32^2."""
    cfg = dict(backbone="small", size=32, hidden=32, head_hidden=32, memory="long_term",
               threshold=0.5, reachability_checkpoint=stage1, goal_reachability=True,
               augment=False, **model)
    m = PPOModule(model=cfg, ppo=dict(num_envs=1, num_minibatches=1),
                  workers=dict(vector_context="sync"))
    fixed_weights(m)
    with torch.no_grad():  # R spread around the threshold: memory writes depend on the view
        m.agent.reach.f[4].weight.mul_(100.0)
        m.agent.reach.f[4].bias.mul_(100.0).add_(13.0)
    return m


def save_checkpoint(m: PPOModule, path: Path) -> Path:
    ckpt = {"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
            "pytorch-lightning_version": L.__version__}
    m.on_save_checkpoint(ckpt)
    torch.save(ckpt, path)
    return path


def evaluate(agent: MemoryAgent, episodes: int = 6, greedy: bool = True, seed: int = 0,
             goals_per_start: int = 1):
    cfg = eval_config("test", 2, 3, ("easy", "medium"), CAMERA, max_steps=25)
    env = ImageNavEnv(dataclasses.replace(cfg, goals_per_start=goals_per_start))
    try:
        rows = run_episodes(PolicyAgent(agent, greedy=greedy, seed=seed), env, episodes, seed=0)
    finally:
        env.close()
    for r in rows:
        r.pop("seconds")
    return rows


def test_a_fixed_checkpoint_evaluates_as_before_the_restructure(stage1, tmp_path, monkeypatch):
    """The same network, loaded from a stage-2 checkpoint without Lightning (and without its
    stage-1 file), gives the per-episode results the code before issue 14 wrote. The houses
    are built as they were then (no furniture batching, which changes pixels)."""
    import memnav.envs.scene_ids as scene_ids
    from memnav.envs.builder import VisualConfig, build_model

    monkeypatch.setattr(scene_ids, "build_model",
                        lambda spec, visual=None: build_model(spec, VisualConfig(
                            batch_furniture=False)))
    path = save_checkpoint(fixed_module(stage1), tmp_path / "stage2.ckpt")
    Path(stage1).rename(tmp_path / "moved.ckpt")  # the stage-2 checkpoint is self-contained
    try:
        agent = MemoryAgent.from_checkpoint(path)
    finally:
        (tmp_path / "moved.ckpt").rename(stage1)
    assert not agent.training and agent.config.memory == "long_term"
    before = json.loads((DATA / "fixed_eval_before.json").read_text())["episodes"]
    after = evaluate(agent, goals_per_start=10)  # the recorded episodes: 10 goals a start
    assert len(after) == len(before) == 6
    # the memories matter there: several episodic writes, a long-term memory kept over episodes
    assert any(len(e["memory_episodic"]) > 1 for e in before)
    assert any(len(e["memory_long_term"]) > len(e["memory_episodic"]) for e in before)
    for a, b in zip(after, before):
        np.testing.assert_allclose(a["trajectory"], b["trajectory"], rtol=0, atol=1e-9)
        # memory positions: the code before recorded an episode's first write in the slot the
        # previous episode would have written next (it read the slot before the reset), so it
        # could lose one position; every position it kept is still there
        for k in ("memory_episodic", "memory_long_term"):
            assert {tuple(p) for p in b[k]} <= {tuple(p) for p in a[k]}
            assert len(b[k]) <= len(a[k]) <= len(b[k]) + 1
        for k in ("episode_id", "scene_id", "success", "episode_length", "collisions"):
            assert a[k] == b[k], k
        for k in ("spl", "soft_spl", "distance_to_goal", "path_length"):
            assert a[k] == pytest.approx(b[k], abs=1e-9), k


def test_memory_positions_are_one_per_stored_slot(stage1):
    """PolicyAgent records where each stored memory slot was taken: as many positions as valid
    slots, over episodes of one scene (long-term) and after each episode start (episodic)."""
    agent = PolicyAgent(fixed_module(stage1).agent, greedy=True)
    env = ImageNavEnv(eval_config("test", 1, 2, ("easy",), CAMERA, max_steps=8))
    try:
        rows = run_episodes(agent, env, 2, seed=0)
    finally:
        env.close()
    memory = agent.acting.memory
    assert len(rows[-1]["memory_episodic"]) == int(memory.episodic.valid.sum()) >= 1
    assert len(rows[-1]["memory_long_term"]) == int(memory.long_term.valid.sum())
    assert len(rows[-1]["memory_long_term"]) >= len(rows[0]["memory_long_term"])


def test_a_frozen_encoder_checkpoint_loads_without_its_stage1_file(stage1, tmp_path):
    """The frozen-encoder recipe's policy encoder is stage 1's g (BatchNorm): the stage-2
    checkpoint rebuilds it with that normalisation without reading the stage-1 file."""
    m = PPOModule(model=dict(backbone="small", size=32, hidden=32, augment=False,
                             encoder_checkpoint=stage1, freeze_encoder=True,
                             reachability_checkpoint=stage1, goal_reachability=True),
                  ppo=dict(num_envs=1, num_minibatches=1))
    path = save_checkpoint(m, tmp_path / "frozen.ckpt")
    Path(stage1).rename(tmp_path / "moved.ckpt")
    try:
        agent = MemoryAgent.from_checkpoint(path)
    finally:
        (tmp_path / "moved.ckpt").rename(stage1)
    assert agent.policy.config.norm == "batch" and agent.caches_features
    pano = torch.randint(0, 256, (2, 4, 32, 32, 3), dtype=torch.uint8)
    with torch.no_grad():
        assert torch.allclose(agent.policy.encode_views(pano),
                              m.agent.eval().policy.encode_views(pano), atol=1e-6)


def test_from_checkpoint_names_a_bad_file(tmp_path):
    torch.save({"state_dict": {}}, tmp_path / "x.ckpt")
    with pytest.raises(ValueError, match=r"x\.ckpt: expected a stage-2 \(PPO\) checkpoint"):
        MemoryAgent.from_checkpoint(tmp_path / "x.ckpt")


def test_collection_and_evaluation_act_alike(stage1):
    """PPO's collector and the evaluation harness, on the same episodes with the same
    sampling seed, take the same actions: the acting step is one (episode boundaries and the
    long-term memory across a scene's episodes included)."""
    agent = fixed_module(stage1).agent.eval()
    rows = evaluate(agent, episodes=3, greedy=False, seed=7)
    envs = gym.vector.SyncVectorEnv(
        [lambda: ImageNavEnv(eval_config("test", 2, 3, ("easy", "medium"), CAMERA,
                                         max_steps=25))],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    collector = Collector(agent, envs, gamma=0.99, seed=0,
                          generator=torch.Generator().manual_seed(7))
    buf = RolloutBuffer(RolloutShape.of(agent, sum(r["episode_length"] for r in rows), 1))
    collector.collect(buf)
    envs.close()
    # replay the collected actions in a fresh env: they must retrace the harness's poses
    env = ImageNavEnv(eval_config("test", 2, 3, ("easy", "medium"), CAMERA, max_steps=25))
    obs, info = env.reset(seed=0)
    actions = buf.actions[:, 0].tolist()
    for r in rows:
        poses = [list(info["pose"])]
        for _ in range(r["episode_length"]):
            obs, _, term, trunc, info = env.step(actions.pop(0))
            poses.append(list(info["pose"]))
        np.testing.assert_allclose(poses, r["trajectory"], rtol=0, atol=1e-9)
        assert term or trunc
        obs, info = env.reset()
    env.close()
    assert not actions
    assert buf.dones[:, 0].sum() == 3 and len({r["scene_id"] for r in rows}) == 1


class _Scripted(gym.vector.VectorEnv):
    """One env with a fixed script of rewards, terminations and truncations (SAME_STEP
    autoreset: a final step reports ``final_obs``, which differs from the next episode's
    first observation)."""

    def __init__(self, rewards, terminated, truncated, pano=(4, 8, 8, 3)):
        self.num_envs = 1
        self.script = list(zip(rewards, terminated, truncated))
        self.pano = pano
        self.t = 0

    def _obs(self, value: int):
        return {"rgb": np.full((1, *self.pano), value, np.uint8),
                "goal": np.full((1, *self.pano), 255 - value, np.uint8)}

    def reset(self, seed=None, options=None):
        return self._obs(0), {"scene_id": np.array(["s"])}

    def step(self, actions):
        r, term, trunc = self.script[self.t]
        self.t += 1
        info = {"scene_id": np.array(["s"])}
        if term or trunc:  # the episode's last observation, then the next one's first
            final = {k: v[0] for k, v in self._obs(200 + self.t).items()}
            info.update(final_obs=np.array([final], dtype=object), _final_obs=np.array([True]),
                        final_info={"success": np.array([0.0])})
        return (self._obs(10 * self.t), np.array([r], np.float32), np.array([term]),
                np.array([trunc]), info)


def test_truncation_is_bootstrapped_and_termination_is_not(monkeypatch):
    """Rewards 1..5; the time limit cuts step 1, a STOP ends step 3. With V = 0.5 everywhere
    (a constant critic), gamma 0.9, lambda 0.8: r_1 = 2 + 0.9 * 0.5 = 2.45 and, by hand,
    delta = r_t + 0.9 * 0.5 * (1 - d_t) - 0.5 = [0.95, 1.95, 2.95, 3.5, 4.95];
    A_4 = 4.95, A_3 = 3.5, A_2 = 2.95 + 0.72 * 3.5 = 5.47, A_1 = 1.95, A_0 = 0.95 + 0.72 * 1.95
    = 2.354. The value bootstrapped is that of the final observation (not of the next
    episode's first), read with the action just taken as the previous one."""
    agent = MemoryAgent(AgentConfig(backbone="small", size=8, hidden=8, head_hidden=0,
                                    augment=False))
    with torch.no_grad():
        agent.policy.critic.weight.zero_()
        agent.policy.critic.bias.fill_(0.5)
    seen = []
    real = MemoryAgent.final_values

    def spy(self, s, rows, rgb, goal):
        seen.append((rows.tolist(), int(rgb.flatten()[0]), int(goal.flatten()[0]),
                     s.prev_action[rows].tolist(), s.not_done[rows].tolist()))
        return real(self, s, rows, rgb, goal)

    monkeypatch.setattr(MemoryAgent, "final_values", spy)
    envs = _Scripted([1, 2, 3, 4, 5], [False, False, False, True, False],
                     [False, True, False, False, False])
    buf = RolloutBuffer(RolloutShape(5, 1, (4, 8, 8, 3), (2, 8)))
    Collector(agent, envs, gamma=0.9).collect(buf)
    assert buf.rewards[:, 0].tolist() == pytest.approx([1, 2.45, 3, 4, 5])
    assert buf.dones[:, 0].tolist() == [0, 1, 0, 1, 0]
    adv, ret = buf.compute_returns_and_advantage(gamma=0.9, lam=0.8)
    assert adv[:, 0].tolist() == pytest.approx([2.354, 1.95, 5.47, 3.5, 4.95])
    assert ret[:, 0].tolist() == pytest.approx([2.854, 2.45, 5.97, 4.0, 5.45])
    # once, at the truncation (step 1): its final observation (202, goal 53), after the action
    # of step 1, mid-episode; the termination at step 3 asks for no value
    assert seen == [([0], 202, 53, [int(buf.actions[1, 0])], [1.0])]
    # the episode after each boundary starts afresh: no previous action, LSTM reset
    assert buf.not_done[:, 0].tolist() == [0, 1, 0, 1, 0]
    assert buf.prev_action[0, 0] == buf.prev_action[2, 0] == agent.policy.config.num_actions
    assert int(buf.rgb[2, 0].flatten()[0]) == 20  # the next episode's first observation


def test_final_value_sees_the_final_observation_in_memory(stage1):
    """V(s_T) of a truncated episode attends over the memories as if the final observation
    had been observed (``NoveltyMemory.peek``): the same value as observing it for real."""
    agent = fixed_module(stage1).agent.eval()
    s = agent.begin(2)
    rng = np.random.default_rng(0)
    pano = lambda: torch.as_tensor(rng.integers(0, 256, (2, 4, 32, 32, 3), dtype=np.uint8))  # noqa: E731
    goal = pano()
    agent.observe(s, pano(), torch.ones(2, dtype=torch.bool), ["a", "b"])
    agent.act(s, {"rgb": pano(), "goal": goal})
    final = pano()
    rows = torch.tensor([1])
    v = agent.final_values(s, rows, final[1:], goal[1:])
    before = agent.value(s, {"rgb": final, "goal": goal})  # memories without the final view
    out = agent.observe(s, final, torch.zeros(2, dtype=torch.bool))
    assert bool(out["episodic_stored"][1])  # novel: peek had something to add
    real = agent.value(s, {"rgb": final, "goal": goal})
    assert v.shape == (1,) and torch.allclose(v, real[1:], atol=1e-5)
    assert not torch.allclose(v, before[1:], atol=1e-5)


def test_a_training_encoders_goal_features_are_cached_until_its_weights_change():
    """Acting in training mode with a trainable encoder and no augmentation encodes each goal
    once until an optimiser step; the logits are those of encoding it every step."""
    torch.manual_seed(0)
    agent = MemoryAgent(AgentConfig(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False)).train()
    g = torch.Generator().manual_seed(3)
    pano = lambda: torch.randint(0, 256, (2, 4, 16, 16, 3), dtype=torch.uint8, generator=g)  # noqa
    goal = pano()
    calls = []
    agent.policy.encoder.register_forward_hook(lambda m, i, o: calls.append(len(i[0])))
    opt = torch.optim.Adam(agent.policy.parameters(), lr=1e-2)
    s, ref = agent.begin(2), agent.begin(2)
    for step in range(4):
        rgb = pano()
        agent.observe(s, rgb, torch.tensor([step == 0, step == 0]))
        agent.observe(ref, rgb, torch.tensor([step == 0, step == 0]))
        calls.clear()
        out = agent.act(s, {"rgb": rgb, "goal": goal}, greedy=True)
        # the goal once at the first step and after the weights changed, else never
        assert calls == ([2, 2] if step in (0, 2) else [2])
        with torch.no_grad():  # the reference: the policy encoding both panoramas itself
            x = agent.policy_inputs(rgb, goal)
            logits, values, ref.state, _ = agent.policy(*x[:2], ref.prev_action, ref.state,
                                                        ref.not_done, features=x[2])
        ref.prev_action, ref.not_done = out.actions, torch.ones(2)
        assert torch.allclose(out.logits, logits, atol=1e-5)
        assert torch.allclose(out.values, values, atol=1e-5)
        if step == 1:  # an update between steps: the cached goal features are stale
            agent.policy(rgb, goal, out.prev_action, agent.policy.initial_state(2),
                         torch.ones(2))[1].sum().backward()
            opt.step()
