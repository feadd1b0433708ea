"""Pictures of a reachability network (paper appendix): a heat map and a PR curve.

Heat map: R(x_ref, x_p) for ``n_points`` random navigable points of a house against one
reference observation, drawn on the top-down map. Sharpness: the mean score within 1 m
(geodesic) of the reference over the mean beyond 5 m. PR curve: R(x_ref, x_p) over several
references, against true proximity (geodesic < 1 m).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import torch

from memnav.envs.render import CameraConfig, PanoramaRenderer
from memnav.envs.scene import Scene
from memnav.envs.topdown import TopDownMap
from memnav.models.reachability import ReachabilityNet


@torch.no_grad()
def embed_points(net: ReachabilityNet, renderer: PanoramaRenderer, poses: np.ndarray,
                 device: torch.device, batch: int = 64) -> torch.Tensor:
    out = []
    for s in range(0, len(poses), batch):
        panos = np.stack([renderer.render(*p) for p in poses[s:s + batch]])
        out.append(net.embed(torch.from_numpy(panos).to(device)))
    return torch.cat(out)


def precision_recall(scores: np.ndarray, labels: np.ndarray):
    """Precision, recall (descending thresholds) and average precision."""
    order = np.argsort(-scores, kind="stable")
    y = labels[order].astype(float)
    tp = np.cumsum(y)
    precision = tp / np.arange(1, len(y) + 1)
    recall = tp / max(y.sum(), 1.0)
    ap = float(np.sum(np.diff(np.r_[0.0, recall]) * precision))
    return precision, recall, scores[order], ap


def reachability_pictures(net: ReachabilityNet, scene_id: str, camera: CameraConfig,
                          out_dir: Path, n_points: int = 2000, references: int = 10,
                          threshold: float = 0.5, seed: int = 0) -> dict:
    """Writes ``heatmap.png`` and ``pr_curve.png`` into ``out_dir``; returns statistics."""
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = Scene.load(scene_id)
    grid = scene.grid
    rng = np.random.default_rng(seed)
    cells = np.argwhere(grid.island)
    picks = cells[rng.choice(len(cells), size=min(n_points, len(cells)), replace=False)]
    poses = np.array([(*grid.to_world(int(i), int(j)), rng.uniform(-math.pi, math.pi))
                      for i, j in picks])
    device = next(net.parameters()).device
    was_training = net.training
    net.eval()
    with PanoramaRenderer(scene.model, camera, scene.data, scene.spec) as renderer:
        emb = embed_points(net, renderer, poses, device)
    scores, labels, dists = [], [], []
    for r in range(min(references, len(poses))):
        s = net.compare(emb[r], emb).cpu().numpy()
        field = grid.distance_field(*poses[r, :2]).filled(np.inf)
        d = np.array([field[grid.to_cell(x, y)] for x, y in poses[:, :2]])
        keep = np.arange(len(poses)) != r
        scores.append(s[keep])
        dists.append(d[keep])
        labels.append(d[keep] < 1.0)
        if r == 0:
            heat_scores, heat_d = s, d
    net.train(was_training)
    near, far = heat_scores[heat_d < 1.0], heat_scores[heat_d > 5.0]
    sharp = float(near.mean() / max(far.mean(), 1e-6)) if len(near) and len(far) else math.nan
    # heat map on the top-down map
    m = TopDownMap(grid, scale=4)
    colours = cv2.applyColorMap((np.clip(heat_scores, 0, 1) * 255).astype(np.uint8)
                                .reshape(-1, 1), cv2.COLORMAP_JET)[:, 0, ::-1]
    for (x, y, _), c in zip(poses, colours):
        cv2.circle(m.image, m.px(x, y), 4, tuple(int(v) for v in c), -1, cv2.LINE_AA)
    m.agent(*poses[0], (0, 0, 0), radius=8)
    cv2.putText(m.image, f"R(ref, x): near/far = {sharp:.1f}", (10, 28),
                cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 0, 0), 2, cv2.LINE_AA)
    cv2.imwrite(str(out_dir / "heatmap.png"), m.image[..., ::-1])
    # precision-recall against true proximity
    s_all, y_all = np.concatenate(scores), np.concatenate(labels)
    precision, recall, thr, ap = precision_recall(s_all, y_all)
    at = s_all >= threshold
    p_at = float(y_all[at].mean()) if at.any() else math.nan
    r_at = float(at[y_all].mean()) if y_all.any() else math.nan
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4))
    ax.plot(recall, precision, lw=2, label=f"AP {ap:.2f}")
    ax.scatter([r_at], [p_at], color="red", zorder=3, label=f"threshold {threshold:.2f}")
    ax.axhline(y_all.mean(), color="grey", ls="--", lw=1, label="chance")
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02),
           title=f"R vs geodesic < 1 m ({scene_id})")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(out_dir / "pr_curve.png", dpi=110)
    plt.close(fig)
    return {"heatmap_scene": scene_id, "heatmap_near_far_ratio": sharp,
            "heatmap_mean_near": float(near.mean()) if len(near) else math.nan,
            "heatmap_mean_far": float(far.mean()) if len(far) else math.nan,
            "proximity_ap": ap, "precision_at_threshold": p_at, "recall_at_threshold": r_at,
            "heatmap_png": str(out_dir / "heatmap.png"), "pr_curve_png": str(out_dir / "pr_curve.png")}
