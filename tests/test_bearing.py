"""The goal-bearing stage (not in the paper): the quarter-turn roll its training relies on,
its scores on hand-made predictions, and a short fit on the corridor house whose expert
collection the imitation stage then reuses and whose checkpoint a policy reads."""

import math
import sys
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from memnav.envs.imagenav import ImageNavEnv
from memnav.envs.motion import Pose
from memnav.lit.bearing_data import BearingScore, rolled
from memnav.lit.imitation import goal_vectors

sys.path.insert(0, str(Path(__file__).parent))
from test_imitation import CORRIDOR, _LossLog, corridor_config, corridor_task  # noqa: E402


def test_a_roll_of_the_views_is_a_quarter_turn():
    """Rolling a panorama's views by one is the panorama a quarter turn to the right
    (heading - 90 degrees), and ``rolled`` turns the labels the same way: what lets every
    frame be trained at four headings."""
    env = ImageNavEnv(corridor_config())
    env.reset(seed=0)
    pose = env.pose
    turned = Pose(pose.x, pose.y, pose.yaw - math.pi / 2)
    a, b = env._panorama(pose), env._panorama(turned)
    env.close()
    diff = np.abs(np.roll(a, -1, 0).astype(int) - b.astype(int))
    assert diff.mean() < 1.0 and not np.array_equal(a, b)
    goals = np.array([[pose.x + 1.0, pose.y + 0.5, 0.3], [pose.x - 2.0, pose.y, 0.0]])
    here = np.repeat([[pose.x, pose.y, pose.yaw]], 2, 0)
    there = np.repeat([[turned.x, turned.y, turned.yaw]], 2, 0)
    np.testing.assert_allclose(rolled(goal_vectors(here, goals), np.ones(2)),
                               goal_vectors(there, goals), atol=1e-6)


def test_bearing_score_on_hand_made_predictions():
    """Exact predictions score 0 degrees and every side right; the mirror image (sin
    negated) gets every side wrong; goals within 0.5 m are not scored for bearing."""
    a = np.radians([30.0, -60.0, 120.0, 170.0])
    target = torch.tensor(np.stack([np.cos(a), np.sin(a), [1.0, 0.5, 1.2, 0.1]], -1),
                          dtype=torch.float32)  # the last goal is 0.3 m away
    step = np.array([0, 0, 0, 5])
    exact, mirror = BearingScore(), BearingScore()
    exact.add(target, target, step)
    mirror.add(target * torch.tensor([1.0, -1.0, 1.0]), target, step)
    s, m = exact.summary(), mirror.summary()
    assert s["scored"] == 3 and s["bearing_median_deg"] == pytest.approx(0.0, abs=1e-3)
    assert s["start_left_right_correct"] == 1.0 and m["start_left_right_correct"] == 0.0
    assert m["bearing_median_deg"] == pytest.approx(120.0, abs=1e-3)  # |2 * -60|
    assert s["ahead_constant_median_deg"] == pytest.approx(60.0, abs=1e-3)
    assert s["distance_mae_m"] == pytest.approx(0.0, abs=1e-6)


def test_the_bearing_stage_trains_and_feeds_the_imitation_stage(tmp_path):
    """A short fit on the corridor house: the training loss falls; the checkpoint is a
    goal-bearing one that ``load_bearing_net`` reads back to the same predictions; and an
    imitation module with the same task and collection options finds the whole expert
    collection on disk instead of collecting it again."""
    from memnav.lit.bearing import BearingModule
    from memnav.lit.imitation import ImitationModule
    from memnav.models.bearing import load_bearing_net
    from memnav.models.checkpoints import BEARING, kind_of

    torch.manual_seed(0)
    collect = dict(episodes=6, collect_workers=1, data_root=str(tmp_path / "data"))
    module = BearingModule(
        bearing=dict(backbone="small", size=16, lr=1e-3, batch_size=16, steps_per_epoch=40,
                     val_scenes=1, val_episodes_per_scene=3, val_frames=40,
                     val_source=[CORRIDOR], **collect),
        task=corridor_task(max_steps=60), workers=dict(vector_context="sync"))
    losses = _LossLog()
    trainer = L.Trainer(max_epochs=3, accelerator="cpu", logger=False,
                        default_root_dir=tmp_path, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[losses])
    trainer.fit(module)
    first, last = np.mean(losses.losses[:10]), np.mean(losses.losses[-10:])
    assert len(losses.losses) == 120 and last < 0.7 * first, (first, last)
    assert 0 <= float(trainer.callback_metrics["val_bearing_deg"]) <= 180
    ckpt = tmp_path / "bearing.ckpt"
    trainer.save_checkpoint(ckpt)
    assert kind_of(torch.load(ckpt, weights_only=False)) == BEARING
    net = load_bearing_net(ckpt)
    x, xg, _, _ = next(module.val_batches())
    module.eval()
    torch.testing.assert_close(net(x, xg), module(x, xg))

    il = ImitationModule(model=dict(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False),
                         imitation={**collect, "dagger_rounds": 0},
                         task=corridor_task(max_steps=60), workers=dict(vector_context="sync"))
    assert il.dataset.path == module.train_data[0].path
    stats = il.collect(0)
    assert stats["resumed"] == 6 and stats["frames"] == 0


def test_a_downsampling_network_sees_the_area_mean_and_reloads(tmp_path):
    """``input_size`` 16 on 32^2 views: the CNN reads each 2 x 2 block's mean, so the
    prediction equals that of the same weights on pre-averaged views; the saved file
    rebuilds the downsampling network (the policy hands it full-size views)."""
    from memnav.models.bearing import BearingNet, load_bearing_net, save_bearing_net
    torch.manual_seed(0)
    net = BearingNet("small", "batch", views=4, input_size=16).eval()
    full = BearingNet("small", "batch", views=4).eval()
    full.load_state_dict(net.state_dict())
    x, g = (torch.randint(0, 256, (3, 4, 32, 32, 3), dtype=torch.uint8) for _ in range(2))
    mean = [v.float().view(3, 4, 16, 2, 16, 2, 3).mean((3, 5)) / 255 for v in (x, g)]
    as_float = [m.movedim(-1, -3) for m in mean]  # (B, V, 3, H, W) in [0, 1]
    with torch.no_grad():
        expected = full(*as_float)
        got = net(x, g)
        assert torch.allclose(got, expected, atol=1e-5)
        assert not torch.allclose(full(x, g), expected, atol=1e-3)  # full size differs
        save_bearing_net(net, tmp_path / "b.pt")
        again = load_bearing_net(tmp_path / "b.pt")
        assert again.input_size == 16
        assert torch.allclose(again(x, g), got, atol=1e-6)
    with pytest.raises(ValueError, match="input_size"):
        BearingNet("small", "batch", views=4, input_size=3)


def test_the_rolled_head_turns_its_prediction_with_the_views():
    """Rolling the current views by r quarter turns turns the rolled head's bearing by
    exactly r * 90 degrees (``rolled``'s convention) and leaves its distance; the flat
    head has to learn that from rolled examples."""
    from memnav.models.bearing import BearingNet
    torch.manual_seed(1)
    x, g = (torch.randint(0, 256, (5, 4, 16, 16, 3), dtype=torch.uint8) for _ in range(2))
    for kind in ("rolled", "flat"):
        net = BearingNet("small", "batch", views=4, head=kind).eval()
        with torch.no_grad():
            base = net(x, g).numpy()
            errors = []
            for r in (1, 2, 3):
                got = net(x.roll(-r, 1), g).numpy()
                want = rolled(base, np.full(len(base), r))
                norm = np.hypot(base[:, 0], base[:, 1])[:, None]
                errors.append(np.abs(got[:, :2] - want[:, :2] * norm).max())
                if kind == "rolled":
                    assert np.allclose(got[:, 2], base[:, 2], atol=1e-5)
        if kind == "rolled":
            assert max(errors) < 1e-5
        else:
            assert max(errors) > 1e-3
    with pytest.raises(ValueError, match="head"):
        BearingNet("small", "batch", views=4, head="round")
