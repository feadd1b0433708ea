"""PPO fine-tuning from a stage-2 or imitation checkpoint: ``init_checkpoint``, PIRLNav's critic
warm-up and actor learning-rate ramp, ``reinit_critic``."""

import lightning as L
import pytest
import torch

from memnav.lit.options import PPOConfig
from memnav.lit.ppo import PPOModule

LR = 1e-3
BASE = dict(model=dict(backbone="small", size=32, hidden=32, head_hidden=16, augment=False),
            ppo=dict(num_envs=2, rollout_steps=4, ppo_epochs=1, num_minibatches=2, lr=LR),
            task=dict(train_scenes=1, episodes_per_scene=2, difficulties=("easy",), max_steps=4),
            workers=dict(vector_context="sync"))


def config(**groups) -> dict:
    """BASE with ``groups`` (``model={...}``, ``ppo={...}``, ...) merged into its groups."""
    return {k: {**BASE.get(k, {}), **groups.get(k, {})} for k in {*BASE, *groups}}


def weights(m: PPOModule) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in m.policy.state_dict().items()}


def split(w: dict[str, torch.Tensor]) -> tuple[dict, dict]:
    """(everything but the critic head, the critic head)."""
    return ({k: v for k, v in w.items() if not k.startswith("critic.")},
            {k: v for k, v in w.items() if k.startswith("critic.")})


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def all_differ(a: dict, b: dict) -> bool:
    return all(not torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny networks: one torch thread beats two on a shared two-core machine (10x here)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    torch.manual_seed(0)
    m = PPOModule(**config())
    path = tmp_path_factory.mktemp("init") / "stage2.ckpt"
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path), weights(m)


class Record(L.Callback):
    """Per update (training step): the policy's weights, the two groups' lrs, the logged
    actor lr and the parameters Adam holds state for."""

    def __init__(self):
        self.weights, self.lrs, self.logged, self.adam = [], [], [], []

    def on_train_start(self, trainer, m):
        self.start = weights(m)

    def on_train_batch_end(self, trainer, m, *args):
        opt = m.optimizers().optimizer
        self.weights.append(weights(m))
        self.lrs.append([g["lr"] for g in opt.param_groups])
        self.logged.append(float(trainer.callback_metrics["train/actor_lr"]))
        self.adam.append({id(q) for q in opt.state})


def fit(m: PPOModule, max_steps: int, ckpt_path: str | None = None) -> Record:
    record = Record()
    trainer = L.Trainer(max_steps=max_steps, accelerator="cpu", logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[record])
    trainer.fit(m, ckpt_path=ckpt_path)
    record.trainer = trainer
    return record


def test_init_checkpoint_loads_the_policy_and_checks_the_file(ckpt, tmp_path):
    path, want = ckpt
    torch.manual_seed(1)
    assert not same(weights(PPOModule(**config())), want)  # another seed: other weights
    torch.manual_seed(1)
    m = PPOModule(**config(), init_checkpoint=path)
    assert same(weights(m), want) and m.hparams["init_checkpoint"] == path
    # an imitation checkpoint: agent.* weights, the AgentConfig as hyper_parameters["model"]
    sd = torch.load(path, weights_only=True)
    imitation = tmp_path / "imitation.ckpt"
    torch.save({"state_dict": sd["state_dict"],
                "hyper_parameters": {"model": sd["hyper_parameters"]["model"], "lr": 1e-4}},
               imitation)
    assert same(weights(PPOModule(**config(), init_checkpoint=str(imitation))), want)
    # another architecture: named with both values
    with pytest.raises(ValueError, match=rf"{path}: its model\.hidden is 32, this agent's 16"):
        PPOModule(**config(model=dict(hidden=16)), init_checkpoint=path)
    with pytest.raises(ValueError, match=r"model\.head_hidden is 16, this agent's 0"):
        PPOModule(**config(model=dict(head_hidden=0)), init_checkpoint=path)
    # unreadable files: the path and what was expected, not torch's weights_only advice
    data = open(path, "rb").read()
    for name, content in (("garbage", b"not a checkpoint"), ("empty", b""),
                          ("truncated", data[: len(data) // 2])):
        bad = tmp_path / f"{name}.ckpt"
        bad.write_bytes(content)
        with pytest.raises(ValueError, match="stage-2 \\(PPO\\) or imitation") as e:
            PPOModule(**config(), init_checkpoint=str(bad))
        assert str(bad) in str(e.value) and "weights_only" not in str(e.value), name
    with pytest.raises(ValueError, match=f"{tmp_path}/missing.ckpt: No such file"):
        PPOModule(**config(), init_checkpoint=str(tmp_path / "missing.ckpt"))
    # strict: a missing policy key (no hyper_parameters to compare) is an error naming the file
    partial = tmp_path / "partial.ckpt"
    torch.save({"state_dict": {k: v for k, v in sd["state_dict"].items()
                               if not k.startswith("agent.policy.critic.")}}, partial)
    with pytest.raises(ValueError, match=rf"(?s){partial}: .*Missing key.*critic"):
        PPOModule(**config(), init_checkpoint=str(partial))
    with pytest.raises(ValueError, match="critic_warmup_updates must be >= 0"):
        PPOConfig(critic_warmup_updates=-1)
    with pytest.raises(ValueError, match="actor_warmup_updates must be >= 0"):
        PPOConfig(actor_warmup_updates=-1)


def test_reinit_critic_redraws_only_the_critic(ckpt):
    path, want = ckpt
    m = PPOModule(**config(ppo=dict(reinit_critic=True)), init_checkpoint=path)
    (rest, critic), (want_rest, want_critic) = split(weights(m)), split(want)
    assert same(rest, want_rest) and critic.keys() == want_critic.keys()
    assert all_differ(critic, want_critic)


def test_critic_warmup_moves_only_the_critic(ckpt):
    path, _ = ckpt
    torch.manual_seed(0)
    m = PPOModule(**config(ppo=dict(critic_warmup_updates=2)), init_checkpoint=path)
    critic_ids = {id(q) for q in m.policy.critic.parameters()}
    r = fit(m, max_steps=3 * 2)  # 3 updates of 2 optimiser steps
    assert m.updates == 3
    (rest0, critic0), (rest1, critic1), (rest2, critic2), (rest3, critic3) = map(
        split, [r.start, *r.weights])
    # two critic-only updates: everything else bitwise unchanged, Adam holds no state for it
    assert same(rest1, rest0) and same(rest2, rest0)
    assert all_differ(critic1, critic0) and all_differ(critic2, critic1)
    assert r.adam[0] == r.adam[1] == critic_ids
    # the third trains everything at the full lr (no actor warm-up)
    assert all_differ({k: v for k, v in rest3.items() if k.startswith(("actor.", "obs_fc.",
                                                                       "lstm."))}, rest2)
    assert r.adam[2] > critic_ids
    assert r.logged == pytest.approx([0, 0, LR]) and r.lrs == [[0, LR], [0, LR], [LR, LR]]


def test_actor_lr_ramps_after_the_critic_warmup_and_resumes(ckpt, tmp_path):
    """2 critic-only updates, then the actor side's lr rises as lr * k / 4 (k = 1..4) and
    stays at lr; the critic's is lr throughout. A resumed run (its hyperparameters, so also
    init_checkpoint, rebuild the module) goes on with the schedule and the saved weights."""
    path, want = ckpt
    ppo = dict(critic_warmup_updates=2, actor_warmup_updates=4, rollout_steps=2,
               num_minibatches=1)
    torch.manual_seed(0)
    m = PPOModule(**config(ppo=ppo), init_checkpoint=path)
    first = fit(m, max_steps=4)  # one optimiser step per update
    saved = tmp_path / "last.ckpt"
    first.trainer.save_checkpoint(saved)
    state = torch.load(saved, weights_only=True)
    assert state["memnav"]["updates"] == 4 and state["hyper_parameters"]["init_checkpoint"] == path
    resumed = PPOModule(**state["hyper_parameters"])
    assert same(weights(resumed), want)  # init_checkpoint's weights, until the resume loads
    second = fit(resumed, max_steps=7, ckpt_path=str(saved))
    assert same(second.start, first.weights[-1]) and not same(second.start, want)
    scale = [0, 0, 0.25, 0.5, 0.75, 1, 1]
    assert first.logged + second.logged == pytest.approx([LR * s for s in scale])
    assert first.lrs + second.lrs == [[LR * s, LR] for s in scale]
    assert resumed.updates == 7
    assert [PPOConfig(**ppo).actor_lr_scale(u) for u in range(8)] == [*scale, 1]
    assert [PPOConfig(critic_warmup_updates=1).actor_lr_scale(u) for u in range(3)] == [0, 1, 1]
    assert PPOConfig(actor_warmup_updates=2).actor_lr_scale(0) == 0.5


def test_env_seed_keeps_fine_tuning_off_the_imitation_episodes(tmp_path):
    """With the imitation's seed, PPO's envs start on the very episodes round 0 recorded
    (their first panoramas are the stored ones); with ``env_seed`` 500000, as the
    fine-tuning configs have it, on none of them."""
    import numpy as np

    from memnav.lit.imitation import ImitationModule

    task = dict(train_scenes=1, episodes_per_scene=4, difficulties=["easy"], max_steps=30)
    il = ImitationModule(model=BASE["model"], task=task, workers=dict(vector_context="sync"),
                         imitation=dict(episodes=4, dagger_rounds=0, collect_workers=2,
                                        data_root=str(tmp_path)))
    il.collect(0)
    ds = il.dataset
    stored = [np.asarray(ds.frames[r.start]) for r in ds.episodes()]

    def first_frames(env_seed: int) -> list:
        m = PPOModule(**config(task=task, ppo=dict(env_seed=env_seed)))
        m._start_envs()
        try:
            return [o.numpy() for g in m._collector.groups for o in g.obs["rgb"]]
        finally:
            m.teardown("fit")

    def recorded(frame) -> bool:
        return any(np.array_equal(frame, s) for s in stored)

    assert all(recorded(f) for f in first_frames(0))
    assert not any(recorded(f) for f in first_frames(500_000))
