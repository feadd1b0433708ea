"""The goal-perception stage (not in the paper): one network for the goal's bearing, its
distance and "within the success radius". A short fit on the corridor house drives both
heads' losses down and beats chance; its checkpoint serves a policy as both the bearing and
the near-goal input, over one shared network; the imitation stage reuses its collection."""

import sys
from pathlib import Path

import lightning as L
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from test_imitation import CORRIDOR, corridor_task  # noqa: E402


class _Losses(L.Callback):
    def __init__(self):
        self.bearing, self.near = [], []

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        m = trainer.callback_metrics
        self.bearing.append(float(m["train_bearing_loss_step"]))
        self.near.append(float(m["train_near_loss_step"]))


def test_the_perception_stage_learns_both_heads_and_serves_both_inputs(tmp_path):
    from memnav.lit.imitation import ImitationModule
    from memnav.lit.near_goal_data import roc_auc
    from memnav.lit.perception import PerceptionModule
    from memnav.models.agent import AgentConfig, MemoryAgent
    from memnav.models.bearing import load_bearing_net
    from memnav.models.checkpoints import PERCEPTION, kind_of
    from memnav.models.goal_perception import BearingView, NearView
    from memnav.models.near_goal import load_near_goal_net

    torch.manual_seed(0)
    collect = dict(episodes=6, collect_workers=1, data_root=str(tmp_path / "data"))
    module = PerceptionModule(
        perception=dict(backbone="small", size=16, lr=1e-3, batch_size=16, steps_per_epoch=40,
                        val_scenes=1, val_episodes_per_scene=3, val_frames=40,
                        val_source=[CORRIDOR], near_val_scenes=0, hidden=64, **collect),
        task=corridor_task(max_steps=60), workers=dict(vector_context="sync"))
    losses = _Losses()
    trainer = L.Trainer(max_epochs=3, accelerator="cpu", logger=False, default_root_dir=tmp_path,
                        enable_progress_bar=False, enable_model_summary=False,
                        callbacks=[losses])
    trainer.fit(module)
    for name, curve in (("bearing", losses.bearing), ("near", losses.near)):
        first, last = np.mean(curve[:10]), np.mean(curve[-10:])
        assert len(curve) == 120 and last < 0.7 * first, (name, first, last)
    # a quarter of each batch lies within the radius: both classes are seen
    assert len(module.near_frames()) > 0
    # beats chance on its training house: the near head ranks frames within 1 m first, and
    # the bearing is better than "ahead" (90 degrees when every roll is scored)
    ds, f = module.train_data
    idx = np.arange(len(f["pos"]))
    from memnav.lit.bearing_data import BearingScore, batch

    module.eval()
    score = BearingScore()
    with torch.no_grad():
        x, xg, t = batch(ds, f, idx, np.zeros(len(idx), int), np.zeros(len(idx), int))
        pred = module(x, xg)
    score.add(pred[:, :3], t, f["step"])
    s = score.summary()
    assert s["bearing_median_deg"] < 0.75 * s["ahead_constant_median_deg"], s
    near = (t[:, 2] * 3 < 1.0).numpy()
    assert roc_auc(pred[:, 3].numpy(), near) > 0.8

    ckpt = tmp_path / "perception.ckpt"
    trainer.save_checkpoint(ckpt)
    assert kind_of(torch.load(ckpt, weights_only=True)) == PERCEPTION
    bearing, near_net = load_bearing_net(ckpt), load_near_goal_net(ckpt)
    assert isinstance(bearing, BearingView) and isinstance(near_net, NearView)
    assert bearing.net is near_net.net  # one network behind both inputs
    torch.testing.assert_close(bearing(x[:8], xg[:8]), pred[:8, :3])
    torch.testing.assert_close(near_net(x[:8], xg[:8]), pred[:8, 3])
    assert near_net.trained == {"views": 4, "size": 16, "radius": 1.0}

    # a policy reads it as both inputs; its checkpoint extras rebuild the views
    agent = MemoryAgent(AgentConfig(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False, goal_reachability=False,
                                    view_similarity=False, bearing_checkpoint=str(ckpt),
                                    near_goal_checkpoint=str(ckpt)))
    encoded = []
    real = agent.bearing.net.encode
    agent.bearing.net.encode = lambda p: encoded.append(len(p)) or real(p)
    signals = agent.goal_score(x[:4], xg[:4])
    torch.testing.assert_close(signals[:, :3], pred[:4, :3])
    torch.testing.assert_close(signals[:, 3], torch.sigmoid(pred[:4, 3]))
    assert encoded == [4, 4]  # the goal and the observation once, for both inputs
    del agent.bearing.net.encode
    extras = agent.checkpoint_extras()
    assert extras["bearing_net"]["perception"] == extras["near_goal_net"]["perception"]

    il = ImitationModule(model=dict(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False, bearing_checkpoint=str(ckpt),
                                    near_goal_checkpoint=str(ckpt)),
                         imitation={**collect, "dagger_rounds": 0},
                         task=corridor_task(max_steps=60), workers=dict(vector_context="sync"))
    assert il.dataset.path == module.train_data[0].path
    assert il.collect(0)["resumed"] == 6
    # the clone's cached inputs are what acting reads, from one pass of the network
    rec = il.episodes()[0]
    frames = torch.from_numpy(np.asarray(il.dataset.frames[rec.start:rec.stop]))
    goal = torch.from_numpy(np.asarray(il.dataset.goal(rec)))[None]
    il.agent.eval()
    want = il.agent.goal_score(frames, goal.expand(len(frames), *goal.shape[1:]))
    encoded.clear()
    real = il.agent.bearing.net.encode
    il.agent.bearing.net.encode = lambda p: encoded.append(len(p)) or real(p)
    got = il._encoded(rec)
    assert encoded == [1, rec.length]  # the goal and the frames once, for both inputs
    torch.testing.assert_close(got["bearing"], want[:, :3])
    torch.testing.assert_close(got["near"], want[:, 3])


def test_poses_around_goals_join_the_batches_and_train_the_near_head(tmp_path):
    """With ``near_train_goals`` each batch also carries poses around goals of the training
    houses (both classes, any heading), and a step trains on them."""
    from memnav.lit.perception import PerceptionModule

    torch.manual_seed(0)
    module = PerceptionModule(
        perception=dict(backbone="small", size=16, batch_size=8, steps_per_epoch=6,
                        val_scenes=1, val_episodes_per_scene=2, val_frames=20,
                        val_source=[CORRIDOR], near_val_scenes=0, near_train_goals=3,
                        near_goals_per_batch=2, render_workers=1, hidden=32, episodes=3,
                        collect_workers=1, data_root=str(tmp_path / "data"),
                        near_data_root=str(tmp_path / "near")),
        task=corridor_task(max_steps=60), workers=dict(vector_context="sync"))
    trainer = L.Trainer(max_epochs=1, accelerator="cpu", logger=False, default_root_dir=tmp_path,
                        enable_progress_bar=False, enable_model_summary=False,
                        num_sanity_val_steps=0, limit_val_batches=0)
    trainer.fit(module)
    parts = next(module.train_batches())
    assert len(parts) == 7
    rgb, goal, where, label = parts[3:]
    from memnav.lit.near_goal_data import PoseBands

    assert len(rgb) == 2 * PoseBands().per_goal and len(goal) == 2
    assert set(where.tolist()) == {0, 1}
    assert 0 < float(label.mean()) < 1  # within the radius and beyond
    assert np.isfinite(float(trainer.callback_metrics["train_near_loss_epoch"]))


def test_the_cosine_schedule_anneals_to_five_percent_and_holds():
    from memnav.lit.perception import PerceptionModule

    module = PerceptionModule(perception=dict(backbone="small", size=16, lr=1e-3, cosine_steps=10,
                                              hidden=16, near_val_scenes=0))
    conf = module.configure_optimizers()
    opt, sched = conf["optimizer"], conf["lr_scheduler"]["scheduler"]
    lrs = []
    for _ in range(14):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] == 1e-3 and abs(lrs[5] - 1e-3 * (0.05 + 0.95 * 0.5)) < 1e-9
    assert all(abs(x - 5e-5) < 1e-12 for x in lrs[10:]) and lrs == sorted(lrs, reverse=True)
