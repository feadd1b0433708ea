"""Per-view augmentation throughput: ``PanoramaAugment`` (kornia's crop + the colour-matrix
jitter) against the same crop followed by kornia's ColorJitter (the floor: torchvision's
formulas, hue through HSV), on one batch of random views, alternating rounds in one run.

The data-augmentation variant augments every view it encodes: a frozen encoder's features can
no longer be cached, so this rate bounds its imitation epochs and PPO updates on a CPU.
"""

from __future__ import annotations

import datetime as _dt
import platform

import kornia.augmentation as K
import torch

from memnav.bench.report import alternating, report
from memnav.models.augment import PanoramaAugment


def run(args) -> dict:
    torch.manual_seed(0)
    x = torch.rand(args.views, 1, 3, args.size, args.size)  # (B, V=1, 3, H, W): one view each
    ours = PanoramaAugment()
    crop, j = ours._crop((args.size, args.size)), ours.jitter  # the floor crops as ours does
    jitter = K.ColorJitter(j, j, j, j, p=1.0)
    times, best = alternating({"panorama_augment": lambda: ours(x),
                               "kornia_color_jitter": lambda: jitter(crop(x[:, 0])).clamp(0, 1)},
                              args.rounds)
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
