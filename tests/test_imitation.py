"""The imitation stage: inflection weights, the beta schedule, the on-disk expert dataset
(bounded, crash-safe, resumable), DAgger collection labelled by the oracle, and a short fit
that learns to navigate a small house."""

import json
import subprocess
import sys
from pathlib import Path

import lightning as L
import numpy as np
import pytest

from memnav.envs.episodes import Episode
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv
from memnav.envs.motion import Pose
from memnav.envs.oracle import follower_for
from memnav.envs.render import CameraConfig
from memnav.lit.dagger import beta_schedule, collect_round, quotas
from memnav.lit.expert_data import ExpertDataset
from memnav.lit.imitation import goal_vectors, inflection_weights

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = str(ROOT / "assets/scenes/corridor_house.json")
PANO = (4, 16, 16, 3)


# The corridor tests' episodes share starts (10 goals a start), as when they were written:
# with a start of its own per episode, the best of the blind walkers tuned on 12 episodes of
# this one-corridor house solved all 12, leaving no bar to clear.
CORRIDOR_GOALS_PER_START = 10


def corridor_task(**kw) -> dict:
    """The corridor house's episodes as an imitation module's ``task`` options (the same
    stream as ``corridor_config``)."""
    return dict(scenes=[CORRIDOR], episodes_per_scene=50, difficulties=["easy"],
                goals_per_start=CORRIDOR_GOALS_PER_START, **kw)


def corridor_config(**kw) -> ImageNavConfig:
    base = dict(scenes=(CORRIDOR,), episodes_per_scene=50, difficulties=("easy",),
                max_steps=60, camera=CameraConfig(views=4, height=16, width=16),
                goals_per_start=CORRIDOR_GOALS_PER_START)
    return ImageNavConfig(**{**base, **kw})


def test_inflection_weights_on_a_hand_made_sequence():
    # F F L L F S | F R : changes at 2, 4, 5; episode starts at 0 and 6 (7 changes too)
    labels = np.array([1, 1, 2, 2, 1, 0, 1, 3])
    starts = np.array([1, 0, 0, 0, 0, 0, 1, 0], bool)
    w = inflection_weights(labels, starts, 3.2)
    np.testing.assert_allclose(w, [3.2, 1, 3.2, 1, 3.2, 3.2, 3.2, 3.2])
    # an episode start weighs even when the label repeats the previous episode's last one
    w = inflection_weights(np.array([1, 1, 1]), np.array([1, 0, 1], bool), 2.0)
    np.testing.assert_allclose(w, [2, 1, 2])
    # STOP (label 0) weighs stop_weight times its inflection weight: a STOP after a STOP
    # is no change, so 1 x 5 (the first step always weighs: an episode may start there)
    w = inflection_weights(np.array([1, 0, 0, 2]), np.zeros(4, bool), 3.0, stop_weight=5.0)
    np.testing.assert_allclose(w, [3, 15, 5, 3])


def test_beta_schedule_and_quotas():
    assert beta_schedule(0, 0.5) == 1.0
    assert [beta_schedule(r, 0.75) for r in (1, 2, 3)] == pytest.approx([0.75, 0.5625, 0.421875])
    with pytest.raises(ValueError, match="beta"):
        beta_schedule(1, 1.5)
    assert quotas(10, 4) == [3, 3, 2, 2] and sum(quotas(7, 3)) == 7


def _episode(ds: ExpertDataset, length: int, k: int, **kw):
    frames = np.full((length, *PANO), k % 255, np.uint8)
    meta = dict(scene_id="s", episode_id=f"e{k}", difficulty="easy", goal=[0, 0, 0], round=0,
                learner="", stream=0, seq=k, success=True, expert_share=1.0)
    meta.update(kw)
    return ds.append(frames, np.full(length, k % 4), np.full(length, k % 4),
                     np.zeros((length, 3), np.float32), frames[0], **meta)


def test_dataset_is_a_ring_of_whole_episodes(tmp_path):
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=20, max_episodes=100)
    for k, n in enumerate([6, 6, 6]):
        _episode(ds, n, k)
    assert [r.episode_id for r in ds.episodes()] == ["e0", "e1", "e2"] and ds.num_frames == 18
    rec = _episode(ds, 5, 3)  # does not fit at 18: written from 0, dropping e0 only
    assert rec.start == 0 and [r.episode_id for r in ds.episodes()] == ["e1", "e2", "e3"]
    _episode(ds, 4, 4)  # 5..9 overlaps e1 (6..12)
    assert [r.episode_id for r in ds.episodes()] == ["e2", "e3", "e4"]
    assert ds.num_frames <= 20 and (ds.frames[5:9] == 4).all() and (ds.frames[0:5] == 3).all()
    reopened = ExpertDataset(tmp_path / "d", PANO, max_frames=20, max_episodes=100)
    assert [r.episode_id for r in reopened.episodes()] == ["e2", "e3", "e4"]
    # goal slots bound the episodes too
    small = ExpertDataset(tmp_path / "g", PANO, max_frames=100, max_episodes=2)
    for k in range(3):
        _episode(small, 2, k)
    assert [r.episode_id for r in small.episodes()] == ["e1", "e2"]
    assert (small.goal(small.episodes()[0]) == 1).all()
    with pytest.raises(ValueError, match="does not fit"):
        _episode(ds, 21, 9)
    with pytest.raises(ValueError, match="other settings"):
        ExpertDataset(tmp_path / "d", PANO, max_frames=40)


def test_later_runs_dagger_rounds_never_overwrite_the_shared_expert_round(tmp_path):
    """Round 0 is every run's; a DAgger round is one run's. Runs that reuse a dataset
    append their rounds to one ring: once it is full they must evict each other's rounds,
    not the expert's episodes (on 2026-12-21, 29385bc, a sixth run's clone was found on 28k
    of the round's 30k frames)."""
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=40, max_episodes=8)
    for k in range(3):
        _episode(ds, 6, k)  # round 0: frames 0..18, goal slots 0..2
    for k in range(3, 20):  # DAgger rounds of many runs: 17 x 5 frames through a ring of 22
        _episode(ds, 5, k, round=1 + k % 2, learner=f"run{k // 2}", stream=0, seq=0)
    expert = ds.episodes({0: ""})
    assert [r.episode_id for r in expert] == ["e0", "e1", "e2"]
    assert all((ds.frames[r.start:r.stop] == k).all() and (ds.goal(r) == k).all()
               for k, r in enumerate(expert))
    newest = [r.episode_id for r in ds.episodes() if r.round]
    assert newest == [f"e{k}" for k in range(16, 20)]  # 4 x 5 fit beside round 0's 18
    assert ds.num_frames <= 40 and len(ds) <= 8
    assert len({r.goal_slot for r in ds.episodes()}) == len(ds)
    assert ds.lost(0, "") == 0
    reopened = ExpertDataset(tmp_path / "d", PANO, max_frames=40, max_episodes=8)
    assert [r.episode_id for r in reopened.episodes()] == [r.episode_id for r in ds.episodes()]
    # where round 0 alone overflows the ring, it is a plain ring again, and says what it lost
    for k in range(20, 27):
        _episode(reopened, 6, k, seq=k)
    assert reopened.lost(0, "") > 0 and reopened.num_frames <= 40
    with pytest.warns(UserWarning, match=r"d: \d+ of round 0's committed episodes were dropped"):
        collect_round(reopened, corridor_config(), 1, 0, 1.0, num_workers=1,
                      asynchronous=False)


def test_dataset_ignores_a_torn_line_and_uncommitted_frames(tmp_path):
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=50)
    for k in range(2):
        _episode(ds, 5, k)
    ds.frames[10:15] = 77  # an episode in flight: frames written, never committed
    with open(tmp_path / "d" / "index.jsonl", "a") as fh:
        fh.write('{"n": 2, "start": 10, "len')  # killed mid-append
    again = ExpertDataset(tmp_path / "d", PANO, max_frames=50)
    assert [r.episode_id for r in again.episodes()] == ["e0", "e1"]
    rec = _episode(again, 3, 5)  # the free space is reused
    assert rec.start == 10 and (again.frames[10:13] == 5).all()


def test_collected_labels_are_the_oracles_at_the_stored_states(tmp_path):
    """Round 0 (expert) and a DAgger round with an untrained learner: every stored label is
    the oracle's action at the stored pose (re-queried), every stored frame re-renders from
    it, and the expert's episodes all succeed."""
    from memnav.models.agent import AgentConfig, MemoryAgent

    cfg = corridor_config()
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=5000)
    s0 = collect_round(ds, cfg, 6, num_workers=2, asynchronous=False, log=None)
    assert s0["episodes"] == 6 and s0["success"] == 1.0 and s0["expert_share"] == 1.0
    agent = MemoryAgent(AgentConfig(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False))
    s1 = collect_round(ds, cfg, 4, round_=1, beta=0.5, agent=agent, learner="x",
                       num_workers=2, asynchronous=False, log=None)
    assert s1["episodes"] == 4 and 0.2 < s1["expert_share"] < 0.8
    assert _oracle_labels_everywhere(ds, cfg) == ds.num_frames > 50
    assert ds.committed(1, "x") == {0: 2, 1: 2} and ds.committed(1, "other") == {}


def test_hard_and_extra_episodes_are_labelled_by_the_oracle_at_every_stored_state(tmp_path):
    """Long episodes (hard and extra, a step limit they fit in) in PNG storage, the expert's
    and a DAgger round's: the same checks as above, frame by frame."""
    from memnav.models.agent import AgentConfig, MemoryAgent

    cfg = ImageNavConfig(scenes=("house_3",), episodes_per_scene=4,
                         difficulties=("hard", "extra"), max_steps=250,
                         camera=CameraConfig(views=4, height=16, width=16))
    ds = ExpertDataset(tmp_path / "d", PANO, max_frames=20000, codec="png")
    s0 = collect_round(ds, cfg, 4, num_workers=2, asynchronous=False, seed=3, log=None)
    assert s0["episodes"] == 4 and s0["success"] == 1.0
    agent = MemoryAgent(AgentConfig(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False))
    collect_round(ds, cfg, 2, round_=1, beta=0.5, agent=agent, learner="x", num_workers=2,
                  asynchronous=False, seed=3, log=None)
    assert {r.difficulty for r in ds.episodes()} == {"hard", "extra"}
    assert min(r.length for r in ds.episodes() if r.round == 0) > 20  # 5 m or more
    assert _oracle_labels_everywhere(ds, cfg) == ds.num_frames


def _oracle_labels_everywhere(ds: ExpertDataset, cfg: ImageNavConfig) -> int:
    """Checks every stored frame (its label is the oracle's action at the stored pose, its
    pixels re-render from that pose, and round 0 took the labels); returns how many."""
    env = ImageNavEnv(cfg)
    checked = 0
    for rec in ds.episodes():
        poses = ds.poses[rec.start:rec.stop]
        ep = Episode(rec.episode_id, rec.scene_id, tuple(map(float, poses[0])),
                     tuple(rec.goal), 0.0, rec.difficulty)
        env.reset(options={"episode": ep})
        follower = follower_for(env)
        np.testing.assert_array_equal(env._goal_obs, ds.goal(rec))
        for t in range(rec.length):
            pose = Pose(*map(float, poses[t]))
            assert ds.labels[rec.start + t] == follower.act(pose), (rec.episode_id, t)
            np.testing.assert_array_equal(env._panorama(pose), ds.frames[rec.start + t])
            checked += 1
        if rec.round == 0:  # the expert's actions were taken
            np.testing.assert_array_equal(ds.labels[rec.start:rec.stop],
                                          ds.taken[rec.start:rec.stop])
    env.close()
    return checked


def _by_stream(ds):
    """Each committed episode by (worker stream, position): ids, labels, actions, poses,
    frames and goal."""
    return {(r.stream, r.seq): (r.episode_id, r.round, ds.labels[r.start:r.stop].tolist(),
                                ds.taken[r.start:r.stop].tolist(),
                                ds.poses[r.start:r.stop].tobytes(),
                                ds.frames[r.start:r.stop].tobytes(), ds.goal(r).tobytes())
            for r in ds.episodes()}


def test_expert_workers_served_as_they_answer_collect_the_lockstep_episodes(tmp_path):
    """Round 0 steps each worker on its own (in-process envs, and worker processes waited on
    as they answer): per worker stream the same episodes as every worker in lockstep, and a
    worker with its quota (3 and 2 of 5) stops."""
    runs = {}
    for name, kw in {"lockstep": dict(lockstep=True, asynchronous=False),
                     "in_process": dict(asynchronous=False),
                     "processes": dict(asynchronous=True)}.items():
        ds = ExpertDataset(tmp_path / name, PANO, max_frames=5000)
        stats = collect_round(ds, corridor_config(), 5, num_workers=2, seed=3, log=None, **kw)
        assert stats["episodes"] == 5 and stats["success"] == 1.0
        assert ds.committed(0, "") == {0: 3, 1: 2}
        runs[name] = _by_stream(ds)
    assert len(runs["lockstep"]) == 5
    assert runs["in_process"] == runs["lockstep"]
    assert runs["processes"] == runs["lockstep"]


def test_a_resumed_collection_on_a_second_rank_goes_on_where_it_stopped(tmp_path):
    """Under DDP rank 1's workers have global indices 2 and 3: a resumed round skips what
    they committed (the same data as one uninterrupted collection), not rank 0's counts."""
    kw = dict(num_workers=2, asynchronous=False, seed=3, rank=1, world_size=2, log=None)
    resumed = ExpertDataset(tmp_path / "resumed", PANO, max_frames=5000)
    collect_round(resumed, corridor_config(), 2, **kw)
    assert collect_round(resumed, corridor_config(), 4, **kw)["resumed"] == 2
    fresh = ExpertDataset(tmp_path / "fresh", PANO, max_frames=5000)
    collect_round(fresh, corridor_config(), 4, **kw)
    a, b = _by_stream(resumed), _by_stream(fresh)
    assert len(a) == 4 and a == b


KILL_AFTER = """
import os, signal, sys
from memnav.lit import expert_data, png_frames
from memnav.lit.dagger import collect_round
sys.path.insert(0, {tests!r})
from test_imitation import corridor_config, PANO
real = expert_data.ExpertDataset.append
calls = []
def append(self, frames, *a, **kw):
    calls.append(1)
    if len(calls) == 3:  # mid-write: the frames land, the index line never does
        if self.codec == "png":  # where append would put them: its rows and a free goal slot
            blobs = png_frames.encode(frames)
            png_frames.write_episode(self.frames, self.goals, self._cursor, self._goal_slot(),
                                     blobs, blobs[0])
        else:
            self.frames[self._cursor:self._cursor + len(frames)] = frames
        self.frames.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    return real(self, frames, *a, **kw)
expert_data.ExpertDataset.append = append
ds = expert_data.ExpertDataset({path!r}, PANO, max_frames=5000, codec={codec!r})
collect_round(ds, corridor_config(), 6, num_workers=2, asynchronous=False, seed=3, log=None)
"""


@pytest.mark.parametrize("codec", ["raw", "png"])
def test_a_killed_collection_resumes_to_the_same_data(tmp_path, codec):
    """Killed mid-write, a collection resumes to a fresh raw collection's episodes, pixel
    for pixel (PNG storage is lossless)."""
    code = KILL_AFTER.format(tests=str(Path(__file__).parent), path=str(tmp_path / "killed"),
                             codec=codec)
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == -9, proc.stderr[-2000:]
    killed = ExpertDataset(tmp_path / "killed", PANO, max_frames=5000, codec=codec)
    assert len(killed) == 2  # the third was in flight
    stats = collect_round(killed, corridor_config(), 6, num_workers=2, asynchronous=False,
                          seed=3, log=None)
    assert stats["resumed"] == 2 and stats["episodes"] == 4
    fresh = ExpertDataset(tmp_path / "fresh", PANO, max_frames=5000)
    collect_round(fresh, corridor_config(), 6, num_workers=2, asynchronous=False, seed=3,
                  log=None)

    a, b = _by_stream(killed), _by_stream(fresh)
    assert a.keys() == b.keys() and len(a) == 6
    assert all(a[k] == b[k] for k in a)


def _fit_corridor(tmp_path, shift: int, episodes: int = 12, **il):
    """A short imitation fit on the corridor house (the expert's episodes of one worker
    stream), labels shifted by ``shift`` steps within each episode; then greedy success on
    those same episodes (the env's stream with the collection's seed replays them) and the
    blind walkers' best there."""
    import torch

    from memnav.eval.agents import PolicyAgent
    from memnav.eval.blind import blind_references
    from memnav.eval.harness import run_episodes
    from memnav.lit import imitation

    torch.manual_seed(0)
    module = imitation.ImitationModule(
        model=dict(backbone="small", size=16, hidden=64, head_hidden=64, augment=False),
        imitation={**dict(episodes=episodes, dagger_rounds=0, epochs_per_round=100,
                          batch_size=6, lr=4e-3, collect_workers=1, data_root=str(tmp_path)),
                   **il},
        task=corridor_task(max_steps=60),
        workers=dict(vector_context="sync"))
    if shift:
        real = module._batch

        def shifted(episodes):
            b = real(episodes)
            labels, valid = b["labels"], b["valid"]
            moved = torch.roll(labels, -shift, 0)  # the action of `shift` steps later
            last = valid & ~torch.roll(valid, -shift, 0)  # an episode's last steps keep theirs
            b["labels"] = torch.where(last, labels, moved)
            return b

        module._batch = shifted
    log = _LossLog()
    trainer = L.Trainer(max_epochs=1000, accelerator="cpu", logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, gradient_clip_val=1.0, callbacks=[log])
    trainer.fit(module)
    cfg = corridor_config(max_steps=60)
    env = ImageNavEnv(cfg)
    res = run_episodes(PolicyAgent(module.agent, greedy=True), env, episodes, seed=0,
                       trajectories=False)
    env.close()
    stored = [r.episode_id for r in module.dataset.episodes()]
    assert [r["episode_id"] for r in res] == stored  # the very episodes it imitated
    blind = blind_references(cfg, episodes, seed=0)[0]["success"]
    return log.losses, float(np.mean([r["success"] for r in res])), blind


class _LossLog(L.Callback):
    def __init__(self):
        self.losses: list[float] = []

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        self.losses.append(float(outputs["loss"]))


@pytest.mark.timeout(600)  # two 100-epoch fits: 256 s beside one other job on a slowed 2-core VM
def test_a_short_imitation_fit_navigates_the_corridor_house(tmp_path):
    """The loss falls, and greedy success on the imitated episodes, acting on its own, is
    far above the best blind walker's; with labels one step late, it is not. (Success on
    other episodes needs far more data: docs/log/2026-12-16-imitation-first-clones.md.)"""
    losses, success, blind = _fit_corridor(tmp_path / "aligned", 0)
    assert np.mean(losses[-5:]) < 0.6 * np.mean(losses[:5]), losses
    assert success >= max(0.5, blind + 0.3), (success, blind)
    _, late, _ = _fit_corridor(tmp_path / "late", 1)
    assert late <= success - 0.3, (late, success)


def test_goal_vectors_on_hand_made_poses():
    """Bearing relative to the heading (left positive, as TURN_LEFT raises the yaw, and
    forward is (cos yaw, sin yaw)) and distance / 3 m; (0, 0, 0) on the goal."""
    poses = np.array([[0, 0, 0], [0, 0, np.pi / 2], [1, 1, np.pi], [2, 0, 0.3]])
    goals = np.array([[0, 2, 0], [0, 2, 1], [0, 2, 2], [2, 0, 1]])
    r = np.sqrt(0.5)
    want = [[0, 1, 2 / 3], [1, 0, 2 / 3], [r, -r, np.sqrt(2) / 3], [0, 0, 0]]
    np.testing.assert_allclose(goal_vectors(poses, goals), want, atol=1e-6)
    yaw = 0.7  # one forward step along the heading: the goal that lies there is dead ahead
    ahead = np.array([[0.25 * np.cos(yaw), 0.25 * np.sin(yaw), 0.0]])
    np.testing.assert_allclose(goal_vectors(np.array([[0, 0, yaw]]), ahead),
                               [[1, 0, 0.25 / 3]], atol=1e-6)


@pytest.mark.filterwarnings("ignore:You are trying to `self.log")  # no Trainer here
def test_aux_targets_follow_the_stored_poses_and_train(tmp_path):
    """With ``aux_coef``, each batch step's auxiliary target is where its episode's goal lies
    from the pose stored with that frame (whatever order the batch reads the disk in), a few
    optimiser steps on one batch lower the auxiliary loss, and the option needs the head."""
    import torch

    from memnav.lit.imitation import ImitationModule

    kw = dict(imitation=dict(episodes=6, dagger_rounds=0, collect_workers=1, aux_coef=1.0,
                             data_root=str(tmp_path)),
              task=corridor_task(max_steps=30), workers=dict(vector_context="sync"))
    model = dict(backbone="small", size=16, hidden=32, head_hidden=32, augment=False)
    with pytest.raises(ValueError, match="aux_coef > 0 and model.aux_head"):
        ImitationModule(model=model, **kw)
    torch.manual_seed(0)
    module = ImitationModule(model={**model, "aux_head": True}, **kw)
    module.collect(0)
    module._cache = module._build_cache()
    eps = module._cache["episodes"]
    order = list(range(len(eps)))[::-1]
    batch = module._batch(order)
    ds = module.dataset
    for b, k in enumerate(order):
        r = eps[k]
        want = goal_vectors(ds.poses[r.start:r.stop], np.repeat([r.goal], r.length, 0))
        np.testing.assert_allclose(batch["aux_target"][:r.length, b].numpy(), want)
        assert not batch["aux_target"][r.length:, b].any()
    assert float(batch["aux_target"][..., 2].max()) > 0.5  # easy: 1.5-3 m at the start
    opt = torch.optim.Adam([p for p in module.policy.parameters() if p.requires_grad], 1e-2)

    @torch.no_grad()
    def aux_loss():
        _, joint = module.forward_batch(batch, joint=True)
        v = batch["valid"]
        return (module.policy.aux(joint[v]) - batch["aux_target"][v]).pow(2).mean()

    first = float(aux_loss())
    for _ in range(30):
        opt.zero_grad()
        module.training_step(batch, 0).backward()
        opt.step()
    assert float(aux_loss()) < 0.5 * first


@pytest.fixture(scope="module")
def stage1(tmp_path_factory) -> str:
    import torch

    from memnav.lit.reachability import ReachabilityModule

    torch.manual_seed(0)
    m = ReachabilityModule(backbone="small", norm="batch", hidden=32, pair_features="symmetric")
    with torch.no_grad():  # R spread around the threshold: memory writes depend on the view
        m.net.f[4].weight.mul_(100.0)
        m.net.f[4].bias.mul_(100.0).add_(13.0)
    path = tmp_path_factory.mktemp("stage1") / "reach.ckpt"
    torch.save({"state_dict": m.state_dict(), "hyper_parameters": dict(m.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    return str(path)


def test_datasets_from_before_goals_per_start_keep_their_key(tmp_path):
    """Datasets collected before the option existed used 10 goals a start and named no
    ``goals_per_start``: a run at 10 reuses them, any other value gets its own dataset."""
    from memnav.lit.imitation import ImitationModule

    def settings(goals: int) -> dict:
        return ImitationModule(model=dict(backbone="small", size=16, hidden=32, head_hidden=32),
                               imitation=dict(data_root=str(tmp_path)),
                               task={**corridor_task(), "goals_per_start": goals}
                               ).data_settings()

    old, new = settings(10), settings(1)
    assert "goals_per_start" not in old and new.pop("goals_per_start") == 1 and new == old


def test_training_reads_what_acting_read(stage1, bearing_ckpt, near_goal_ckpt, tmp_path):
    """The imitation loss's logits equal the acting agent's at every stored step, replaying
    each worker stream with the actions taken: LSTM state, previous actions, episodic and
    long-term memories (rebuilt from the stored frames), R(x_t, goal), the goal-bearing
    network's prediction, the near-goal probability, the view-goal similarities and the goal
    fused into the LSTM input."""
    import torch

    from memnav.lit.imitation import ImitationModule

    torch.manual_seed(0)
    module = ImitationModule(
        model=dict(backbone="small", size=16, hidden=32, head_hidden=32, memory="long_term",
                   reachability_checkpoint=stage1, encoder_checkpoint=stage1,
                   freeze_encoder=True, augment=False, goal_reachability=True,
                   view_similarity=True, goal_fusion=True, bearing_checkpoint=bearing_ckpt,
                   near_goal_checkpoint=near_goal_ckpt),
        imitation=dict(episodes=4, dagger_rounds=1, dagger_episodes=4, beta=0.5,
                       collect_workers=2, data_root=str(tmp_path)),
        task=corridor_task(max_steps=30),
        workers=dict(vector_context="sync"))
    module.collect(0)
    module.collect(1)
    cache = module._build_cache()
    module._cache = cache
    eps = cache["episodes"]
    assert {r.round for r in eps} == {0, 1} and cache["memory"].max() >= 0
    assert module.policy.config.goal_signals == 5 and cache["bearing"].shape[1] == 3
    assert cache["near"].shape == (cache["offsets"][-1],) and cache["near"].std() > 0
    module.agent.eval()
    with torch.no_grad():
        logits = module.forward_batch(module._batch(list(range(len(eps)))))
    ds, agent = module.dataset, module.agent
    streams: dict = {}
    for k, r in enumerate(eps):
        streams.setdefault((r.round, r.stream), []).append(k)
    compared = 0
    for ks in streams.values():
        s = agent.begin(1)
        for k in ks:
            r = eps[k]
            goal = torch.from_numpy(np.array(ds.goal(r)))[None]
            for t in range(r.length):
                rgb = torch.from_numpy(np.array(ds.frames[r.start + t]))[None]
                agent.observe(s, rgb, torch.tensor([t == 0]), [r.scene_id])
                step = agent.act(s, {"rgb": rgb, "goal": goal}, greedy=True)
                s.prev_action = torch.tensor([int(ds.taken[r.start + t])])
                torch.testing.assert_close(step.logits[0], logits[t, k], atol=1e-4, rtol=1e-4)
                compared += 1
    assert compared == cache["offsets"][-1] > 40


def test_cached_augmented_draws_are_augmented_and_drawn_per_frame(stage1, tmp_path):
    """``augment_copies``: K augmented per-view features of every frame and goal, the memory
    embeddings of the un-augmented frames, and the batch reading one copy per frame: with
    every copy set to the plain features, the logits are the un-augmented module's."""
    import torch

    from memnav.lit.imitation import ImitationModule

    def module(augment: bool) -> ImitationModule:
        torch.manual_seed(0)
        return ImitationModule(
            model=dict(backbone="small", size=16, hidden=32, head_hidden=32, memory="episodic",
                       reachability_checkpoint=stage1, encoder_checkpoint=stage1,
                       freeze_encoder=True, augment=augment),
            imitation=dict(episodes=3, dagger_rounds=0, collect_workers=1,
                           augment_copies=3, data_root=str(tmp_path)),
            task=corridor_task(max_steps=30), workers=dict(vector_context="sync"))

    plain, aug = module(False), module(True)
    for m in (plain, aug):
        m.collect(0)
        m._cache = m._build_cache()
        m.agent.eval()
    p, a = plain._cache, aug._cache
    n, v, d = p["feats"].shape  # no augmentation: the option is ignored
    assert a["feats"].shape == (n, 3, v, d)
    assert a["goal_feats"].shape == (len(p["episodes"]), 3, v, d)
    scale = p["feats"].abs().mean()
    for k in range(3):
        assert (a["feats"][:, k] - p["feats"]).abs().mean() > 0.02 * scale  # augmented
        assert (a["feats"][:, k] - a["feats"][:, (k + 1) % 3]).abs().mean() > 0.02 * scale
    torch.testing.assert_close(a["emb"], p["emb"])  # memories read what acting reads
    np.testing.assert_array_equal(a["memory"], p["memory"])
    batch = aug._batch(list(range(len(a["episodes"]))))
    assert "rgb" not in batch  # nothing is re-encoded per batch
    with torch.no_grad():
        torch.manual_seed(1)
        one = aug.forward_batch(batch)
        torch.manual_seed(2)
        other = aug.forward_batch(batch)
        assert (one - other).abs().max() > 1e-4  # each batch draws its copies anew
        a["feats"] = p["feats"].unsqueeze(1).expand(-1, 3, -1, -1).clone()
        a["goal_feats"] = p["goal_feats"].unsqueeze(1).expand(-1, 3, -1, -1).clone()
        aug.load_state_dict(plain.state_dict())
        torch.testing.assert_close(aug.forward_batch(batch),
                                   plain.forward_batch(plain._batch(list(range(len(
                                       p["episodes"]))))))


@pytest.mark.parametrize("memory", ["episodic", "long_term"])
def test_memory_replay_in_stretches_equals_each_stream_replayed_in_order(stage1, memory):
    """Stepping each scene visit (long-term memory) or episode (episodic) as a column of its
    own gives the memories of replaying every worker stream frame by frame, one at a time."""
    import torch

    from memnav.lit.expert_data import EpisodeRecord
    from memnav.lit.imitation import ImitationModule
    from memnav.models.memory import NoveltyMemory

    module = ImitationModule(model=dict(backbone="small", size=16, hidden=16, head_hidden=16,
                                        memory=memory, reachability_checkpoint=stage1,
                                        augment=False))
    rng = np.random.default_rng(0)
    eps, start = [], 0
    for rnd, stream in [(0, 0), (0, 1), (1, 0)]:  # scene a again after b is a new visit
        for seq, scene in enumerate("aaba"):
            n = int(rng.integers(3, 12))
            eps.append(EpisodeRecord(len(eps), start, n, 0, scene, f"{scene}:{seq}", "easy",
                                     [0.0, 0.0, 0.0], rnd, "", stream, seq, True, 1.0))
            start += n
    offsets = np.concatenate([[0], np.cumsum([e.length for e in eps])])
    emb = torch.randn(start, module.agent.reach.embed_dim)
    got = module._replay_memories(eps, offsets, emb)

    cfg = module.agent.config.memory_config()
    streams: dict = {}
    for k, r in enumerate(eps):
        streams.setdefault((r.round, r.stream), []).append(k)
    expected = np.full_like(got, -1)
    for ks in streams.values():
        mem = NoveltyMemory(module.agent.reach, 1, cfg, "cpu")
        names = ["episodic"] + (["long_term"] if cfg.long_term_capacity else [])
        held = [np.full(b.capacity, -1) for b in mem._buffers()]
        last = None
        for k in ks:
            for t in range(eps[k].length):
                g = offsets[k] + t
                switch = eps[k].scene_id != last
                last = eps[k].scene_id
                res = mem.step(None, torch.tensor([t == 0]), torch.tensor([switch]),
                               embedding=emb[[g]])
                held[0][:] = -1 if t == 0 else held[0]
                if len(held) > 1 and switch:
                    held[1][:] = -1
                for h, name in zip(held, names):
                    if res[f"{name}_stored"][0]:
                        h[int(res[f"{name}_slot"][0])] = g
                expected[g] = np.concatenate(held)
    assert got.shape == (start, cfg.episodic_capacity + cfg.long_term_capacity)
    assert (got >= 0).any() and np.array_equal(got, expected)


def _collection(init: dict, group: str) -> dict:
    """What an imitation (``group`` "imitation", camera from ``model``) or goal-bearing
    (``group`` "bearing") config collects, and where."""
    from memnav.lit.expert_data import collection_settings
    from memnav.lit.options import TaskConfig

    g = init[group]
    cam = init["model"] if group == "imitation" else g
    camera = CameraConfig(views=cam["views"], height=cam["size"], width=cam["size"])
    cfg = TaskConfig(**init["task"]).env_config(camera)
    return {**collection_settings(cfg, g["collect_workers"], g["seed"]),
            **{k: g[k] for k in ("episodes", "data_root", "max_frames")}}


def test_imitation_and_finetuning_configs_parse_and_agree(print_configs):
    """configs/il (CPU and paper scale, each variant), configs/bearing and the main job's
    embedded goal-bearing, imitation and fine-tuning configs parse; a fine-tuning config's
    agent is its imitation config's; a goal-bearing config collects what its imitation
    config then reuses."""
    import yaml

    from memnav.lit.cli import DEFAULT_BEARING_CONFIG, DEFAULT_IL_CONFIG, DEFAULT_PPO_CONFIG

    runs = {}
    for base in ("cpu", "paper"):
        for v in ("rl_baseline", "data_aug", "ep_memory", "lt_memory"):
            var = ["--config", f"configs/ppo/variants/{v}.yaml"]
            runs[f"il_{base}_{v}"] = ["--config", f"configs/il/{base}.yaml", *var]
            runs[f"ft_{base}_{v}"] = ["--config", f"configs/ppo/{base}.yaml", *var,
                                      "--config", f"configs/il/finetune_{base}.yaml"]
    runs["il_cpu_bearing"] = [*runs["il_cpu_rl_baseline"], "--config",
                              "configs/il/bearing_cpu.yaml"]
    runs["ft_cpu_bearing"] = [*runs["ft_cpu_rl_baseline"], "--config",
                              "configs/il/finetune_bearing_cpu.yaml"]
    runs["main_il"] = ["--config", str(DEFAULT_IL_CONFIG)]
    runs["main_ft"] = ["--config", str(DEFAULT_PPO_CONFIG)]
    runs["bearing_cpu"] = ["--config", "configs/bearing/cpu.yaml"]
    runs["bearing_main"] = ["--config", str(DEFAULT_BEARING_CONFIG)]
    runs["bearing_paper"] = ["--config", "configs/bearing/paper.yaml"]
    out = {k: yaml.safe_load(v) for k, v in print_configs(runs).items()}  # one process
    agent = lambda key: out[key]["model"]["init_args"]["model"]  # noqa: E731
    for key in out:
        cls = out[key]["model"]["class_path"]
        kind = key.split("_")[0]
        assert cls.endswith({"il": "ImitationModule", "bearing": "BearingModule"}.get(
            kind, "PPOModule") if kind != "main" else ("ImitationModule", "PPOModule")), key
    init = lambda key: out[key]["model"]["init_args"]  # noqa: E731
    assert _collection(init("bearing_main"), "bearing") == _collection(init("main_il"),
                                                                       "imitation")
    assert _collection(init("bearing_cpu"), "bearing") == _collection(init("il_cpu_bearing"),
                                                                      "imitation")
    assert _collection(init("bearing_paper"), "bearing") == _collection(
        init("il_paper_ep_memory"), "imitation")
    assert out["il_paper_ep_memory"]["model"]["init_args"]["imitation"]["episodes"] >= 72 * 200
    assert agent("il_paper_lt_memory")["backbone"] == "resnet18"
    assert agent("main_il") == agent("main_ft")
    bearing = out["il_cpu_bearing"]["model"]["init_args"]
    assert bearing["model"]["bearing_checkpoint"] and bearing["model"]["memory"] == "none"
    assert bearing["imitation"]["episodes"] == 1200 and bearing["task"]["train_scenes"] == 240
    for v in ("rl_baseline", "ep_memory", "bearing"):
        il, ft = agent(f"il_cpu_{v}"), agent(f"ft_cpu_{v}")
        same = ("backbone", "size", "hidden", "head_hidden", "memory", "goal_reachability",
                "view_similarity", "freeze_encoder", "goal_fusion", "bearing_checkpoint")
        assert {k: il[k] for k in same} == {k: ft[k] for k in same}, v


def test_resuming_at_a_round_boundary_collects_the_next_round(tmp_path):
    """A run resumed from the checkpoint written at the end of round 0, with one more DAgger
    round asked for, collects that round before training on (Lightning restores such a run
    with ``current_epoch`` one behind)."""
    from memnav.lit.imitation import ImitationModule

    def module(rounds: int) -> ImitationModule:
        return ImitationModule(
            model=dict(backbone="small", size=16, hidden=16, head_hidden=16, augment=False),
            imitation=dict(episodes=3, dagger_rounds=rounds, dagger_episodes=2,
                           epochs_per_round=1, collect_workers=1, data_root=str(tmp_path)),
            task=corridor_task(max_steps=20),
            workers=dict(vector_context="sync"))

    def trainer(**kw) -> L.Trainer:
        return L.Trainer(max_epochs=-1, accelerator="cpu", logger=False,
                         enable_progress_bar=False, enable_model_summary=False, **kw)

    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path / "ckpt", save_last=True)
    first = module(0)
    trainer(callbacks=[ckpt]).fit(first)
    assert set(first.rounds) == {0}
    resumed = module(1)
    trainer(enable_checkpointing=False).fit(resumed, ckpt_path=str(tmp_path / "ckpt/last.ckpt"))
    assert set(resumed.rounds) == {0, 1}
    assert {r.round for r in resumed.episodes()} == {0, 1}
    assert [p["round"] for p in resumed.curve] == [0, 1]


def test_val_episodes_score_the_learner_after_every_round(tmp_path):
    """``imitation.val_episodes``: each round's curve point holds greedy success and SPL on
    that many episodes of the evaluation options (the learning curve's clone points)."""
    from memnav.lit.imitation import ImitationModule

    module = ImitationModule(
        model=dict(backbone="small", size=16, hidden=16, head_hidden=16, augment=False),
        imitation=dict(episodes=3, dagger_rounds=1, dagger_episodes=2, epochs_per_round=1,
                       collect_workers=1, data_root=str(tmp_path), val_episodes=2),
        task=corridor_task(max_steps=20), workers=dict(vector_context="sync"),
        evaluation=dict(source=[CORRIDOR], scenes=1, episodes_per_scene=2,
                        difficulties=["easy"], max_steps=5))
    L.Trainer(max_epochs=-1, accelerator="cpu", logger=False, enable_checkpointing=False,
              enable_progress_bar=False, enable_model_summary=False).fit(module)
    assert [p["round"] for p in module.curve] == [0, 1]
    for p in module.curve:
        assert p["val_episodes"] == 2
        assert 0 <= p["val_spl"] <= p["val_success"] <= 1


def test_a_fit_cut_inside_a_round_marks_it_incomplete_and_a_resume_completes_it(tmp_path):
    """``trainer.max_time`` stopping a fit one epoch into DAgger round 1: the curve keeps that
    round, marked incomplete with its epoch count, and warns; resumed, round 1 is recorded
    once, complete."""
    from memnav.lit.imitation import ImitationModule

    class StopAfter(L.Callback):  # what Lightning's Timer does when max_time runs out
        def on_train_epoch_end(self, trainer, pl_module):
            if trainer.current_epoch == 2:
                trainer.should_stop = True

    def module() -> ImitationModule:
        return ImitationModule(
            model=dict(backbone="small", size=16, hidden=16, head_hidden=16, augment=False),
            imitation=dict(episodes=3, dagger_rounds=1, dagger_episodes=2, epochs_per_round=2,
                           collect_workers=1, data_root=str(tmp_path)),
            task=corridor_task(max_steps=20), workers=dict(vector_context="sync"))

    def trainer(callbacks) -> L.Trainer:
        return L.Trainer(max_epochs=-1, accelerator="cpu", logger=False, callbacks=callbacks,
                         enable_checkpointing=False, enable_progress_bar=False,
                         enable_model_summary=False)

    cut, t = module(), trainer([StopAfter()])
    with pytest.warns(UserWarning, match="inside DAgger round 1 after 1 of its 2 epochs"):
        t.fit(cut)
    assert [p["round"] for p in cut.curve] == [0, 1]
    assert "complete" not in cut.curve[0]
    assert cut.curve[1]["complete"] is False and cut.curve[1]["epochs_trained"] == 1
    assert cut.curve[1]["frames"] == cut.dataset_frames() > cut.curve[0]["frames"]
    t.save_checkpoint(tmp_path / "cut.ckpt")  # holds the incomplete point
    resumed = module()
    trainer([]).fit(resumed, ckpt_path=str(tmp_path / "cut.ckpt"))
    assert [p["round"] for p in resumed.curve] == [0, 1]
    assert "complete" not in resumed.curve[1]


def test_sliding_off_is_another_collection_and_sliding_on_keeps_the_old_key():
    """The expert's episodes depend on the motion: a collection without sliding gets its own
    directory, while the default keeps the key datasets had before the option existed."""
    from dataclasses import replace

    from memnav.envs.motion import MotionConfig
    from memnav.lit.expert_data import collection_settings, settings_key

    cfg = corridor_config()
    on = collection_settings(cfg, 2, 0)
    off = collection_settings(replace(cfg, motion=MotionConfig(allow_sliding=False)), 2, 0)
    assert on["motion"] == {"forward_step": 0.25, "turn_angle": 10.0}
    assert off["motion"] == {**on["motion"], "allow_sliding": False}
    assert settings_key(on) != settings_key(off)


def test_another_expert_stop_is_another_collection_and_the_default_keeps_the_old_key():
    """The labels depend on where the expert stops: a collection with another
    ``expert_stop_fraction`` gets its own directory, while the default keeps the key the
    datasets had before the option existed (the task option reaches the env config)."""
    from dataclasses import replace

    from memnav.lit.expert_data import collection_settings, settings_key
    from memnav.lit.options import TaskConfig

    cfg = corridor_config()
    default = collection_settings(cfg, 2, 0)
    deep = collection_settings(replace(cfg, expert_stop_fraction=0.4), 2, 0)
    assert "expert_stop_fraction" not in default
    assert deep == {**default, "expert_stop_fraction": 0.4}
    assert settings_key(default) != settings_key(deep)
    task = TaskConfig(scenes=("house_000003",), expert_stop_fraction=0.4)
    assert task.env_config(CameraConfig()).expert_stop_fraction == 0.4


@pytest.mark.parametrize("threads", [0, 1, None])
def test_collections_start_their_workers_at_the_configured_render_threads(
        tmp_path, monkeypatch, threads):
    """The imitation and perception stages' expert collections start their env workers
    with ``LP_NUM_THREADS`` = ``workers.render_threads`` as PPO does (None: the caller's
    environment, untouched)."""
    import os

    from memnav.lit import bearing, imitation
    from memnav.lit.imitation import ImitationModule
    from memnav.lit.perception import PerceptionModule

    seen = []

    def fake_collect(*args, **kwargs):
        seen.append(os.environ.get("LP_NUM_THREADS"))
        return {"episodes": 0, "frames": 0, "seconds": 0.0, "frames_per_s": 0.0,
                "success": float("nan"), "resumed": 0}

    monkeypatch.setenv("LP_NUM_THREADS", "7")
    monkeypatch.setattr(imitation, "collect_round", fake_collect)
    monkeypatch.setattr(bearing, "collect_round", fake_collect)
    workers = dict(vector_context="sync", render_threads=threads)
    data = dict(episodes=2, collect_workers=1)
    il = ImitationModule(model=dict(backbone="small", size=16, hidden=32, head_hidden=32,
                                    augment=False),
                         imitation={**data, "data_root": str(tmp_path / "il"),
                                    "dagger_rounds": 0},
                         task=corridor_task(max_steps=20), workers=workers)
    il.collect(0)
    monkeypatch.setenv("LP_NUM_THREADS", "7")
    perception = PerceptionModule(perception=dict(backbone="small", size=16,
                                                  data_root=str(tmp_path / "perception"),
                                                  **data),
                                  task=corridor_task(max_steps=20), workers=workers)
    perception._collect(perception.task.env_config(perception.camera()), 2, 1000)
    want = "7" if threads is None else str(threads)
    assert seen == [want, want]


def test_a_run_asking_for_fewer_episodes_reads_the_ones_its_collection_commits(tmp_path):
    """A directory holding 7 episodes read by a run of 3 (2 workers): exactly the episodes
    a fresh collection of 3 commits, in the dataset and in the perception stage's frames."""
    from memnav.lit.bearing_data import frames_of

    big = ExpertDataset(tmp_path / "big", PANO, max_frames=5000)
    collect_round(big, corridor_config(), 7, num_workers=2, asynchronous=False, seed=3, log=None)
    small = ExpertDataset(tmp_path / "small", PANO, max_frames=5000)
    collect_round(small, corridor_config(), 3, num_workers=2, asynchronous=False, seed=3,
                  log=None)
    picked = big.episodes({0: ""}, {0: 3}, workers=2)
    assert len(big) == 7 and len(picked) == 3
    assert ({(r.stream, r.seq, r.episode_id) for r in picked}
            == {(r.stream, r.seq, r.episode_id) for r in small.episodes()})
    a, b = frames_of(big, counts={0: 3}, workers=2), frames_of(small)
    np.testing.assert_array_equal(a["target"], b["target"])
    np.testing.assert_array_equal(big.frames[a["pos"]], small.frames[b["pos"]])
    assert len(frames_of(big)["pos"]) > len(a["pos"])  # without counts: all seven


@pytest.mark.parametrize("steps, want", [(0, 4), (7, 8)])
def test_steps_per_round_fixes_the_optimiser_steps_whatever_the_data(tmp_path, steps, want):
    """3 episodes in batches of 2 make 2 steps a pass: 2 epochs of whole passes take 4 steps;
    ``steps_per_round`` 7 over 2 epochs takes ceil(7 / 2) = 4 an epoch (two passes each)."""
    from memnav.lit.imitation import ImitationModule

    m = ImitationModule(
        model=dict(backbone="small", size=16, hidden=16, head_hidden=16, augment=False),
        imitation=dict(episodes=3, dagger_rounds=0, epochs_per_round=2, batch_size=2,
                       steps_per_round=steps, collect_workers=1, data_root=str(tmp_path)),
        task=corridor_task(max_steps=20), workers=dict(vector_context="sync"))
    trainer = L.Trainer(max_epochs=-1, accelerator="cpu", logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(m)
    assert trainer.global_step == want and trainer.current_epoch == 2
