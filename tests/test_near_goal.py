"""The near-goal detector's data, network and stage: labels are the env's geodesic distances,
bands hold, the data resume, the network ignores which way the agent faces, the stage
learns and writes a checkpoint the STOP rule reads."""

import json
import math
import os

import numpy as np
import pytest
import torch

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.render import CameraConfig
from memnav.lit.near_goal import NearGoalConfig, NearGoalModule, goal_rows, make_batch
from memnav.lit.near_goal_data import NearGoalData, PoseBands, draw_cells, render_houses, roc_auc
from memnav.models.near_goal import (NearGoalNet, check_detector, load_near_goal_net,
                                     save_near_goal_net)

CAM = CameraConfig(views=4, height=16, width=16)


def test_roc_auc_on_hand_counted_cases():
    assert roc_auc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == 1.0
    assert roc_auc(np.array([0.9, 0.8, 0.2, 0.1]), np.array([0, 0, 1, 1])) == 0.0
    # pairs (pos, neg): (0.5 vs 0.2) win, (0.5 vs 0.7) lose, (0.9 vs both) win: 3 of 4
    assert roc_auc(np.array([0.5, 0.9, 0.2, 0.7]), np.array([1, 1, 0, 0])) == 0.75
    assert roc_auc(np.array([0.5, 0.5]), np.array([1, 0])) == 0.5  # a tie counts half
    assert math.isnan(roc_auc(np.array([0.5, 0.6]), np.array([1, 1])))


def test_cells_are_drawn_in_their_bands():
    """A 1-D field 0..9.9 m (0.1 m cells) with an unreachable end: positives under the
    radius, hard negatives in [radius, hard_max), far ones beyond, never off the island."""
    field = np.concatenate([np.arange(100) * 0.1, [np.inf] * 10])[None]
    bands = PoseBands(positives=5, hard=4, far=3, hard_max=3.0, radius=1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = field.ravel()[draw_cells(field, bands, rng)]
        assert (d[:5] < 1.0).all() and ((d[5:9] >= 1.0) & (d[5:9] < 3.0)).all()
        assert ((d[9:] >= 3.0) & np.isfinite(d[9:])).all()
    small = field.copy()
    small[0, 25:] = np.inf  # no cell beyond 2.4 m: the far draws go to the hard band
    d = small.ravel()[draw_cells(small, bands, rng)]
    assert len(d) == 12 and ((d[5:] >= 1.0) & (d[5:] < 3.0)).all()
    with pytest.raises(ValueError, match="no navigable cell"):
        draw_cells(np.where(field < 1.0, field, np.inf), bands, rng)
    with pytest.raises(ValueError, match="radius < hard_max"):
        PoseBands(radius=3.0, hard_max=2.0)


def test_rendered_poses_are_labelled_with_the_envs_geodesic_distance():
    """Every pose's label is the distance the env measures there, the positives lie within
    the radius, the goal's panorama is the one the env shows for that episode, the poses
    are rendered as the env renders them, and a seed repeats the draws exactly."""
    bands = PoseBands(positives=3, hard=2, far=1)
    a = render_houses(["house_000007"], CAM, 2, bands, seed=5)
    assert a["rgb"].shape == (12, 4, 16, 16, 3) and a["goal"].shape == (2, 4, 16, 16, 3)
    assert a["goal_index"].tolist() == [0] * 6 + [1] * 6
    d = a["distance"].reshape(2, 6)
    assert (d[:, :3] < 1.0).all() and (d[:, 3:5] >= 1.0).all() and (d[:, 3:5] < 3.0).all()
    env = ImageNavEnv(ImageNavConfig(scenes=("house_000007",), camera=CAM))
    try:
        for g in range(2):
            from memnav.envs.episodes import Episode

            gx, gy, gyaw = (float(v) for v in a["goal_pose"][g])
            obs, _ = env.reset(options={"episode": Episode("e", "house_000007", (gx, gy, gyaw),
                                                           (gx, gy, gyaw), 0.0, "easy")})
            assert np.array_equal(obs["goal"], a["goal"][g])
            for k in range(6 * g, 6 * g + 6):
                x, y, yaw = (float(v) for v in a["pose"][k])
                assert env.distance_at(x, y) == pytest.approx(float(a["distance"][k]), abs=1e-5)
                assert env.scene.grid.is_navigable(x, y)
                assert np.array_equal(env.panorama_at(x, y, yaw), a["rgb"][k])
    finally:
        env.close()
    b = render_houses(["house_000007"], CAM, 2, bands, seed=5)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    c = render_houses(["house_000007"], CAM, 2, bands, seed=6)
    assert not np.array_equal(a["pose"], c["pose"])


def test_the_dataset_resumes_from_the_chunks_on_disk(tmp_path):
    """A chunk lost (a killed run) is rendered again, to the same bytes, and the others are
    not touched; a corrupted chunk is named; goal indices are global once loaded."""
    data = NearGoalData(("house_000003", "house_000004"), CAM, 1, PoseBands(2, 1, 1), seed=1,
                        root=str(tmp_path), houses_per_chunk=1)
    data.build(workers=1)
    first = data.load()
    assert first["goal_index"].tolist() == [0] * 4 + [1] * 4
    assert json.loads((data.path / "meta.json").read_text())["scenes"] == list(data.scenes)
    kept = data.chunk_file(0).stat().st_mtime_ns
    lost = data.chunk_file(1).read_bytes()
    os.remove(data.chunk_file(1))
    data.build(workers=1)
    assert data.chunk_file(0).stat().st_mtime_ns == kept
    assert data.chunk_file(1).read_bytes() == lost
    data.chunk_file(1).write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="chunk_00001.npz"):
        data.load()
    other = NearGoalData(data.scenes, CAM, 1, PoseBands(2, 1, 1), seed=2, root=str(tmp_path),
                         houses_per_chunk=1)
    assert other.path != data.path  # another seed, another directory


def test_the_network_does_not_care_which_way_the_agent_faces(tmp_path):
    """Rolling the current views by quarter turns leaves the logit unchanged (a soft maximum
    over the rolls); rolling the goal's does not in general; a saved net loads back equal,
    and a file that is not one is named."""
    torch.manual_seed(0)
    net = NearGoalNet("small", "batch", views=4).eval()
    rgb = torch.randint(0, 256, (3, 4, 16, 16, 3), dtype=torch.uint8)
    goal = torch.randint(0, 256, (3, 4, 16, 16, 3), dtype=torch.uint8)
    with torch.no_grad():
        base = net(rgb, goal)
        for k in (1, 2, 3):
            assert torch.allclose(net(rgb.roll(k, 1), goal), base, atol=1e-5)
        assert not torch.allclose(net(rgb, goal.roll(1, 1)), base, atol=1e-5)
    save_near_goal_net(net, tmp_path / "n.pt")
    back = load_near_goal_net(tmp_path / "n.pt")
    with torch.no_grad():
        assert torch.allclose(back(rgb, goal), base)
    torch.save({"nothing": 1}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="bad.pt"):
        load_near_goal_net(tmp_path / "bad.pt")


def test_batches_hold_whole_goals_with_their_labels():
    data = {"rgb": np.arange(6, dtype=np.uint8)[:, None, None, None, None]
            * np.ones((6, 4, 2, 2, 3), np.uint8),
            "goal": np.zeros((3, 4, 2, 2, 3), np.uint8),
            "goal_index": np.array([2, 0, 1, 0, 2, 1]),
            "distance": np.array([0.5, 1.5, 0.2, 0.99, 3.0, 1.0], np.float32)}
    rows_of = goal_rows(data["goal_index"])
    assert [r.tolist() for r in rows_of] == [[1, 3], [2, 5], [0, 4]]
    rgb, goal, where, label, dist = make_batch(data, rows_of, np.array([2, 0]), None, 1.0)
    assert rgb[:, 0, 0, 0, 0].tolist() == [0, 4, 1, 3] and where.tolist() == [0, 0, 1, 1]
    assert label.tolist() == [1.0, 0.0, 0.0, 1.0] and len(goal) == 2
    assert dist.tolist() == pytest.approx([0.5, 3.0, 1.5, 0.99])


def test_the_stage_learns_its_training_poses_and_writes_a_loadable_detector(tmp_path):
    """A short fit on two houses' poses drives the training loss down (well under the 0.69 of
    a coin), scores val AUC, and keeps a checkpoint ``load_near_goal_net`` reads; the config
    names a bad value."""
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint
    from lightning.pytorch.loggers import CSVLogger

    torch.manual_seed(0)
    cfg = dict(train_scenes="procedural:3-4", goals_per_scene=4, positives=2, hard=2, far=0,
               val_scenes=1, val_goals_per_scene=2, size=16, data_root=str(tmp_path / "data"),
               goals_per_batch=4, steps_per_epoch=40, render_workers=1, lr=1e-3)
    m = NearGoalModule(near_goal=cfg)
    ckpt = ModelCheckpoint(dirpath=tmp_path / "ck", monitor="val_auc", mode="max")
    trainer = L.Trainer(accelerator="cpu", max_epochs=3, logger=CSVLogger(tmp_path),
                        callbacks=[ckpt], enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(m)
    import csv

    rows = list(csv.DictReader(open(next(tmp_path.glob("lightning_logs/*/metrics.csv")))))
    losses = [float(r["train_loss_epoch"]) for r in rows if r.get("train_loss_epoch")]
    assert len(losses) == 3 and losses[-1] < 0.5 * losses[0] and losses[-1] < 0.35
    aucs = [float(r["val_auc"]) for r in rows if r.get("val_auc")]
    assert len(aucs) == 3 and all(0.0 <= a <= 1.0 for a in aucs)
    net = load_near_goal_net(ckpt.best_model_path)
    assert isinstance(net, NearGoalNet) and not any(p.requires_grad for p in net.parameters())
    check_detector(net, 4, 16, 1.0, "here")  # what it was trained for
    with pytest.raises(ValueError, match=r"evaluation.stop_detector: .* size 16 \(here 64\)"):
        check_detector(net, 4, 64, 1.0, "evaluation.stop_detector")
    with pytest.raises(ValueError, match="near_goal.goals_per_batch"):
        NearGoalConfig(goals_per_batch=0)
    with pytest.raises(ValueError, match="train_scenes: holds val/test-split houses"):
        NearGoalConfig(train_scenes="split:val:2")
