"""Stage 1 training throughput: reachability pairs/s (augment + forward + backward + step).

Runs on synthetic uint8 panoramas, so it measures the model, not data loading. The floor is
the same step without augmentation, in the same run.
"""

from __future__ import annotations

import datetime as _dt
import platform
import time

import torch

from memnav.bench.report import report
from memnav.lit.reachability import ReachabilityModule

CONFIGS = {
    "paper": dict(backbone="resnet18", size=128, batch=256, optimizer="sgd", pair_features="cat"),
    "cpu": dict(backbone="small", size=64, batch=64, optimizer="adam", pair_features="symmetric"),
}


def pairs_per_s(name: str, device: torch.device, seconds: float, augment: bool,
                batch: int | None = None) -> float:
    cfg = CONFIGS[name]
    b = batch or cfg["batch"]
    module = ReachabilityModule(backbone=cfg["backbone"], optimizer=cfg["optimizer"],
                                pair_features=cfg["pair_features"], augment=augment).to(device)
    opt = module.configure_optimizers()
    x = torch.randint(0, 256, (b, 4, cfg["size"], cfg["size"], 3), dtype=torch.uint8, device=device)
    y = (torch.rand(b, device=device) < 0.5).float()
    module.log = lambda *a, **k: None  # outside a Trainer: nothing to log to

    def step():
        opt.zero_grad(set_to_none=True)
        module.training_step((x, x.flip(0), y), 0).backward()
        opt.step()

    step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step()
        n += b
    if device.type == "cuda":
        torch.cuda.synchronize()
    return n / (time.perf_counter() - t0)


def run(args) -> dict:
    device = torch.device(args.device if args.device != "auto" else
                          ("cuda" if torch.cuda.is_available() else "cpu"))
    result = {"date": _dt.date.today().isoformat(), "machine": platform.node(),
              "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
              "torch_threads": torch.get_num_threads()}
    rows = [("device", result["device"])]
    for name in args.configs:
        batch = args.batch or (None if device.type == "cuda" else min(CONFIGS[name]["batch"], 32))
        with_aug = pairs_per_s(name, device, args.seconds, True, batch)
        without = pairs_per_s(name, device, args.seconds, False, batch)
        result[name] = {"pairs_per_s": with_aug, "no_augment_pairs_per_s": without,
                        "augment_share": 1 - with_aug / without, "batch": batch or CONFIGS[name]["batch"]}
        rows += [(f"{name}: pairs/s (with augmentation)", f"{with_aug:.1f}"),
                 (f"{name}: pairs/s (no augmentation)", f"{without:.1f}")]
    report(rows, result, args.json)
    return result
