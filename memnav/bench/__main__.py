"""Entry point: ``python -m memnav.bench
{render,env,reach,train,attention,augment,scan,profile,gpu} [options]``."""

from __future__ import annotations

import argparse
import sys

from memnav.cli_errors import one_line_errors


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m memnav.bench")
    sub = p.add_subparsers(dest="which", required=True)
    r = sub.add_parser("render", help="panorama rendering vs a bare mujoco.Renderer floor")
    r.add_argument("--json", default="runs/bench/render.json", help="where to write results")
    r.add_argument("--seed", type=int, default=3, help="house seed (the default house)")
    r.add_argument("--large-seed", type=int, default=5,
                   help="a large house (seed 5: nine rooms), timed alternating with --seed")
    r.add_argument("--rounds", type=int, default=5, help="alternating ours/floor rounds")
    r.add_argument("--seconds", type=float, default=1.0, help="seconds per round")
    r.add_argument("--workers", type=int, nargs="*", default=[1, 2],
                   help="process counts for the multi-process figures")
    r.add_argument("--views", type=int, default=4)
    r.add_argument("--size", type=int, default=128, help="pixels per view side")
    r.add_argument("--peer", choices=["miniworld"], default=None,
                   help="also time a peer simulator, alternating (Miniworld's FourRooms)")
    r.add_argument("--tiny", action="store_true",
                   help="a quick check: 1 round of 0.2 s, one worker, 32^2 views")
    e = sub.add_parser("env", help="ImageNav-v0 steps/s vs rendering alone")
    e.add_argument("--json", default="runs/bench/env.json", help="where to write results")
    e.add_argument("--seed", type=int, default=3, help="house seed")
    e.add_argument("--rounds", type=int, default=5, help="alternating env/render rounds")
    e.add_argument("--seconds", type=float, default=1.0, help="seconds per round")
    e.add_argument("--num-envs", type=int, default=2, help="vector env workers")
    e.add_argument("--episodes", type=int, default=9000, help="episodes generated for timing")
    e.add_argument("--views", type=int, default=4)
    e.add_argument("--size", type=int, default=128, help="pixels per view side")
    t = sub.add_parser("reach", help="stage 1 training pairs/s (model only)")
    t.add_argument("--json", default="runs/bench/reach.json", help="where to write results")
    t.add_argument("--configs", nargs="+", default=["cpu", "paper"], choices=["cpu", "paper"])
    t.add_argument("--device", default="auto", help="auto, cpu or cuda")
    t.add_argument("--seconds", type=float, default=5.0)
    t.add_argument("--batch", type=int, default=None, help="override the config's batch")
    at = sub.add_parser("attention", help="memory attention on an imitation batch, "
                                          "fwd + bwd, vs nn.MultiheadAttention")
    at.add_argument("--json", default="runs/bench/attention.json", help="where to write results")
    at.add_argument("--steps", type=int, default=3200, help="queries: T x B steps of a batch")
    at.add_argument("--slots", type=int, default=20, help="memory slots per step")
    at.add_argument("--distinct", type=int, default=1300, help="distinct slots in the batch")
    at.add_argument("--rounds", type=int, default=3, help="alternating rounds (best kept)")
    au = sub.add_parser("augment", help="per-view augmentation views/s vs kornia's "
                                        "ColorJitter")
    au.add_argument("--json", default="runs/bench/augment.json", help="where to write results")
    au.add_argument("--views", type=int, default=3200, help="views in the batch")
    au.add_argument("--size", type=int, default=64, help="pixels per view side")
    au.add_argument("--rounds", type=int, default=3, help="alternating rounds (best kept)")
    tr = sub.add_parser("train", help="stage 2 (PPO) env steps/s and time shares")
    tr.add_argument("--json", default="runs/bench/train.json", help="where to write results")
    tr.add_argument("--config", nargs="+", default=None,
                    help="one PPO config (files composed in order, like --config A --config "
                         "B); default: every CPU config (variants, frozen encoder, expert)")
    tr.add_argument("--only", nargs="+", default=None,
                    choices=["rl_baseline", "data_aug", "ep_memory", "lt_memory",
                             "frozen_encoder", "data_aug_frozen", "data_aug_replay", "expert"],
                    help="these CPU configs only")
    tr.add_argument("--tiny", action="store_true", help="toy sizes (testing the command)")
    tr.add_argument("--env-groups", type=int, default=None,
                    help="override workers.env_groups (1: the sequential sampler)")
    tr.add_argument("--policy-lag", type=int, nargs="+", default=None, choices=[0, 1],
                    help="measure each config at these ppo.policy_lag values (1: the next "
                         "rollout collected during the update), side by side")
    tr.add_argument("--grid", action="store_true",
                    help="measure the sampler settings (torch threads x LP_NUM_THREADS x env "
                         "groups; the expert: x workers) for the --only configs (default "
                         "ep_memory) and report the best")
    tr.add_argument("--reachability-checkpoint", default=None,
                    help="stage-1 checkpoint (memory variants)")
    tr.add_argument("--updates", type=int, default=5, help="timed updates (after a warm-up one)")
    tr.add_argument("--seconds", type=float, default=10.0, help="seconds per env-only floor run")
    tr.add_argument("--device", default="auto", help="auto, cpu or cuda")
    sc = sub.add_parser("scan", help="a large textured mesh scene: load costs, panoramas/s")
    sc.add_argument("--json", default="runs/bench/scan.json", help="where to write results")
    sc.add_argument("--faces", type=int, default=1_000_000, help="triangles of the scan")
    sc.add_argument("--rounds", type=int, default=3, help="alternating ours/floor rounds")
    sc.add_argument("--seconds", type=float, default=2.0, help="seconds per round")
    sc.add_argument("--views", type=int, default=4)
    sc.add_argument("--size", type=int, default=128, help="pixels per view side")
    pr = sub.add_parser("profile", help="where the time goes (py-spy over every process)")
    pr.add_argument("what", choices=["train", "expert"])
    pr.add_argument("--json", default=None, help="where to write results "
                    "(default runs/bench/profile_<what>.json)")
    pr.add_argument("--config", nargs="+",
                    default=["configs/ppo/cpu.yaml", "configs/ppo/variants/ep_memory.yaml"],
                    help="train: PPO config files, composed in order")
    pr.add_argument("--updates", type=int, default=4, help="train: PPO updates")
    pr.add_argument("--reachability-checkpoint", default=None,
                    help="train: stage-1 checkpoint (default: an untrained one)")
    pr.add_argument("--episodes", type=int, default=48, help="expert: episodes")
    pr.add_argument("--scenes", type=int, default=24, help="expert: train houses")
    pr.add_argument("--rate", type=int, default=50, help="samples per second")
    pr.add_argument("--no-cull", action="store_true", help="render without culling")
    g = sub.add_parser("gpu", help="all GPU figures in one run (< 8 minutes)")
    g.add_argument("--out", default="runs/bench/gpu", help="directory for every result")
    g.add_argument("--budget", type=float, default=530.0, help="seconds for all steps")
    steps = ["render", "env", "reach", "train", "train_sequential", "train_lagged", "fit"]
    g.add_argument("--only", nargs="+", default=steps, choices=steps)
    g.add_argument("--tiny", action="store_true", help="toy sizes (testing the script)")
    g.add_argument("--allow-cpu", action="store_true", help="run without a GPU")
    args = p.parse_args(argv)
    # mujoco.Renderer (the render floor) fixes its GL backend when mujoco is first imported:
    # choose the backend before anything imports mujoco.
    from memnav.envs import gl

    gl.select_backend()
    if args.which == "render":
        from memnav.bench import render

        if args.tiny:
            args.rounds, args.seconds, args.workers, args.size = 1, 0.2, [1], 32
        render.run(args)
    elif args.which == "env":
        from memnav.bench import env

        env.run(args)
    elif args.which == "attention":
        from memnav.bench import attention

        attention.run(args)
    elif args.which == "augment":
        from memnav.bench import augment

        augment.run(args)
    elif args.which == "gpu":
        from memnav.bench import gpu

        gpu.run(args)
    elif args.which == "scan":
        from memnav.bench import scan

        scan.run(args)
    elif args.which == "profile":
        from memnav.bench import profile

        args.json = args.json or f"runs/bench/profile_{args.what}.json"
        profile.run(args)
    elif args.which == "reach":
        from memnav.bench import reach

        reach.run(args)
    else:
        from memnav.bench import train

        train.run(args)


if __name__ == "__main__":
    main(sys.argv[1:])
