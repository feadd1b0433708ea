"""Per-view augmentation throughput: ``PanoramaAugment`` (kornia's crop + the colour-matrix
jitter) against the same crop followed by kornia's ColorJitter (the floor: torchvision's
formulas, hue through HSV), on one batch of random views, alternating rounds in one run.

The data-augmentation variant augments every view it encodes: a frozen encoder's features can
no longer be cached, so this rate bounds its imitation epochs and PPO updates on a CPU.
"""

from __future__ import annotations

import datetime as _dt
import platform
import time

import kornia.augmentation as K
import torch

from memnav.bench.report import report
from memnav.models.augment import PanoramaAugment


def _seconds(fn, x: torch.Tensor) -> float:
    t0 = time.perf_counter()
    fn(x)
    return time.perf_counter() - t0


def run(args) -> dict:
    torch.manual_seed(0)
    x = torch.rand(args.views, 1, 3, args.size, args.size)  # (B, V=1, 3, H, W): one view each
    ours = PanoramaAugment()
    j = ours.jitter
    floor_pipe = K.AugmentationSequential(
        K.RandomResizedCrop((args.size, args.size), scale=ours.crop_scale, ratio=(0.9, 1.1),
                            p=1.0),
        K.ColorJitter(j, j, j, j, p=1.0), same_on_batch=False)
    floor = lambda v: floor_pipe(v[:, 0]).clamp(0.0, 1.0)  # noqa: E731
    times = {"panorama_augment": [], "kornia_color_jitter": []}
    for _ in range(args.rounds):  # alternating: this machine's speed drifts
        times["panorama_augment"].append(_seconds(ours, x))
        times["kornia_color_jitter"].append(_seconds(floor, x))
    best = {k: min(v) for k, v in times.items()}
    rate = {k: args.views / v for k, v in best.items()}
    result = {"date": _dt.date.today().isoformat(), "machine": platform.node(),
              "torch_threads": torch.get_num_threads(), "views": args.views, "size": args.size,
              "seconds": times, "views_per_s": rate,
              "speedup": best["kornia_color_jitter"] / best["panorama_augment"]}
    rows = [("batch", f"{args.views} views of {args.size}^2, torch threads "
                      f"{torch.get_num_threads()}"),
            ("crop + kornia ColorJitter (floor)", f"{rate['kornia_color_jitter']:.0f} views/s"),
            ("PanoramaAugment (crop + colour matrix)", f"{rate['panorama_augment']:.0f} views/s"),
            ("speedup", f"{result['speedup']:.1f}x")]
    report(rows, result, args.json)
    return result
