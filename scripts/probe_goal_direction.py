"""How much does an hour of CPU data say about *where* the goal is?
(docs/log/2026-12-12-stage2-cpu.md)

A supervised probe, easier than RL: frames from the 4 training houses of
configs/ppo/recipes/learning_curve_cpu.yaml (easy episodes, 4 x 64^2 views) are labelled
with the oracle's action and the shortest path's direction relative to the heading (privileged
labels); an MLP over stage 1's frozen per-view features -- the policy's input there (views
concatenated, goal views summed) -- learns both on one set of episodes and is scored on
other episodes of the same houses, for growing shares of the training episodes.

Frames come from a DAgger-style mixture: the oracle's action with probability BETA, else a
random move or turn, so that states off the shortest path are labelled too.

    python scripts/probe_goal_direction.py STAGE1_CKPT [--episodes 400] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from memnav.envs import gl

gl.select_backend()  # before anything imports mujoco

import torch  # noqa: E402
from torch import nn  # noqa: E402

from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv  # noqa: E402
from memnav.envs.oracle import follower_for  # noqa: E402
from memnav.envs.render import CameraConfig  # noqa: E402
from memnav.envs.scene_ids import SceneSplits  # noqa: E402
from memnav.lit.reachability import ReachabilityModule  # noqa: E402
from memnav.models.encoder import PanoramaEncoder  # noqa: E402


def collect(episodes: int, beta: float, seed: int) -> dict[str, np.ndarray]:
    """Frames, goals (one per episode), direction labels (cos, sin), oracle actions."""
    cfg = ImageNavConfig(scenes=SceneSplits(train=4).scene_ids("train"), episodes_per_scene=25,
                         difficulties=("easy",), max_steps=100, goal_direction_info=True,
                         camera=CameraConfig(views=4, height=64, width=64))
    env, rng = ImageNavEnv(cfg), np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = {k: [] for k in ("rgb", "goal", "direction", "action", "episode")}
    for e in range(episodes):
        follower = follower_for(env)
        out["goal"].append(obs["goal"])
        done = False
        while not done:
            best = follower.act(env.pose)
            out["rgb"].append(obs["rgb"])
            out["direction"].append((info["goal_cos"], info["goal_sin"]))
            out["action"].append(best)
            out["episode"].append(e)
            action = best if rng.random() < beta else int(rng.integers(1, 4))
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        obs, info = env.reset()
    env.close()
    return {k: np.asarray(v, np.float32 if k == "direction" else None) for k, v in out.items()}


@torch.no_grad()
def features(encoder: PanoramaEncoder, pano: np.ndarray) -> torch.Tensor:
    return torch.cat([encoder(torch.as_tensor(pano[i:i + 256])) for i in range(0, len(pano), 256)])


def probe(train: dict, test: dict, epochs: int = 40, seed: int = 0) -> dict[str, float]:
    """Trains the MLP on ``train`` (features, labels); scores it on ``test``."""
    torch.manual_seed(seed)

    def inputs(d):
        return torch.cat([d["f"].flatten(1), d["g"][d["episode"]].sum(1)], 1)

    x_tr, x_te = inputs(train), inputs(test)
    mu, sd = x_tr.mean(0), x_tr.std(0) + 1e-5
    x_tr, x_te = (x_tr - mu) / sd, (x_te - mu) / sd
    net = nn.Sequential(nn.Linear(x_tr.shape[1], 512), nn.ReLU(), nn.Dropout(0.2),
                        nn.Linear(512, 512), nn.ReLU(), nn.Linear(512, 4 + 2))
    opt = torch.optim.Adam(net.parameters(), 1e-3, weight_decay=1e-4)
    for _ in range(epochs):
        net.train()
        for idx in torch.randperm(len(x_tr)).split(128):
            out = net(x_tr[idx])
            loss = (nn.functional.cross_entropy(out[:, :4], train["action"][idx])
                    + (out[:, 4:] - train["direction"][idx]).pow(2).sum(1).mean())
            opt.zero_grad()
            loss.backward()
            opt.step()
    net.eval()
    with torch.no_grad():
        out = net(x_te)
    moving = test["direction"].norm(dim=1) > 0.5  # (0, 0) on the goal's own cell
    mean_dir = train["direction"].mean(0, keepdim=True).expand_as(test["direction"][moving])
    majority = torch.bincount(train["action"], minlength=4).argmax()
    cos = nn.functional.cosine_similarity
    return {"frames": len(x_tr),
            "action_accuracy": float((out[:, :4].argmax(1) == test["action"]).float().mean()),
            "action_accuracy_majority": float((test["action"] == majority).float().mean()),
            "direction_cos": float(cos(out[moving, 4:], test["direction"][moving]).mean()),
            "direction_cos_constant": float(cos(mean_dir, test["direction"][moving]).mean())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("stage1", help="stage-1 checkpoint (its g is the frozen encoder)")
    p.add_argument("--episodes", type=int, default=400, help="episodes per set (train, test)")
    p.add_argument("--beta", type=float, default=0.7, help="share of oracle actions")
    p.add_argument("--json", help="write the results here")
    a = p.parse_args()
    g = ReachabilityModule.load_from_checkpoint(a.stage1, map_location="cpu", weights_only=True).net.g
    encoder = PanoramaEncoder(g.backbone_name, g.norm, aggregation="none", views=g.views)
    encoder.load_state_dict(g.state_dict())
    encoder.eval()
    sets = {}
    for name, seed in (("train", 1), ("test", 2)):
        t0 = time.time()
        d = collect(a.episodes, a.beta, seed)
        sets[name] = {"f": features(encoder, d["rgb"]), "g": features(encoder, d["goal"]),
                      "direction": torch.as_tensor(d["direction"]),
                      "action": torch.as_tensor(d["action"]),
                      "episode": torch.as_tensor(d["episode"])}
        print(f"{name}: {len(d['rgb'])} frames of {a.episodes} episodes, {time.time() - t0:.0f} s")
    rows = []
    for share in (0.25, 0.5, 1.0):
        keep = sets["train"]["episode"] < int(share * a.episodes)
        sub = {k: v if k == "g" else v[keep] for k, v in sets["train"].items()}
        rows.append({"share": share, **probe(sub, sets["test"])})
    print("| train frames | action acc. (majority) | direction cos (constant) |")
    print("| --- | --- | --- |")
    for r in rows:
        print(f"| {r['frames']:,} | {r['action_accuracy']:.3f} ({r['action_accuracy_majority']:.3f}) "
              f"| {r['direction_cos']:.3f} ({r['direction_cos_constant']:.3f}) |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"stage1": a.stage1, "episodes": a.episodes, "beta": a.beta,
                       "test_frames": len(sets["test"]["action"]), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
