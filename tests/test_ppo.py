import json
import lightning as L
import numpy as np
import pytest
import torch

from memnav.envs.workers import EnvWorkerError
from memnav.lit.ppo import PPOModule
from memnav.lit.reachability import ReachabilityModule

TINY = dict(model=dict(backbone="small", size=32, hidden=32),
            ppo=dict(num_envs=2, rollout_steps=6, ppo_epochs=1, num_minibatches=2),
            task=dict(train_scenes=2, episodes_per_scene=2, difficulties=("easy",), max_steps=4),
            workers=dict(vector_context="sync"))


def tiny(**groups) -> dict:
    """TINY with ``groups`` (``model={...}``, ``ppo={...}``, ...) merged into its groups."""
    return {k: {**TINY.get(k, {}), **groups.get(k, {})} for k in {*TINY, *groups}}


@pytest.fixture(scope="module")
def stage1_ckpt(tmp_path_factory):
    m = ReachabilityModule(backbone="small", norm="group", hidden=32)
    path = tmp_path_factory.mktemp("stage1") / "reach.ckpt"
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path)


@pytest.fixture(scope="module")
def stage1_bn_ckpt(tmp_path_factory):
    """A stage-1 checkpoint with BatchNorm (stage 1's default), whose statistics move in
    train mode."""
    m = ReachabilityModule(backbone="small", norm="batch", hidden=32)
    path = tmp_path_factory.mktemp("stage1_bn") / "reach.ckpt"
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path)


@pytest.mark.parametrize("memory,score,aux,frozen", [
    ("none", False, 0.0, False), ("episodic", False, 0.0, False), ("long_term", False, 0.0, False),
    ("none", True, 1.0, False), ("episodic", True, 1.0, True)])
def test_update_recomputes_act_time_outputs(memory, score, aux, frozen, stage1_ckpt,
                                            stage1_bn_ckpt):
    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(
        memory=memory, augment=False, goal_reachability=score, aux_head=aux > 0,
        reachability_checkpoint=stage1_ckpt if memory != "none" or score else None,
        encoder_checkpoint=stage1_bn_ckpt if frozen else None, freeze_encoder=frozen),
        ppo=dict(aux_coef=aux)))
    if frozen:  # in eval mode from the start: a frozen BatchNorm never uses batch statistics
        assert not m.policy.encoder.training
    else:
        m.policy.eval()  # GroupNorm has no batch statistics, but be explicit
    ro = m.collect()
    assert ro.rgb.shape[:2] == (6, 2) and ro.dones.sum() > 0  # episodes of 4 steps end
    logprob, entropy, value, aux_pred = m.evaluate(ro, torch.arange(2))
    assert torch.allclose(logprob, ro.logprobs, atol=1e-5)
    assert torch.allclose(value, ro.values, atol=1e-5)
    assert torch.allclose(torch.exp(logprob - ro.logprobs), torch.ones_like(logprob), atol=1e-5)
    assert (ro.goal_score is not None) == score and (ro.memory is not None) == (memory != "none")
    if score:  # the stage-1 R(x_t, goal) the policy read, one per step and env (the goal's
        # embedding is cached per episode: it must follow every goal change)
        assert ro.goal_score.shape == (6, 2) and ((ro.goal_score > 0) & (ro.goal_score < 1)).all()
        with torch.no_grad():
            want = torch.stack([torch.sigmoid(m.agent.reach(ro.rgb[t], ro.goal[t]))
                                for t in range(6)])
        assert torch.allclose(ro.goal_score, want, atol=1e-5)
        assert not torch.equal(ro.goal[0], ro.goal[-1])  # goals changed within the rollout
    if aux:  # labels: unit direction vectors and distance / 3 m; a finite loss over them
        cos, sin, dist = ro.aux_target.unbind(-1)
        assert ro.aux_target.shape == (6, 2, 3) and torch.allclose(cos**2 + sin**2,
                                                                   torch.ones_like(cos))
        assert (dist > 0).all() and (dist < 4 / 3).all()
        adv, ret = torch.zeros(6, 2), torch.zeros(6, 2)
        _, stats = m.ppo_loss(ro, torch.arange(2), adv, ret)
        assert aux_pred.shape == (6, 2, 3)
        assert stats["aux_loss"] > 0 and torch.isfinite(stats["aux_loss"])
    else:
        assert aux_pred is None and ro.aux_target is None
    if memory != "none":
        emb, valid, kind = ro.memory
        assert valid[0].any(1).all(), "the first observation is always stored"
        assert (kind == 1).any() == (memory == "long_term")
    # a frozen encoder without augmentation: the update reuses the act-time features, and the
    # goal's (encoded once per episode) follow every goal change
    assert m.agent.caches_features == frozen and (ro.obs_feats is not None) == frozen
    if frozen:
        with torch.no_grad():
            for t in range(6):
                assert torch.allclose(ro.obs_feats[t], m.policy.encode_views(ro.rgb[t]), atol=1e-5)
                assert torch.allclose(ro.goal_feats[t], m.policy.encode_views(ro.goal[t]),
                                      atol=1e-5)
        assert not torch.equal(ro.goal[0], ro.goal[-1])  # goals changed within the rollout
        ro.obs_feats += 1.0  # the update reads the stored features, not the panoramas
        assert not torch.allclose(m.evaluate(ro, torch.arange(2))[2], value)
    m.teardown("fit")


def test_the_policy_reads_the_bearing_networks_prediction(stage1_ckpt, bearing_ckpt,
                                                          near_goal_ckpt, tmp_path):
    """With ``bearing_checkpoint`` and ``near_goal_checkpoint`` the policy reads R(x_t, goal),
    the frozen bearing network's (cos, sin, distance) and the near-goal detector's probability
    of every step's panorama and goal; the update recomputes the act-time outputs; a
    checkpoint rebuilds both networks without their files; and a bad file is named."""
    from pathlib import Path

    from memnav.models.agent import MemoryAgent
    from memnav.models.bearing import load_bearing_net
    from memnav.models.near_goal import load_near_goal_net

    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=False, goal_reachability=True,
                                    reachability_checkpoint=stage1_ckpt,
                                    bearing_checkpoint=bearing_ckpt,
                                    near_goal_checkpoint=near_goal_ckpt)))
    m.policy.eval()
    ro = m.collect()
    assert ro.goal_score.shape == (6, 2, 5)
    net, det = load_bearing_net(bearing_ckpt), load_near_goal_net(near_goal_ckpt)
    with torch.no_grad():
        want = torch.stack([net(ro.rgb[t], ro.goal[t]) for t in range(6)])
        near = torch.stack([torch.sigmoid(det(ro.rgb[t], ro.goal[t])) for t in range(6)])
        reach = torch.stack([torch.sigmoid(m.agent.reach(ro.rgb[t], ro.goal[t]))
                             for t in range(6)])
    assert torch.allclose(ro.goal_score[..., 1:4], want, atol=1e-5)
    assert torch.allclose(ro.goal_score[..., 4], near, atol=1e-5) and near.std() > 0
    assert torch.allclose(ro.goal_score[..., 0], reach, atol=1e-5)
    assert not torch.equal(ro.goal[0], ro.goal[-1])  # the cached goal features followed
    logprob, _, value, _ = m.evaluate(ro, torch.arange(2))
    assert torch.allclose(logprob, ro.logprobs, atol=1e-5)
    assert torch.allclose(value, ro.values, atol=1e-5)
    ckpt = {"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
            "pytorch-lightning_version": L.__version__}
    m.on_save_checkpoint(ckpt)
    torch.save(ckpt, tmp_path / "ppo.ckpt")
    moved = [tmp_path / "moved.pt", tmp_path / "moved_near.pt"]
    Path(bearing_ckpt).rename(moved[0])
    Path(near_goal_ckpt).rename(moved[1])
    try:
        agent = MemoryAgent.from_checkpoint(tmp_path / "ppo.ckpt")
    finally:
        moved[0].rename(bearing_ckpt)
        moved[1].rename(near_goal_ckpt)
    with torch.no_grad():
        got = agent.goal_score(ro.rgb[0], ro.goal[0])
    assert torch.allclose(got[:, 1:4], want[0], atol=1e-5)
    assert torch.allclose(got[:, 4], near[0], atol=1e-5)
    torch.save({"state_dict": {}}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match=r"bearing_checkpoint .*bad\.pt: expected"):
        PPOModule(**tiny(model=dict(bearing_checkpoint=str(tmp_path / "bad.pt"))))
    with pytest.raises(ValueError, match=r"near-goal checkpoint .*bad\.pt: expected"):
        PPOModule(**tiny(model=dict(near_goal_checkpoint=str(tmp_path / "bad.pt"))))


def test_policy_agent_caching_the_goal_acts_as_without(stage1_ckpt):
    """PolicyAgent (through MemoryAgent) encodes each goal once per episode; an agent that
    runs every network on both panoramas at every step reaches the same LSTM states,
    attention weights and actions across an episode change."""
    from memnav.envs.imagenav import ImageNavEnv
    from memnav.envs.render import CameraConfig
    from memnav.eval.agents import PolicyAgent
    from memnav.eval.harness import eval_config
    from memnav.models.encoder import PanoramaEncoder

    class PerStepAgent(PolicyAgent):
        @torch.no_grad()
        def act(self, env, obs, info):
            if not self.first:
                self._observe(env, obs, False, None)
            self.first = False
            s, net = self.acting, self.agent
            rgb, goal = (torch.as_tensor(obs[k])[None] for k in ("rgb", "goal"))
            f = PanoramaEncoder.to_float
            logits, _, s.state, weights = net.policy(
                f(rgb), f(goal), s.prev_action, s.state, s.not_done, s.memory.contents(),
                torch.sigmoid(net.reach(rgb, goal)))
            action = torch.multinomial(torch.softmax(logits, -1), 1, generator=self.gen)[:, 0]
            self.attention, s.prev_action, s.not_done = weights[0].numpy(), action, torch.ones(1)
            return int(action[0])

    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(memory="episodic", goal_reachability=True,
                                    reachability_checkpoint=stage1_ckpt))).eval()
    cached = PolicyAgent(m.agent, greedy=False, seed=1)
    reference = PerStepAgent(m.agent, greedy=False, seed=1)
    encoded = []  # goals each cache was asked to compute
    for cache in filter(None, cached.acting.goal_caches):  # those this agent has
        cache.fn = lambda goal, fn=cache.fn: encoded.append(len(goal)) or fn(goal)
    env = ImageNavEnv(eval_config("test", num_scenes=1, episodes_per_scene=2,
                                  difficulties=("easy",), max_steps=4,
                                  camera=CameraConfig(views=4, height=32, width=32)))
    goals = []
    try:
        obs, info = env.reset(seed=0)
        for _ in range(2):
            goals.append(obs["goal"].copy())
            for agent in (cached, reference):
                agent.reset(env, obs, info)
            done = False
            while not done:
                action = cached.act(env, obs, info)
                assert reference.act(env, obs, info) == action
                for a, b in zip(cached.acting.state, reference.acting.state):
                    assert torch.allclose(a, b, atol=1e-5)
                assert np.allclose(cached.attention, reference.attention, atol=1e-5)
                obs, _, term, trunc, info = env.step(action)
                done = term or trunc
            obs, info = env.reset()
    finally:
        env.close()
    assert not np.array_equal(goals[0], goals[1])  # the caches saw the goal change
    assert encoded == [1, 1, 1, 1]  # features and embedding of each episode's goal, once


def test_augmentation_is_redrawn_at_update_time():
    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=True)))
    ro = m.collect()
    logprob, *_ = m.evaluate(ro, torch.arange(2))
    assert not torch.allclose(logprob, ro.logprobs, atol=1e-4)
    m.teardown("fit")


@pytest.mark.parametrize("memory", ["none", "episodic"])
def test_augment_replay_updates_on_the_draw_the_agent_acted_on(memory, stage1_ckpt):
    """With ``augment_replay`` the buffer keeps the features of the act-time augmentation
    draw: before any update the ratio is exactly 1 (a fresh draw moves it), and the kept
    features are augmented ones (not the plain panoramas' features)."""
    torch.manual_seed(0)
    model = dict(augment=True, freeze_encoder=True, encoder_checkpoint=stage1_ckpt,
                 reachability_checkpoint=stage1_ckpt, memory=memory)
    m = PPOModule(**tiny(model=dict(model, augment_replay=True)))
    assert m.agent.keeps_features and not m.agent.caches_features
    ro = m.collect()
    assert ro.obs_feats is not None and ro.obs_feats.shape[:3] == (6, 2, 4)
    logprob, _, value, _ = m.evaluate(ro, torch.arange(2))
    assert torch.allclose(logprob, ro.logprobs, atol=1e-5)
    assert torch.allclose(value, ro.values, atol=1e-5)
    with torch.no_grad():
        plain = torch.stack([m.policy.encode_views(ro.rgb[t]) for t in range(6)])
    assert not torch.allclose(ro.obs_feats, plain, atol=1e-3)  # the augmented draw's
    m.teardown("fit")
    torch.manual_seed(0)
    fresh = PPOModule(**tiny(model=model))
    ro = fresh.collect()
    assert ro.obs_feats is None
    assert not torch.allclose(fresh.evaluate(ro, torch.arange(2))[0], ro.logprobs, atol=1e-4)
    fresh.teardown("fit")
    with pytest.raises(ValueError, match="augment_replay needs freeze_encoder"):
        PPOModule(**tiny(model=dict(augment=True, augment_replay=True)))


def test_two_updates_with_lightning():
    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=True)))
    before = [p.detach().clone() for p in m.policy.parameters()]
    # Lightning counts optimiser steps: ppo_epochs x num_minibatches per update
    trainer = L.Trainer(max_steps=2 * 1 * 2, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(m)
    assert m.env_steps == 2 * 6 * 2
    changed = [not torch.equal(a, b) for a, b in zip(before, m.policy.parameters())]
    assert sum(changed) > len(changed) // 2
    metrics = trainer.callback_metrics
    assert "env_steps_per_s" in metrics and "train/entropy" in metrics
    assert len(m.stats["episode_length"]) > 0


def test_val_during_fit_draws_the_curve_and_trains_as_the_run_without_it(tmp_path):
    """``evaluation.during_fit`` with ``val_check_interval`` 1: a val point after every
    update at its env steps (in ``val_curve.json`` and the checkpoint), and the same weights
    as the run without the passes (they leave the random streams as they found them)."""
    def fit(during: bool, root):
        torch.manual_seed(0)
        m = PPOModule(**tiny(model=dict(augment=True), evaluation=dict(
            scenes=1, episodes_per_scene=2, difficulties=["easy"], max_steps=3,
            during_fit=during)))
        trainer = L.Trainer(max_steps=3 * 1 * 2, val_check_interval=1, check_val_every_n_epoch=None,
                            accelerator="cpu", logger=False, enable_checkpointing=False,
                            default_root_dir=root, enable_progress_bar=False,
                            enable_model_summary=False)
        trainer.fit(m)
        return m, trainer

    (curved, trainer), (plain, _) = fit(True, tmp_path / "a"), fit(False, tmp_path / "b")
    assert [p["env_steps"] for p in curved.val_curve] == [12, 24, 36]  # 2 envs x 6 steps
    assert [p["updates"] for p in curved.val_curve] == [1, 2, 3]
    assert all(p["val_episodes"] == 2 and 0 <= p["val_success"] <= 1 for p in curved.val_curve)
    assert json.loads((tmp_path / "a" / "val_curve.json").read_text()) == curved.val_curve
    assert plain.val_curve == [] and not (tmp_path / "b" / "val_curve.json").exists()
    for a, b in zip(curved.policy.parameters(), plain.policy.parameters()):
        assert torch.equal(a, b)
    trainer.save_checkpoint(tmp_path / "c.ckpt")
    resumed = PPOModule(**tiny(model=dict(augment=True)))
    resumed.on_load_checkpoint(torch.load(tmp_path / "c.ckpt", weights_only=True))
    assert resumed.val_curve == curved.val_curve


def test_update_logs_means_over_all_minibatches(monkeypatch):
    """One update = 2 epochs x 2 minibatches; what is logged is the mean of the four
    minibatches' statistics, not the last one's."""
    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=False), ppo=dict(ppo_epochs=2)))
    calls = []
    real = PPOModule.ppo_loss

    def counted(self, *args):
        loss, stats = real(self, *args)
        calls.append(float(stats["approx_kl"]))
        return loss, {**stats, "call": torch.tensor(float(len(calls)))}

    monkeypatch.setattr(PPOModule, "ppo_loss", counted)
    trainer = L.Trainer(max_steps=4, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(m)
    metrics = trainer.callback_metrics
    assert len(calls) == 4 and float(metrics["train/call"]) == pytest.approx(2.5)
    assert float(metrics["train/approx_kl"]) == pytest.approx(sum(calls) / 4, abs=1e-6)
    assert calls[0] == pytest.approx(0.0, abs=1e-6) and max(calls) > 0  # moves after a step


def test_the_progress_bar_counts_env_steps_to_the_budget():
    """PPO's bar shows env steps against ppo.max_env_steps, not optimiser steps."""
    from memnav.lit.callbacks import EnvStepProgressBar

    torch.manual_seed(0)
    m = PPOModule(**tiny(ppo=dict(max_env_steps=48)))
    bar = EnvStepProgressBar()
    trainer = L.Trainer(max_steps=-1, max_epochs=-1, accelerator="cpu", logger=False,
                        enable_checkpointing=False, callbacks=[bar], enable_model_summary=False)
    trainer.fit(m)
    assert m.env_steps == 48  # 4 updates of 2 envs x 6 steps
    assert bar.train_progress_bar.n == 48 and bar.train_progress_bar.total == 48
    assert trainer.global_step == 4 * 2  # the optimiser steps it used to count


def test_bad_options():
    with pytest.raises(ValueError, match="reachability_checkpoint"):
        PPOModule(**tiny(model=dict(memory="episodic")))
    with pytest.raises(ValueError, match="goal_reachability needs reachability_checkpoint"):
        PPOModule(**tiny(model=dict(goal_reachability=True)))
    with pytest.raises(ValueError, match="aux_coef must be >= 0"):
        PPOModule(**tiny(ppo=dict(aux_coef=-1.0)))
    with pytest.raises(ValueError, match="aux_coef > 0 and model.aux_head go together"):
        PPOModule(**tiny(ppo=dict(aux_coef=1.0)))
    with pytest.raises(ValueError, match="aux_coef=0.0, aux_head=True"):
        PPOModule(**tiny(model=dict(aux_head=True)))
    with pytest.raises(ValueError, match="divisible"):
        PPOModule(**tiny(ppo=dict(num_envs=3)))
    with pytest.raises(ValueError, match=r"PPOConfig: unknown option\(s\) \['lr_typo'\]"):
        PPOModule(**tiny(ppo=dict(lr_typo=1.0)))


VARIANTS = ["rl_baseline", "data_aug", "ep_memory", "lt_memory"]
SMALL = ["--model.ppo.num_envs", "2", "--model.ppo.rollout_steps", "8", "--model.model.size", "32"]


def variant(name: str, base: str = "cpu") -> list[str]:
    """The ``--config`` arguments of an ablation: a base and its variant fragment."""
    return ["--config", f"configs/ppo/{base}.yaml", "--config", f"configs/ppo/variants/{name}.yaml"]


@pytest.mark.parametrize("name", VARIANTS)
def test_every_cpu_variant_trains_two_steps(name, stage1_ckpt, tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    args = [sys.executable, "-m", "memnav.lit", "fit", *variant(name), "--trainer.max_steps", "2",
            *SMALL, "--model.model.reachability_checkpoint", stage1_ckpt,
            "--trainer.logger.init_args.save_dir", str(tmp_path),
            "--trainer.logger.init_args.name", f"ppo_{name}"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / f"ppo_{name}" / "version_0"
    assert (run / "summary.json").exists(), proc.stdout[-2000:]
    summary = json.loads((run / "summary.json").read_text())
    for key in ("env_steps_per_s", "train_success", "train_spl", "learning_curve_png"):
        assert key in summary, key
    assert (run / "pictures" / "learning_curve.png").exists()
    config = (run / "config.yaml").read_text()
    want = {"rl_baseline": "memory: none", "data_aug": "memory: none",
            "ep_memory": "memory: episodic", "lt_memory": "memory: long_term"}[name]
    assert want in config and f"augment: {str(name != 'rl_baseline').lower()}" in config


def _flat(d, prefix=""):
    out = {}
    for k, v in (d or {}).items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_composed_variant_configs_differ_from_their_base_only_in_the_fragment(print_configs):
    """Each ablation is its base plus one fragment: the printed configs parse, and differ from
    the base's exactly in the fragment's keys whose values change; the paper base with DDP
    keeps its scale."""
    from pathlib import Path

    import yaml

    root = Path(__file__).parents[1]
    runs = {}
    for base in ("cpu", "paper"):
        extra = ["--config", "configs/trainer/ddp.yaml"] if base == "paper" else []
        runs[base] = ["--config", f"configs/ppo/{base}.yaml", *extra]
        for name in VARIANTS:
            runs[f"{base}/{name}"] = variant(name, base) + extra
    printed = {k: _flat(yaml.safe_load(v)) for k, v in print_configs(runs).items()}
    assert printed["paper"]["model.init_args.model.backbone"] == "resnet18"
    assert printed["paper"]["model.init_args.ppo.max_env_steps"] == 500_000_000
    assert printed["cpu"]["model.init_args.model.backbone"] == "small"
    for base in ("cpu", "paper"):
        for name in VARIANTS:
            fragment = _flat(yaml.safe_load((root / f"configs/ppo/variants/{name}.yaml").read_text()))
            got, ref = printed[f"{base}/{name}"], printed[base]
            changed = {k for k in got.keys() | ref.keys() if got.get(k) != ref.get(k)}
            want = {k for k, v in fragment.items() if ref.get(k) != v}
            assert changed == want, (base, name, changed, want)
            assert all(k.startswith("model.init_args.model.") for k in fragment)
    # the variants differ where the paper's do: augmentation, then which memory
    mem = {n: printed[f"cpu/{n}"]["model.init_args.model.memory"] for n in VARIANTS}
    aug = {n: printed[f"cpu/{n}"]["model.init_args.model.augment"] for n in VARIANTS}
    assert mem == {"rl_baseline": "none", "data_aug": "none", "ep_memory": "episodic",
                   "lt_memory": "long_term"}
    assert aug == {"rl_baseline": False, "data_aug": True, "ep_memory": True, "lt_memory": True}


def test_atomic_checkpoint_survives_a_failed_write(tmp_path, monkeypatch):
    from memnav.lit.checkpoint_io import AtomicCheckpointIO, CheckpointWriteError

    io = AtomicCheckpointIO()
    path = tmp_path / "last.ckpt"
    io.save_checkpoint({"step": 1}, path)

    def broken_save(obj, f, *a, **k):
        f.write(b"half a checkpoint")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(torch, "save", broken_save)
    said = f"{path}: .*No space left on device.*previous last.ckpt is intact"
    with pytest.raises(CheckpointWriteError, match=said):
        io.save_checkpoint({"step": 2}, path)
    monkeypatch.undo()
    assert io.load_checkpoint(path)["step"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["last.ckpt"]


def test_resume_continues_counters_and_curves(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    base = [sys.executable, "-m", "memnav.lit", "fit", *variant("data_aug"), *SMALL,
            "--trainer.logger.init_args.save_dir", str(tmp_path),
            "--checkpoint.every_n_train_steps", "4", "--trainer.log_every_n_steps", "1"]
    # one update = ppo_epochs (2) x num_minibatches (2) = 4 optimiser steps
    first = subprocess.run(base + ["--trainer.max_steps", "4"], capture_output=True, text=True,
                           timeout=300, cwd=root)
    assert first.returncode == 0, first.stderr[-3000:]
    run = tmp_path / "ppo_cpu"
    ckpt = run / "version_0" / "checkpoints" / "last.ckpt"
    state = torch.load(ckpt, weights_only=False)
    assert state["memnav"]["env_steps"] == 16 and state["global_step"] == 4
    # a flag on the command line wins over the checkpoint's hyperparameters (Lightning's
    # own merge puts the checkpoint's entropy_coef back, silently)
    old = state["hyper_parameters"]["ppo"]["entropy_coef"]
    second = subprocess.run(base + ["--trainer.max_steps", "8", "--ckpt_path", str(ckpt),
                                    f"--model.ppo.entropy_coef={old / 2}"],
                            capture_output=True, text=True, timeout=300, cwd=root)
    assert second.returncode == 0, second.stderr[-3000:]
    assert f"ppo.entropy_coef {old!r} -> {old / 2!r}" in second.stderr
    summary = json.loads((run / "version_1" / "summary.json").read_text())
    assert summary["global_step"] == 8 and summary["env_steps"] == 32.0
    resumed = torch.load(run / "version_1" / "checkpoints" / "last.ckpt", weights_only=False)
    assert resumed["hyper_parameters"]["ppo"]["entropy_coef"] == old / 2
    assert resumed["hyper_parameters"]["model"] == state["hyper_parameters"]["model"]


def test_model_flags_read_the_command_line_as_nested_init_args():
    from memnav.lit.cli import changes, deep_update, model_flags

    flags = model_flags(["fit", "--config", "x.yaml", "--model.imitation.dagger_rounds", "3",
                         "--model.imitation.beta=0.5", "--trainer.max_time", "00:01:00:00",
                         "--model.init_args.ppo.lr", "1e-3", "--ckpt_path", "a.ckpt",
                         "--model.task.scenes", "split:val:2", "--model.model.goal_fusion",
                         "true"])
    assert flags == {"imitation": {"dagger_rounds": 3, "beta": 0.5}, "ppo": {"lr": 1e-3},
                     "task": {"scenes": "split:val:2"}, "model": {"goal_fusion": True}}
    saved = {"imitation": {"dagger_rounds": 1, "beta": 0.75, "episodes": 9},
             "model": {"goal_fusion": True, "size": 64}}
    merged = deep_update(saved, flags)
    assert merged["imitation"] == {"dagger_rounds": 3, "beta": 0.5, "episodes": 9}
    assert merged["model"] == {"goal_fusion": True, "size": 64}
    assert [k for k, *_ in changes(saved, flags)] == ["imitation.dagger_rounds",
                                                     "imitation.beta", "ppo", "task"]


def test_cli_trainer_writes_checkpoints_atomically(tmp_path):
    from pathlib import Path

    from memnav.lit.checkpoint_io import AtomicCheckpointIO, CheckpointWriteError
    from memnav.lit.cli import MemnavCLI

    root = Path(__file__).parents[1]
    cli = MemnavCLI(L.LightningModule, None, subclass_mode_model=True, run=False,
                    args=["--config", str(root / "configs/ppo/cpu.yaml"),
                          "--trainer.logger.init_args.save_dir", str(tmp_path)])
    assert isinstance(cli.trainer.strategy.checkpoint_io, AtomicCheckpointIO)
    assert isinstance(cli.model, PPOModule)


def test_killed_env_worker_is_restarted_and_training_goes_on():
    """A killed worker restarts its group (the other group's episodes go on); the next crash
    past ``max_env_restarts`` is an error naming the worker by its index over all groups."""
    import os
    import signal

    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=False),
                         workers=dict(vector_context=None, max_env_restarts=1, env_groups=2)))
    m.collect()
    first, second = m._envs
    os.kill(second.env.processes[0].pid, signal.SIGKILL)  # worker 1
    ro = m.collect()  # the first step meets the dead worker: its group restarts
    assert (second.restarts, first.restarts) == (1, 0)
    assert ro.dones[0, 1] == 1 and ro.rewards[0, 1] == 0
    assert ro.not_done[1, 1] == 0  # the LSTM starts over after the restart
    assert ro.not_done[1:, 0].sum() > 0  # worker 0's episodes went on
    os.kill(second.env.processes[0].pid, signal.SIGKILL)
    with pytest.raises(EnvWorkerError, match=r"worker 1 exited with code -9 during step in "
                                             r"scene house_\d+, episode \S+"):
        m.collect()
    m.teardown("fit")


def test_cli_test_on_a_tiny_checkpoint_writes_table_and_summary(stage1_ckpt, near_goal_ckpt,
                                                                 tmp_path):
    import hashlib
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    common = [*variant("ep_memory"), *SMALL, "--model.model.reachability_checkpoint", stage1_ckpt,
              "--trainer.logger.init_args.save_dir", str(tmp_path)]
    def cli(command: str, *args: str) -> None:
        proc = subprocess.run([sys.executable, "-m", "memnav.lit", command, *common, *args],
                              capture_output=True, text=True, timeout=300, cwd=root)
        assert proc.returncode == 0, proc.stderr[-3000:]

    cli("fit", "--trainer.max_steps", "4")
    ckpt = tmp_path / "ppo_cpu" / "version_0" / "checkpoints" / "last.ckpt"
    # the second of two shards: the second test house's 4 episodes, named by a protocol file
    (tmp_path / "two.yaml").write_text("split: test\nscenes: 2\nepisodes_per_scene: 4\n"
                                       "max_steps: 8\nseed: 0\n")
    cli("test", "--ckpt_path", str(ckpt), "--model.evaluation.protocol", str(tmp_path / "two.yaml"),
        "--model.evaluation.shard", "1", "--model.evaluation.num_shards", "2")
    run = tmp_path / "ppo_cpu" / "version_1"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stage"] == "test" and summary["split"] == "test"
    assert summary["shard"] == [1, 2]
    overall = summary["results"]["overall"]
    assert overall["success"]["n"] == 4 and 0 <= overall["spl"]["mean"] <= 1
    assert set(summary["results"]) == {"easy", "medium", "hard", "extra", "overall"}
    table = (run / "test" / "table.md").read_text()
    assert table.startswith("| Method | easy Succ. |") and "+ episodic memory" in table
    episodes = json.loads((run / "test" / "episodes.json").read_text())["episodes"]
    assert len(episodes) == 4 and all(len(e["memory_episodic"]) >= 1 for e in episodes)
    assert all(len(e["trajectory"]) == e["episode_length"] + 1 for e in episodes)
    assert (run / "test" / "trajectories.png").exists() and (run / "test" / "memory.png").exists()
    # the same checkpoint through `memnav.eval run` (MemoryAgent without Lightning) acts the
    # same on the same episodes, and says where they came from
    from memnav.eval.protocol import load_protocol
    from memnav.eval.run import run_shard

    path = run_shard(f"policy:{ckpt}", load_protocol(tmp_path / "two.yaml"), tmp_path / "run",
                     shard=1, num_shards=2)
    ran = json.loads(path.read_text())
    rows = ran["episodes"]
    assert ran["method"] == "+ episodic memory" and ran["provenance"]["protocol"] == "two"
    assert ran["provenance"]["checkpoint_sha256"] == hashlib.sha256(ckpt.read_bytes()).hexdigest()
    assert {r["scene_id"] for r in rows} == {episodes[0]["scene_id"]}
    assert [r["episode_id"] for r in rows] == [e["episode_id"] for e in episodes]
    assert [r["trajectory"] for r in rows] == [e["trajectory"] for e in episodes]
    assert [r["memory_episodic"] for r in rows] == [e["memory_episodic"] for e in episodes]
    # with a STOP veto above every probability no episode ends by STOP (the flags of a
    # recipe's test stage: --veto-detector, --veto-below)
    from memnav.eval.run import AgentOptions

    vetoed = json.loads(run_shard(f"policy:{ckpt}", load_protocol(tmp_path / "two.yaml"),
                                  tmp_path / "veto", AgentOptions(veto_detector=near_goal_ckpt,
                                                                  veto_below=1.0),
                                  shard=1, num_shards=2).read_text())
    assert vetoed["method"] == "+ episodic memory + no STOP at p(near) < 1"
    assert not any(r["stopped"] for r in vetoed["episodes"])
    assert [r["episode_length"] for r in vetoed["episodes"]] == [8] * 4
    for plain, v in zip(rows, vetoed["episodes"]):  # the same walk up to the first refusal
        assert v["trajectory"][:len(plain["trajectory"]) - 1] == plain["trajectory"][:-1]
        assert v["vetoed_stops"] >= plain["stopped"]
    # fit does not evaluate by itself (eval_during_fit is off); validate uses the val houses
    assert not (tmp_path / "ppo_cpu" / "version_0" / "validate").exists()
    cli("validate", "--ckpt_path", str(ckpt), "--model.evaluation.scenes", "1",
        "--model.evaluation.episodes_per_scene", "2", "--model.evaluation.max_steps", "4")
    vrun = tmp_path / "ppo_cpu" / "version_2"
    vsum = json.loads((vrun / "summary.json").read_text())
    assert vsum["stage"] == "validate" and vsum["split"] == "val"
    vep = json.loads((vrun / "validate" / "episodes.json").read_text())["episodes"]
    assert len(vep) == 2 and all(e["scene_id"].startswith("house_1000") for e in vep)


def test_testing_with_the_stop_rule_stops_where_the_bearing_network_says(stage1_ckpt,
                                                                         bearing_ckpt, tmp_path):
    """``evaluation.stop_below`` wraps the policy in the goal-bearing STOP rule
    (``memnav.eval.stop_rule``): above every prediction, each test episode ends at its first
    step by STOP, and the method says so; a policy with no bearing network is told why not."""
    from memnav.eval.stop_rule import NearGoalStop

    torch.manual_seed(0)
    ev = dict(scenes=1, episodes_per_scene=3, max_steps=6, stop_below=1000.0)
    m = PPOModule(**tiny(model=dict(augment=False, goal_reachability=True,
                                    reachability_checkpoint=stage1_ckpt,
                                    bearing_checkpoint=bearing_ckpt), evaluation=ev))
    trainer = L.Trainer(accelerator="cpu", default_root_dir=tmp_path, logger=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.test(m)
    assert isinstance(m._eval_agent, NearGoalStop) and m._eval_agent.signal.net is m.agent.bearing
    run = json.loads((tmp_path / "test" / "episodes.json").read_text())
    assert run["method"] == "RL baseline + STOP under 1000 m"
    assert [(e["episode_length"], e["stopped"]) for e in run["episodes"]] == [(1, True)] * 3
    blind = PPOModule(**tiny(model=dict(augment=False), evaluation=ev))
    with pytest.raises(ValueError, match="stop_below: the policy reads no goal-bearing"):
        L.Trainer(accelerator="cpu", default_root_dir=tmp_path, logger=False,
                  enable_progress_bar=False, enable_model_summary=False).test(blind)


def test_testing_with_the_near_goal_detector_stops_where_it_says(near_goal_ckpt, tmp_path):
    """``evaluation.stop_detector`` wraps any policy in the detector's STOP rule: at
    ``stop_above`` 0 every episode ends at its first step by STOP, at 1 the episodes are the
    policy's own; the method names it; both rules at once is an error naming them."""
    def run(**ev):
        torch.manual_seed(0)
        m = PPOModule(**tiny(model=dict(augment=False),
                             evaluation=dict(scenes=1, episodes_per_scene=3, max_steps=6, **ev)))
        root = tmp_path / f"run{len(list(tmp_path.iterdir()))}"
        L.Trainer(accelerator="cpu", default_root_dir=root, logger=False,
                  enable_progress_bar=False, enable_model_summary=False).test(m)
        return json.loads((root / "test" / "episodes.json").read_text())

    plain = run()["episodes"]
    at_once, never = (run(stop_detector=near_goal_ckpt, stop_above=p) for p in (0.0, 1.0))
    assert at_once["method"] == "RL baseline + STOP at p(near) > 0"
    assert never["method"] == "RL baseline + STOP at p(near) > 1"
    assert [(e["episode_length"], e["stopped"]) for e in at_once["episodes"]] == [(1, True)] * 3
    assert [(e["episode_length"], e["trajectory"]) for e in never["episodes"]] == \
        [(e["episode_length"], e["trajectory"]) for e in plain]
    assert any(e["episode_length"] > 1 for e in plain)  # the policy alone walks on
    with pytest.raises(ValueError, match="stop_below .* stop_detector"):
        PPOModule(**tiny(model=dict(augment=False),
                         evaluation=dict(stop_below=1.0, stop_detector=near_goal_ckpt)))


def test_policy_encoder_from_stage1_stays_frozen(stage1_ckpt):
    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=False, encoder_checkpoint=stage1_ckpt,
                                    freeze_encoder=True)))
    g = ReachabilityModule.load_from_checkpoint(stage1_ckpt, map_location="cpu").net.g.eval()
    pano = torch.randint(0, 256, (3, 4, 32, 32, 3), dtype=torch.uint8)
    m.policy.train()  # Lightning's fit mode: the frozen encoder must stay in eval mode
    assert not m.policy.encoder.training
    assert torch.allclose(m.policy.encoder(pano).sum(1), g(pano), atol=1e-5)
    before = [p.clone() for p in m.policy.encoder.parameters()]
    trainer = L.Trainer(max_steps=2, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(m)
    assert all(torch.equal(a, b) for a, b in zip(before, m.policy.encoder.parameters()))
    assert not any(p.requires_grad for p in m.policy.encoder.parameters())
    with pytest.raises(ValueError, match="backbone"):
        PPOModule(**tiny(model=dict(backbone="resnet18", encoder_checkpoint=stage1_ckpt)))


def test_learning_curve_config_trains_with_a_stage1_encoder(stage1_ckpt, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    args = [sys.executable, "-m", "memnav.lit", "fit", "--config", "configs/ppo/cpu.yaml",
            "--config", "configs/ppo/recipes/learning_curve_cpu.yaml", "--trainer.max_steps", "4",
            *SMALL, "--model.model.encoder_checkpoint", stage1_ckpt,
            "--model.model.reachability_checkpoint", stage1_ckpt, "--trainer.log_every_n_steps", "1",
            "--trainer.logger.init_args.save_dir", str(tmp_path)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    import csv

    rows = list(csv.DictReader(open(tmp_path / "ppo_learning_curve_cpu" / "version_0" /
                                    "metrics.csv")))
    freq = [float(rows[-1][f"actions/{a}"]) for a in ("stop", "forward", "left", "right")]
    assert abs(sum(freq) - 1) < 1e-5
    # the same run logs to TensorBoard beside the CSV, the same scalars
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = list((tmp_path / "ppo_learning_curve_cpu" / "version_0" / "tensorboard").glob(
        "events.out.tfevents.*"))
    assert len(events) == 1
    acc = EventAccumulator(str(events[0]))
    acc.Reload()
    assert "actions/stop" in acc.Tags()["scalars"]
    assert acc.Scalars("actions/stop")[-1].value == pytest.approx(float(rows[-1]["actions/stop"]))


def test_sigterm_stops_at_the_next_step_with_the_last_update_checkpointed(tmp_path):
    import os
    import signal

    from lightning.pytorch.callbacks import ModelCheckpoint

    from memnav.interrupt import Interrupted

    class Terminate(L.Callback):  # as `kill` or a scheduler would, as the second update starts
        def on_train_batch_start(self, trainer, *args):
            if trainer.global_step == 2:
                os.kill(os.getpid(), signal.SIGTERM)

    torch.manual_seed(0)
    m = PPOModule(**tiny(model=dict(augment=False)))
    trainer = L.Trainer(max_steps=400, accelerator="cpu", logger=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[
                            Terminate(), ModelCheckpoint(dirpath=tmp_path, save_last=True,
                                                         every_n_train_steps=1000)])
    with pytest.raises(Interrupted) as stopped:
        trainer.fit(m)
    assert stopped.value.signum == signal.SIGTERM
    assert stopped.value.memnav_interrupted.checkpoint == str(tmp_path / "last.ckpt")
    # the second update's rollout was cut at its first env step: only the first counts
    assert m.env_steps == 6 * 2 and m._envs is None  # and the env workers are closed
    state = torch.load(tmp_path / "last.ckpt", weights_only=True)
    assert state["memnav"]["env_steps"] == m.env_steps and state["global_step"] == 2
    resumed = PPOModule(**tiny(model=dict(augment=False)))
    resumed.on_load_checkpoint(state)
    assert resumed.env_steps == m.env_steps
