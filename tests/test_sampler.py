"""The overlapped sampler (issue 15): env groups stepped in turn give the sequential
sampler's trajectories, and do overlap."""

import lightning as L
import numpy as np
import pytest
import torch

from memnav.envs import gl
from memnav.envs.imagenav import ImageNavConfig
from memnav.envs.render import CameraConfig
from memnav.envs.vector import make_env_groups, make_vector_env
from memnav.lit.ppo import PPOModule
from memnav.lit.reachability import ReachabilityModule
from memnav.lit.rollout import Collector, RolloutBuffer, RolloutShape

CAMERA = CameraConfig(views=4, height=32, width=32)


def _config(**kw) -> ImageNavConfig:
    return ImageNavConfig(scenes=("house_1", "house_2", "house_3", "house_4"),
                          episodes_per_scene=2, difficulties=("easy",), max_steps=7,
                          camera=CAMERA, **kw)


def test_groups_hold_the_single_vector_envs_workers():
    """Group g's workers have exactly the configs (scene shard, worker index) of the single
    vector env's workers g*k.. — the streams can only match if these do."""
    single = make_vector_env(4, _config(), asynchronous=False)
    groups = make_env_groups(4, 2, _config(), asynchronous=False)
    try:
        split = [e.config for g in groups for e in g.envs]
        assert split == [e.config for e in single.envs]
        assert [c.worker_index for c in split] == [0, 1, 2, 3]
        assert [g.num_envs for g in groups] == [2, 2]
    finally:
        single.close()
        for g in groups:
            g.close()
    with pytest.raises(ValueError, match="groups: 3 must be >= 1 and divide num_envs=4"):
        make_env_groups(4, 3, _config(), asynchronous=False)


class _Spy:
    """Records the order of a group's sends and waits."""

    def __init__(self, envs, name: str, log: list):
        self.envs, self.name, self.log, self.num_envs = envs, name, log, envs.num_envs

    def reset(self, **kw):
        return self.envs.reset(**kw)

    def step_async(self, actions):
        self.log.append(("send", self.name))
        self.envs.step_async(actions)

    def step_wait(self):
        self.log.append(("wait", self.name))
        return self.envs.step_wait()


@pytest.fixture(scope="module")
def agent(tmp_path_factory):
    """Long-term memory and R(x_t, goal): per-group acting state is exercised."""
    reach = ReachabilityModule(backbone="small", norm="batch", hidden=32,
                               pair_features="symmetric")
    path = tmp_path_factory.mktemp("stage1") / "reach.ckpt"
    torch.save({"state_dict": reach.state_dict(), "hyper_parameters": dict(reach.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    torch.manual_seed(0)
    m = PPOModule(model=dict(backbone="small", size=32, hidden=32, head_hidden=32,
                             memory="long_term", threshold=0.5, reachability_checkpoint=str(path),
                             goal_reachability=True, augment=False),
                  ppo=dict(num_envs=4, num_minibatches=1), workers=dict(vector_context="sync"))
    with torch.no_grad():  # R spread around the threshold: memory writes depend on the view
        m.agent.reach.f[4].weight.mul_(100.0)
        m.agent.reach.f[4].bias.mul_(100.0).add_(13.0)
    return m.agent.eval()


def _rollouts(agent, envs, rollouts: int = 2, steps: int = 10) -> list[RolloutBuffer]:
    collector = Collector(agent, envs, gamma=0.99, seed=5, greedy=True)
    out = []
    for _ in range(rollouts):
        buf = RolloutBuffer(RolloutShape.of(agent, steps, 4))
        out.append(collector.collect(buf))
    stats = {k: sorted(v) for k, v in collector.stats.items()}
    return out, stats


def test_overlapped_sampler_retraces_the_sequential_one(agent):
    """4 worker processes, once as one vector env (act, then step all) and once as two
    groups stepped in turn: a greedy policy's two rollouts agree in every stored input and
    output (episode ends, truncation bootstraps and the carried LSTM state and memories
    included), and group 1 is sent its step while group 0's is in flight."""
    context = "spawn" if gl.has_context_here() else None
    config = _config()
    single = make_vector_env(4, config, context=context)
    try:
        seq, seq_stats = _rollouts(agent, single)
    finally:
        single.close()
    log: list = []
    groups = make_env_groups(4, 2, config, context=context)
    try:
        spies = [_Spy(g, k, log) for k, g in enumerate(groups)]
        over, over_stats = _rollouts(agent, spies)
    finally:
        for g in groups:
            g.close()
    assert seq_stats == over_stats and len(seq_stats["episode_length"]) >= 4
    for a, b in zip(seq, over):
        assert torch.equal(a.rgb, b.rgb) and torch.equal(a.goal, b.goal)
        for name in ("actions", "prev_action", "not_done", "dones"):
            assert torch.equal(getattr(a, name), getattr(b, name)), name
        for name in ("rewards", "values", "logprobs", "last_value", "goal_score"):
            torch.testing.assert_close(getattr(a, name), getattr(b, name), rtol=1e-5,
                                       atol=1e-5, msg=name)
        for x, y in zip(a.state0, b.state0):
            torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-5)
        emb, valid, slot = a.memory
        assert torch.equal(valid, b.memory[1]) and torch.equal(slot, b.memory[2])
        torch.testing.assert_close(emb, b.memory[0], rtol=1e-5, atol=1e-5)
    assert seq[0].dones.sum() > 0 and (seq[0].rewards != seq[0].rewards[0, 0]).any()
    # overlap: each wait on a group finds the other one in flight too (but the last of a
    # rollout: group 0 is not sent a step past the rollout's end)
    assert log[:2] == [("send", 0), ("send", 1)]
    inflight, waits = set(), 0
    for what, g in log:
        if what == "send":
            inflight.add(g)
            continue
        waits += 1
        assert inflight == ({1} if waits % 20 == 0 else {0, 1}), (waits, log)
        inflight.discard(g)
    assert waits == 2 * 2 * 10


def test_sync_groups_step_like_one_vector_env(agent):
    """Groups of in-process envs (``vector_context: sync``) go through the same loop."""
    one, _ = _rollouts(agent, make_vector_env(4, _config(), asynchronous=False), rollouts=1)
    two, _ = _rollouts(agent, make_env_groups(4, 2, _config(), asynchronous=False), rollouts=1)
    assert torch.equal(one[0].actions, two[0].actions)
    np.testing.assert_array_equal(one[0].rgb.numpy(), two[0].rgb.numpy())


def _small_agent(augment: bool) -> "MemoryAgent":
    from memnav.models.agent import AgentConfig, MemoryAgent

    torch.manual_seed(0)
    return MemoryAgent(AgentConfig(backbone="small", size=32, hidden=32, head_hidden=32,
                                   augment=augment)).train()


def _perturb(agent, k: int) -> None:
    """An 'update': every weight moves (deterministically)."""
    with torch.no_grad():
        for q in agent.policy.parameters():
            q.add_(0.05 * torch.sin(torch.arange(q.numel()).view_as(q) + k))


@pytest.mark.parametrize("augment", [False, True])
def test_a_lagged_sampler_with_lag_0_is_the_sequential_sampler_bit_for_bit(augment):
    """Through the behaviour copy and the thread, lag 0 stores exactly what the collector
    acting with the learner itself stores, over rollouts with weight changes between them
    (sampled actions and augmentation draw from torch's generator in the same order)."""
    from memnav.lit.sampler import LaggedSampler

    runs = []
    for lagged in (False, True):
        agent = _small_agent(augment)
        envs = make_vector_env(2, _config(), asynchronous=False)
        try:
            torch.manual_seed(1)
            shape = RolloutShape.of(agent, 7, 2)
            if lagged:
                sampler = LaggedSampler(agent, envs, shape, 0, gamma=0.99, seed=3)
            else:
                collector, buf = Collector(agent, envs, gamma=0.99, seed=3), RolloutBuffer(shape)
            out = []
            for k in range(2):
                b = sampler.next() if lagged else collector.collect(buf)
                out.append({n: getattr(b, n).clone() for n in
                            ("rgb", "goal", "actions", "logprobs", "values", "rewards", "dones",
                             "not_done", "prev_action", "last_value")})
                _perturb(agent, k)
            stats = (sampler.stats if lagged else collector.stats)["episode_length"]
            runs.append((out, list(stats)))
        finally:
            sampler.close([envs]) if lagged else envs.close()
    (a, sa), (b, sb) = runs
    assert sa == sb and len(sa) >= 2
    for x, y in zip(a, b):
        for name in x:
            assert torch.equal(x[name], y[name]), name


def _logprobs(agent, buf) -> torch.Tensor:
    """The stored actions' log-probabilities under ``agent``'s current weights."""
    with torch.no_grad():
        x, g, f = agent.policy_inputs(buf.rgb, buf.goal)
        logits = agent.policy(x, g, buf.prev_action, buf.state0, buf.not_done, features=f)[0]
    return torch.log_softmax(logits, -1).gather(-1, buf.actions[..., None])[..., 0]


def test_with_lag_1_each_rollout_comes_from_the_policy_one_update_behind():
    """The rollout handed over at call k + 1 was collected during update k by the weights
    before it: its stored log-probabilities are those weights', not the learner's now."""
    from memnav.lit.sampler import LaggedSampler

    agent = _small_agent(False)
    envs = make_vector_env(2, _config(), asynchronous=False)
    try:
        sampler = LaggedSampler(agent, envs, RolloutShape.of(agent, 8, 2), 1, gamma=0.99,
                                seed=3, generator=torch.Generator().manual_seed(0))
        first = sampler.next()  # collected now, by the initial weights
        torch.testing.assert_close(first.logprobs, _logprobs(agent, first), rtol=1e-4, atol=1e-5)
        before = {k: v.clone() for k, v in agent.state_dict().items()}
        _perturb(agent, 0)  # update 0 (the next rollout is being collected meanwhile)
        second = sampler.next()
        now = _logprobs(agent, second)
        behind = _small_agent(False)
        behind.load_state_dict(before)
        torch.testing.assert_close(second.logprobs, _logprobs(behind, second), rtol=1e-4,
                                   atol=1e-5)
        assert not torch.allclose(second.logprobs, now, atol=1e-3)
    finally:
        sampler.close([envs])


def test_an_error_while_collecting_is_raised_by_next_and_its_episodes_are_not_counted():
    from memnav.lit.sampler import LaggedSampler

    agent = _small_agent(False)
    envs = make_vector_env(2, _config(), asynchronous=False)
    try:
        sampler = LaggedSampler(agent, envs, RolloutShape.of(agent, 8, 2), 1, gamma=0.99)
        sampler.next()
        counted = len(sampler.stats["episode_length"])
        real = sampler.collector.collect

        def broken(buf):
            real(buf)  # its episodes finish, then the collection fails
            raise RuntimeError("env worker died")

        sampler._flight.result()  # the rollout in flight: then the next collection fails
        sampler._flight = None
        sampler.collector.collect = broken
        sampler._start()
        with pytest.raises(RuntimeError, match="env worker died"):
            sampler.next()
        assert len(sampler.stats["episode_length"]) == counted
    finally:
        sampler.close([envs])
    with pytest.raises(ValueError, match="policy_lag"):
        LaggedSampler(agent, envs, RolloutShape.of(agent, 4, 2), 2, gamma=0.99)
