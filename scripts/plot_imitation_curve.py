"""Held-out success of imitation checkpoints against the frames they were trained on.

    python scripts/plot_imitation_curve.py OUT.png --blind EVAL.json \
        --run "with bearing" 187697:r0.json 214806:r1.json ... --run "without" ...

Each point is ``FRAMES:EVAL_JSON``, an evaluation written by ``heldout_check`` (its
``heldout_success`` and ``heldout_success_ci``); ``--blind`` draws the best blind walker's
interval from one of them (the same episodes).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("--run", nargs="+", action="append", required=True,
                   metavar=("NAME", "FRAMES:JSON"), help="a run's name, then its points")
    p.add_argument("--blind", type=Path, help="an evaluation JSON with blind_success(_ci)")
    p.add_argument("--title", default="val success (96 episodes) through the DAgger rounds")
    args = p.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, *points in args.run:
        xs, ys, lo, hi = [], [], [], []
        for point in points:
            frames, path = point.split(":", 1)
            r = json.loads(Path(path).read_text())
            xs.append(int(frames) / 1000)
            ys.append(100 * r["heldout_success"])
            lo.append(100 * (r["heldout_success"] - r["heldout_success_ci"][0]))
            hi.append(100 * (r["heldout_success_ci"][1] - r["heldout_success"]))
        ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=4, label=name)
    if args.blind:
        r = json.loads(args.blind.read_text())
        low, high = (100 * v for v in r["blind_success_ci"])
        ax.axhspan(low, high, color="grey", alpha=0.25,
                   label=f"best blind walker ({r['blind_walker']}), 95 %")
    ax.set_xlabel("frames (thousands): expert, + each DAgger round, + PPO env steps")
    ax.set_ylabel("success (%), 95 % Wilson interval")
    ax.set_title(args.title)
    ax.set_ylim(0, None)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
