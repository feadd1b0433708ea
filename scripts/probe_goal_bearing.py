"""Can a small CNN learn *where the goal is* from a panorama and the goal's panorama?

The goal-bearing stage (``memnav.lit.bearing``, configs/bearing/) is this probe's training as
a LightningModule; the probe keeps the frozen variant (features cached) and a JSON report.

The imitation clones' first turn is a coin flip between left and right
(docs/log/2026-12-16-closed-loop-protocol.md). This probe asks the question without a policy
around it: a siamese network (stage 1's per-view CNN, trainable or frozen, and a learned
match of every current view with every goal view) regresses the goal's straight-line bearing
relative to the heading and its distance, from the exact poses an expert dataset stores with
its frames (``memnav.lit.expert_data``; labels: ``memnav.lit.imitation.goal_vectors``).

Frames, labels, the quarter-turn rolls and the scores are ``memnav.lit.bearing_data``'s.

    python scripts/probe_goal_bearing.py STAGE1_CKPT --train runs/expert_data/<key> \
        --val <a val-house expert dataset> [--minutes 12] [--frozen] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from memnav.lit.bearing_data import (BearingScore, batch, frames_of, open_dataset, rolled,
                                     scoring_order, subset)
from memnav.lit.expert_data import ExpertDataset
from memnav.models.checkpoints import safe_load
from memnav.models.bearing import BearingNet, save_bearing_net
from memnav.models.reachability import load_reachability_net


@torch.no_grad()
def cache_features(net: BearingNet, ds: ExpertDataset, f: dict, batch_size: int = 256):
    """Frozen per-view features of the frames ``f`` and of their goals: rolling a panorama
    is then a permutation of its views' features."""
    out = []
    for i in range(0, len(f["pos"]), batch_size):
        out.append(net.encoder(torch.from_numpy(ds.frames[f["pos"][i:i + batch_size]])))
    slots, inverse = np.unique(f["slot"], return_inverse=True)
    goals = torch.cat([net.encoder(torch.from_numpy(ds.goals[slots[i:i + batch_size]]))
                       for i in range(0, len(slots), batch_size)])
    return torch.cat(out), goals, inverse


def feature_batch(feats, goals, inverse, f: dict, idx: np.ndarray, r: np.ndarray,
                  rg: np.ndarray):
    """``batch`` from cached features (view ``i`` of a roll by ``k`` is view ``i + k``)."""
    v = feats.shape[1]
    cur = (np.arange(v)[None] + r[:, None]) % v
    gol = (np.arange(v)[None] + rg[:, None]) % v
    a = feats[torch.from_numpy(idx[:, None]), torch.from_numpy(cur)]
    g = goals[torch.from_numpy(inverse[idx][:, None]), torch.from_numpy(gol)]
    return a, g, torch.from_numpy(rolled(f["target"][idx], r))


def source(net: BearingNet, ds: ExpertDataset, f: dict):
    """``(get(idx, r, rg) -> (inputs, goal inputs, labels), predict)``: pixels through the
    whole net, or (frozen) cached features through its head."""
    if not net.frozen:
        return (lambda idx, r, rg: batch(ds, f, idx, r, rg)), net
    feats, goals, inverse = cache_features(net, ds, f)
    return (lambda idx, r, rg: feature_batch(feats, goals, inverse, f, idx, r, rg)), net.head


@torch.no_grad()
def score(net: BearingNet, get, predict, f: dict, batch_size: int = 128) -> dict:
    """Every val frame at its four rolls (``memnav.lit.bearing_data.BearingScore``)."""
    net.eval()
    out = BearingScore()
    for idx, r in scoring_order(len(f["pos"]), batch_size):
        x, xg, t = get(idx, r, np.zeros(len(idx), int))
        out.add(predict(x, xg), t, f["step"][idx])
    return {"frames": int(len(f["pos"])), **out.summary()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("stage1", help="stage-1 checkpoint (its g starts the per-view CNN)")
    p.add_argument("--train", required=True, help="expert dataset directory (round 0 is read)")
    p.add_argument("--val", required=True, help="expert dataset directory of val houses")
    p.add_argument("--minutes", type=float, default=12.0)
    p.add_argument("--val-frames", type=int, default=3000,
                   help="val frames scored (every episode start, then random ones)")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--frozen", action="store_true",
                   help="keep stage 1's CNN fixed (its features are cached: much faster)")
    p.add_argument("--train-frames", type=int, default=0,
                   help="train on this many random round-0 frames (0: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path)
    p.add_argument("--save", type=Path, help="write the trained net (atomically): a "
                   "policy reads it as model.bearing_checkpoint")
    p.add_argument("--init", type=Path, help="start from a net saved by --save")
    args = p.parse_args()
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    train, val = open_dataset(args.train), open_dataset(args.val)
    ft, fv = frames_of(train), subset(frames_of(val), args.val_frames, rng)
    if args.train_frames and args.train_frames < len(ft["pos"]):
        keep = np.sort(rng.choice(len(ft["pos"]), args.train_frames, replace=False))
        ft = {k: v[keep] for k, v in ft.items()}
    g = load_reachability_net(args.stage1).g
    net = BearingNet(g.backbone_name, g.norm, views=4, frozen=args.frozen)
    net.encoder.load_state_dict(g.state_dict())
    if args.init:  # go on training a saved net
        net.load_state_dict(safe_load(args.init)["state_dict"])
    opt = torch.optim.Adam([q for q in net.parameters() if q.requires_grad], lr=args.lr)
    t0 = time.perf_counter()
    get_t, predict = source(net, train, ft)
    get_v, _ = source(net, val, fv)
    cached = time.perf_counter() - t0
    before = score(net, get_v, predict, fv)
    t0, steps, losses = time.perf_counter(), 0, []
    net.train()
    while time.perf_counter() - t0 < args.minutes * 60:
        idx = rng.integers(len(ft["pos"]), size=args.batch_size)
        x, xg, t = get_t(idx, rng.integers(4, size=len(idx)), rng.integers(4, size=len(idx)))
        pred = predict(x, xg)
        loss = nn.functional.mse_loss(pred, t)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        steps += 1
        if steps % 200 == 0:
            print(f"step {steps}: loss {np.mean(losses[-200:]):.4f} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    out = {"frozen": args.frozen, "steps": steps, "batch_size": args.batch_size,
           "train_frames": int(len(ft["pos"])), "seconds": time.perf_counter() - t0,
           "cache_seconds": cached,
           "final_train_loss": float(np.mean(losses[-200:])), "val_before": before,
           "val": score(net, get_v, predict, fv)}
    print(json.dumps(out, indent=1))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    if args.save:
        save_bearing_net(net, args.save, probe=out, stage1=args.stage1,
                         init=args.init and str(args.init))


if __name__ == "__main__":
    main()
