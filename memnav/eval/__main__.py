"""``python -m memnav.eval {run,baselines,table,failures,paired,pool,report,pictures,video,blind,
  curve,learning,stop-rule,oracle}``.

* ``run``: one agent (``policy:CKPT``, ``sptm``, ``forward``, ``random``, ``oracle``,
  ``blind``, ``bearing``) on a protocol's episodes (``--protocol test400``:
  ``configs/eval/``), ``--workers N`` processes over whole houses, pooled; the entry point
  the recipes use (``memnav.eval.run``). ``episodes.json`` (with its provenance),
  ``table.md`` and ``summary.json`` under ``--out``.
* ``baselines``: random, forward-only, oracle and SPTM on a split's episodes (the same
  harness and episodes as ``python -m memnav.lit test``); per-method ``episodes.json``,
  ``table.md`` and ``summary.json`` under ``--out``. ``--methods bearing
  --bearing-checkpoint NET.pt`` adds the walker steered by a goal-bearing network (not in
  the paper; ``memnav.eval.agents.BearingAgent``). ``--shard I --num-shards N`` runs the
  I-th of N groups of whole houses (one process per core), the same episodes as one process.
* ``table``: one paper-style table from several ``episodes.json`` (``NAME=PATH``).
* ``failures``: how the episodes of those files fail, per bin (``memnav.eval.failures``).
* ``paired``: two methods episode by episode, per training seed (``METHOD@SEED=PATH``): the
  episodes only one of them succeeded on, and McNemar's exact test (``memnav.eval.paired``).
* ``pool``: one run's test shards as one small file of per-episode scalars (no trajectories
  or memory positions; a trajectory's closest approach to the goal is kept) that ``table``,
  ``failures`` and ``paired`` read: a run's results kept in the repository outlive its
  ``runs/`` folder, so later seeds can be paired with it.
* ``report``: the results tables of ``docs/results.md`` and ``README.md``, built from the
  kept episodes files that ``docs/episodes/registry.yaml`` names (``memnav.eval.report``);
  ``--check`` fails where a doc differs.
* ``pictures``: best/worst trajectories and memory positions from an ``episodes.json``.
* ``video``: an mp4 of one episode of a trained policy (or a baseline).
* ``blind``: the best blind walkers (random / forward-only, frequencies tuned on the same
  episodes): the level a policy must beat to show it uses vision (``memnav.eval.blind``).
* ``curve``: a PPO run's learning curve (its ``metrics.csv``) against those levels.
* ``learning``: val success against env steps through a run's imitation rounds and its
  fine-tuning, one line per ``--run LABEL STAGE_DIR...`` (``memnav.eval.learning_curve``).
* ``stop-rule``: a run's episodes as they would end with a STOP wherever a goal-bearing
  network predicts the goal within ``--threshold`` metres, or a near-goal detector's
  probability is above ``--threshold``, for several thresholds at once, replayed from the
  stored trajectories (``memnav.eval.stop_rule``; not in the paper).
* ``oracle``: the shortest-path follower on freshly sampled episodes of the first training
  houses; ``{"success", "spl", "soft_spl", "num_episodes", "episodes", "seconds"}`` to
  ``--json`` (``memnav.eval.oracle_run``).

A bad input ends in one ``error:`` line and exit status 2 (``memnav.cli_errors``;
``MEMNAV_DEBUG=1`` or ``--debug``: the traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from memnav.atomic import write_json_atomic
from memnav.cli_errors import one_line_errors

BASELINES = ("random", "forward", "oracle", "sptm")
METHODS = BASELINES + ("bearing",)
"""What ``baselines`` runs: the paper's baselines (by default) and the bearing walker."""


def _env_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", default="test", choices=["train", "val", "test"])
    p.add_argument("--scenes", type=int, default=None, help="first N houses of the split")
    p.add_argument("--source", nargs="+", default=None,
                   help="scenes instead of the split: ids, files, directories, procedural:A-B")
    p.add_argument("--episodes-per-scene", type=int, default=20)
    p.add_argument("--difficulties", nargs="+", default=["easy", "medium", "hard", "extra"])
    p.add_argument("--views", type=int, default=4)
    p.add_argument("--size", type=int, default=64, help="pixels per view side")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=500, help="episode step limit")
    p.add_argument("--no-sliding", action="store_true",
                   help="blocked moves do not slide (Habitat's allow_sliding=False)")


def _agent_args(p: argparse.ArgumentParser) -> None:
    """How the baselines act (``memnav.eval.run.AgentOptions``): ``run`` and ``baselines``."""
    p.add_argument("--forward-steps", type=int, default=10, help="forward: steps before STOP")
    p.add_argument("--reachability-checkpoint", default=None, help="sptm: a stage-1 checkpoint")
    p.add_argument("--sptm-explore-steps", type=int, default=2000, help="paper: 10000")
    p.add_argument("--sptm-subsample", type=int, default=5, help="paper: 1")
    p.add_argument("--bearing-checkpoint", default=None,
                   help="bearing: a bearing or perception checkpoint")
    p.add_argument("--bearing-stop-distance", type=float, default=1.0,
                   help="bearing: STOP under this predicted distance (m)")
    p.add_argument("--bearing-turn-threshold", type=float, default=15.0,
                   help="bearing: turn, not walk, beyond this predicted bearing (degrees)")
    p.add_argument("--veto-detector", default=None,
                   help="policy: a near-goal detector checkpoint; a STOP where its probability "
                   "is under --veto-below is refused (the policy's next most likely action)")
    p.add_argument("--veto-below", type=float, default=0.9,
                   help="policy, with --veto-detector: refuse a STOP under this probability")


def _env_config(args, render: bool = True):
    from memnav.envs.render import CameraConfig
    from memnav.eval.harness import eval_config

    cam = CameraConfig(views=args.views, height=args.size, width=args.size)
    return eval_config(args.split, args.scenes, args.episodes_per_scene, tuple(args.difficulties),
                       cam, max_steps=args.max_steps, render_observations=render,
                       source=args.source, allow_sliding=not args.no_sliding)


def _env(args, render: bool = True):
    from memnav.envs.imagenav import ImageNavEnv

    return ImageNavEnv(_env_config(args, render))


def _agent(name: str, args):
    from memnav.eval.protocol import Protocol
    from memnav.eval.run import _baseline

    return _baseline(name, _options(args), Protocol("cli", args.split, 1, 1, seed=args.seed),
                     Path(args.out))


def _options(args):
    from memnav.eval.run import AgentOptions

    return AgentOptions(**{k: getattr(args, k) for k in AgentOptions.__dataclass_fields__
                           if hasattr(args, k)})


def run(args) -> Path:
    from memnav.eval.protocol import load_protocol
    from memnav.eval.run import run as run_protocol, run_shard

    protocol = load_protocol(args.protocol)
    try:
        extra = json.loads(args.provenance)
        assert isinstance(extra, dict)
    except (ValueError, AssertionError) as e:
        raise SystemExit(f"--provenance {args.provenance!r}: expected a JSON object") from e
    if args.num_shards > 1:
        path = run_shard(args.agent, protocol, args.out, _options(args), args.shard,
                         args.num_shards, extra, args.device)
    else:
        path = run_protocol(args.agent, protocol, args.out, _options(args), args.workers, extra,
                            args.device)
    print((Path(args.out) / "table.md").read_text())
    print(f"{path}: {protocol.name}, {args.agent}")
    return path


def baselines(args) -> dict:
    from memnav.eval.harness import run_episodes, shard_range
    from memnav.eval.metrics import aggregate, as_json
    from memnav.eval.table import markdown

    out = Path(args.out)
    tables, summary = {}, {}
    shard = {"shard": [args.shard, args.num_shards]} if args.num_shards > 1 else {}
    config = _env_config(args)  # every method runs the same episodes
    try:
        part = shard_range(len(config.scenes), config.episodes_per_scene, args.shard,
                           args.num_shards)
    except ValueError as e:
        raise SystemExit(f"--shard/--num-shards: {e}") from e
    for name in args.methods:
        env = _env(args, render=name in ("sptm", "bearing"))  # the others never look
        try:
            results = run_episodes(_agent(name, args), env, len(part), seed=args.seed,
                                   first=part.start)
        finally:
            env.close()
        n = len(results)
        write_json_atomic(out / name / "episodes.json", {"split": args.split, "method": name,
                                                         **shard, "episodes": results})
        tables[name] = aggregate(results)
        summary[name] = as_json(tables[name])
        print(f"{name}: success {tables[name]['overall']['success'].mean:.3f}, "
              f"SPL {tables[name]['overall']['spl'].mean:.3f} ({n} episodes)")
    text = markdown(tables)
    (out / "table.md").write_text(text)
    write_json_atomic(out / "summary.json", {"split": args.split, "results": summary,
                                             "args": vars(args)})
    print(text)
    return summary


def _load_run(path: str) -> dict:
    """An ``episodes.json`` whole (its ``episodes``, and ``method``/``split`` where written)."""
    try:
        run = json.loads(Path(path).read_text())
        run["episodes"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{path}: expected an episodes.json written by memnav ({e})")
    return run


def _load_episodes(path: str) -> list[dict]:
    return _load_run(path)["episodes"]


def _pooled(items: list[str], splits: set | None = None) -> dict[str, list[dict]]:
    """``NAME=PATH`` items as episodes per name: a name given twice pools its files (training
    seeds, evaluation shards); the split each file names is added to ``splits`` if given."""
    pooled: dict[str, list[dict]] = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"--episodes {item!r}: expected NAME=PATH")
        run = _load_run(path)
        pooled.setdefault(name, []).extend(run["episodes"])
        if splits is not None:
            splits.add(run.get("split"))
    return pooled


def _one_split(splits: set, flag: str) -> str:
    """The one split every file names (the houses to re-render their poses in)."""
    if len(splits) != 1 or None in splits:
        raise SystemExit(f"{flag}: expected one split written in every file, got {splits}")
    return next(iter(splits))


def _replay_env(split: str, views: int, size: int):
    """The split's houses seen through the agent's camera, to re-render stored poses (the
    rows name their episodes)."""
    from memnav.envs.imagenav import ImageNavEnv
    from memnav.envs.render import CameraConfig
    from memnav.eval.harness import eval_config

    return ImageNavEnv(eval_config(split, camera=CameraConfig(views=views, height=size,
                                                              width=size)))


def _near_goal_detector(path: str, views: int, size: int, split: str):
    """A near-goal detector (``--detector-checkpoint``) checked against the agent's camera
    and the split's success radius."""
    from memnav.eval.harness import eval_config
    from memnav.models.near_goal import check_detector, load_near_goal_net

    net = load_near_goal_net(path)
    check_detector(net, views, size, eval_config(split).success_distance,
                   "--detector-checkpoint")
    return net


def _write(text: str, out: str | None) -> str:
    if out:
        Path(out).write_text(text)
    print(text)
    return text


def table(args) -> str:
    from memnav.eval.metrics import aggregate
    from memnav.eval.table import markdown

    pooled = _pooled(args.episodes)
    return _write(markdown({name: aggregate(eps) for name, eps in pooled.items()}), args.out)


def failures(args) -> str:
    from memnav.eval.failures import failure_modes, failures_markdown

    splits: set = set()
    pooled = _pooled(args.episodes, splits)
    scores = {name: None for name in pooled}
    if args.detector_checkpoint:  # the detector at each STOP pose, re-rendered
        from memnav.eval.stop_rule import stop_scores

        split = _one_split(splits, "--detector-checkpoint")
        net = _near_goal_detector(args.detector_checkpoint, args.views, args.size, split)
        env = _replay_env(split, args.views, args.size)
        try:
            scores = {name: stop_scores(env, net, eps) for name, eps in pooled.items()}
        finally:
            env.close()
    return _write(failures_markdown({name: failure_modes(eps, args.near, scores[name])
                                     for name, eps in pooled.items()}), args.out)


def paired(args) -> str:
    from memnav.eval.paired import compare, paired_markdown

    runs: dict[str, dict[str, list[dict]]] = {args.a: {}, args.b: {}}
    for name, episodes in _pooled(args.episodes).items():
        method, _, seed = name.partition("@")
        if method not in runs:
            raise SystemExit(f"--episodes {name}=...: method {method!r} is neither --a {args.a!r} "
                             f"nor --b {args.b!r}")
        runs[method][seed or "0"] = episodes
    result = compare(runs[args.a], runs[args.b])  # a ValueError names what does not pair
    if args.json:
        write_json_atomic(Path(args.json), {"a": args.a, "b": args.b, "seeds": result})
    return _write(paired_markdown(result, args.a, args.b), args.out)


def pool(args) -> Path:
    """The shards' episodes, each once, in one file: every scalar, the start and goal, and the
    trajectory's closest approach to the goal instead of the trajectory (and no memories)."""
    from memnav.eval.failures import closest_approach

    rows: list[dict] = []
    seen: dict[str, str] = {}
    provenances: list = []
    method = split = None
    for path in args.episodes:
        run = _load_run(path)
        if method is not None and (run.get("method"), run.get("split")) != (method, split):
            raise SystemExit(f"{path}: method {run.get('method')!r} on split {run.get('split')!r},"
                             f" but {args.episodes[0]} has {method!r} on {split!r}")
        method, split = run.get("method"), run.get("split")
        if run.get("provenance") not in provenances:
            provenances.append(run.get("provenance"))
        for e in run["episodes"]:
            if e["episode_id"] in seen:
                raise SystemExit(f"{path}: episode {e['episode_id']} is also in "
                                 f"{seen[e['episode_id']]}: pool shards, not repeats")
            seen[e["episode_id"]] = path
            row = {k: v for k, v in e.items()
                   if k in ("start", "goal") or not isinstance(v, (list, dict))}
            if "trajectory" in e:  # what `failures` reads of it
                row["closest_approach"] = closest_approach(e)
                row["end_pose"] = list(e["trajectory"][-1])
            rows.append(row)
    from memnav.eval.episodes_file import write_episodes

    header = {"split": split, "method": method}
    if len(provenances) == 1 and provenances[0]:  # one run (or its shards): keep what it says
        header["provenance"] = provenances[0]
    out = write_episodes(args.out, header, rows)
    print(f"{out}: {len(rows)} episodes of {len(args.episodes)} file(s)")
    return out


def pictures(args) -> None:
    from memnav.eval.pictures import best_and_worst, memory_over_episodes

    results = _load_episodes(args.episodes)
    out = Path(args.out)
    print(best_and_worst(results, out / "trajectories.png", args.scene))
    print(memory_over_episodes(results, out / "memory.png", args.scene))


def video(args) -> None:
    from memnav.eval.harness import run_episode
    from memnav.eval.video import EpisodeVideo

    if args.ckpt:
        from memnav.eval.agents import PolicyAgent
        from memnav.models.agent import MemoryAgent

        trained = MemoryAgent.from_checkpoint(args.ckpt)
        args.views, args.size = trained.config.views, trained.config.size
        agent = PolicyAgent(trained, greedy=not args.sample, seed=args.seed)
    else:
        agent = _agent(args.method, args)
    env = _env(args)
    try:
        obs, info = env.reset(seed=args.seed)
        for _ in range(args.episode):
            obs, info = env.reset()
        rec = EpisodeVideo(Path(args.out), fps=args.fps)
        row = run_episode(agent, env, obs, info, on_step=rec)
        rec.write()
    finally:
        env.close()
    print(f"{args.out}: {len(rec.frames)} frames, success {row['success']}, SPL {row['spl']:.2f}")


def heldout(args) -> dict:
    from memnav.eval.heldout import describe, heldout_check
    from memnav.eval.protocol import load_protocol
    from memnav.models.agent import MemoryAgent

    p = load_protocol(args.protocol)
    check = heldout_check(MemoryAgent.from_checkpoint(args.ckpt), p.scenes, p.episodes_per_scene,
                          p.difficulties, p.max_steps, p.seed, p.split, greedy=not args.sample,
                          pictures=args.pictures)
    check.update(checkpoint=str(args.ckpt), protocol=p.name)
    write_json_atomic(Path(args.out), check)
    print(describe(check))
    return check


def blind(args) -> list[dict]:
    from memnav.eval.blind import blind_references

    env = _env(args, render=False)
    cfg, n = env.config, len(env.config.scenes) * env.config.episodes_per_scene
    env.close()
    rows = blind_references(cfg, n, seed=args.seed)
    write_json_atomic(Path(args.out), {"args": vars(args), "best": rows[0], "walkers": rows})
    print(f"{'walker':38s} {'success':>8s} {'SPL':>6s} {'length':>7s}  ({n} episodes)")
    for r in rows:
        print(f"{r['walker']:38s} {r['success']:8.3f} {r['spl']:6.3f} {r['episode_length']:7.1f}")
    return rows


def scaling(args) -> str:
    from memnav.eval import scaling as sc

    runs = {}
    for name, episodes in _pooled(args.episodes).items():
        try:
            runs[float(name.replace(",", "").replace("_", ""))] = episodes
        except ValueError:
            raise SystemExit(f"--episodes {name}=...: the name is the data size, a number "
                             "(e.g. 1200=val1200/episodes.json)") from None
    points = sc.scaling_points(runs)
    sc.plot(points, args.out, args.x_label, args.title)
    if args.json:
        sc.write_json(points, args.json)
    return _write(sc.markdown(points, args.x_label), args.markdown)


def curve(args) -> None:
    from memnav.eval.curve import blind_levels, plot_curve

    levels = blind_levels(args.blind) if args.blind else {}
    for item in args.level or []:
        name, sep, value = item.rpartition("=")
        if not sep:
            raise SystemExit(f"--level {item!r}: expected NAME=VALUE")
        levels[name] = float(value)
    runs: dict[str, list[str]] = {}  # a name given twice: its runs share a colour (e.g. seeds)
    for item in args.metrics:
        name, sep, path = item.partition("=")
        if not sep or Path(item).exists():  # a bare path (which may itself hold '=')
            name, path = "PPO, rolling success (last 100 episodes)", item
        runs.setdefault(name, []).append(path)
    print(plot_curve(runs, args.out, levels, args.title))


def learning(args) -> None:
    from memnav.eval.learning_curve import plot_learning_curves

    runs: dict[str, list[str]] = {}
    for label, *paths in args.run:
        if not paths:
            raise SystemExit(f"--run {label!r}: expected a label and the run's stage "
                             "directories in order (imitation, then fine-tuning)")
        if label in runs:
            raise SystemExit(f"--run {label!r}: given twice")
        runs[label] = paths
    print(plot_learning_curves(runs, args.out, args.title))


def oracle(args) -> dict:
    from memnav.eval.oracle_run import oracle_result

    result = oracle_result(args.num_episodes, args.scenes, tuple(args.difficulties), args.seed,
                           args.render)
    write_json_atomic(args.json, result)
    print(f"oracle over {result['num_episodes']} episodes: success {result['success']:.3f}, "
          f"SPL {result['spl']:.3f}, SoftSPL {result['soft_spl']:.3f} "
          f"({result['seconds']:.0f} s) -> {args.json}")
    return result


def stop_rule(args) -> dict:
    """Replays ``--episodes`` under the STOP rule for every ``--threshold``; prints and writes
    the tables, the per-threshold episodes (``--save``) and the per-pose scores (``--json``)."""
    import numpy as np

    from memnav.eval.metrics import aggregate, as_json
    from memnav.eval.stop_rule import as_signal, fired, replay
    from memnav.eval.table import markdown

    runs = [_load_run(p) for p in args.episodes]
    split = _one_split({r.get("split") for r in runs}, "--episodes")
    rows = [e for r in runs for e in r["episodes"]]
    method = runs[0].get("method", "agent")
    if args.detector_checkpoint:
        net, prefix = _near_goal_detector(args.detector_checkpoint, args.views, args.size,
                                          split), "above"
    else:
        from memnav.models.bearing import load_bearing_net
        net, prefix = load_bearing_net(args.bearing_checkpoint), "below"
    signal = as_signal(net)
    env = _replay_env(split, args.views, args.size)
    try:
        replayed = replay(env, signal, rows, progress=lambda i, n: print(
            f"\r{i}/{n} episodes replayed", end="", file=sys.stderr, flush=True))
    finally:
        env.close()
    print(file=sys.stderr)
    results, extra = {method: aggregate(rows)}, ["| Method | fired | easy + medium + hard |",
                                                 "|---|---|---|"]
    cuts = {b: [r.cut(b) for r in replayed] for b in args.threshold}
    for b, cut in cuts.items():
        name = f"{method} + {signal.describe(b)}"
        results[name] = aggregate(cut)
        emh = [c["success"] for c in cut if c["difficulty"] != "extra"]
        extra.append(f"| {name} | {100 * fired(replayed, b):.1f} % | "
                     f"{100 * np.mean(emh):.1f} % ({sum(emh)} of {len(emh)}) |")
        if args.save:
            write_json_atomic(Path(args.save) / f"{prefix}_{b:g}.json",
                              {"split": split, "method": name, "stop_rule": b,
                               "episodes": cut})
    text = markdown(results) + "\n" + "\n".join(extra) + "\n"
    _write(text, args.out)
    out = {"split": split, "method": method,
           "bearing_checkpoint": args.bearing_checkpoint,
           "detector_checkpoint": args.detector_checkpoint,
           "results": {k: as_json(v) for k, v in results.items()},
           "episodes": [{"episode_id": r.row["episode_id"], "difficulty": r.row["difficulty"],
                         "predicted": r.predicted.round(4).tolist(),
                         "true": r.true.round(4).tolist()} for r in replayed]}
    if args.json:
        write_json_atomic(Path(args.json), out)
    return out


def report(args) -> None:
    from memnav.eval.report import report as build_report

    problems, written = build_report(args.root, check=args.check)
    if problems:
        raise SystemExit("report" + (" --check" if args.check else "") + ":\n  " +
                         "\n  ".join(problems) + ("\n(run `python -m memnav.eval report` and "
                                                  "commit the docs it writes)" if args.check else ""))
    print("\n".join(f"wrote {f}" for f in written) if written else "the docs are up to date")


def parser() -> argparse.ArgumentParser:
    """Every subcommand's options (the report's tests parse the commands it shows)."""
    p = argparse.ArgumentParser(prog="python -m memnav.eval", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="which", required=True)
    r = sub.add_parser("run", help="an agent on a protocol's episodes (the evaluation entry point)")
    r.add_argument("--agent", required=True,
                   help="policy:CKPT | sptm | forward | random | oracle | blind | bearing")
    r.add_argument("--protocol", required=True, help="a name in configs/eval/ or a path")
    r.add_argument("--out", required=True, help="folder: episodes.json, table.md, summary.json")
    r.add_argument("--workers", type=int, default=1,
                   help="processes over whole houses (one per core), pooled")
    r.add_argument("--shard", type=int, default=0, help="run this shard only (0 .. N - 1)")
    r.add_argument("--num-shards", type=int, default=1, help="N (with --shard)")
    r.add_argument("--device", default="cpu", help="where a policy runs (cpu, cuda)")
    r.add_argument("--provenance", default="{}",
                   help="a JSON object added to the episodes file's provenance header")
    r.add_argument("--views", type=int, default=4, help="baselines: views per panorama")
    r.add_argument("--size", type=int, default=64, help="baselines: pixels per view side")
    r.add_argument("--sample", action="store_true", help="a policy samples its actions")
    _agent_args(r)
    r.add_argument("--workdir", default=None, help="sptm: its walks' cache (default: --out)")
    b = sub.add_parser("baselines", help="random / forward / oracle / SPTM on a split")
    _env_args(b)
    b.add_argument("--methods", nargs="+", default=list(BASELINES), choices=METHODS)
    b.add_argument("--out", default="runs/eval/baselines")
    _agent_args(b)
    b.add_argument("--shard", type=int, default=0,
                   help="run this shard's houses only (0 .. --num-shards - 1)")
    b.add_argument("--num-shards", type=int, default=1,
                   help="split the houses into this many contiguous shards, e.g. one process "
                        "per core; `table` pools the shards' episodes.json into the whole set")
    t = sub.add_parser("table", help="one table from several episodes.json")
    t.add_argument("--episodes", nargs="+", required=True, metavar="NAME=PATH",
                   help="one row per NAME; a NAME given more than once pools its files' "
                        "episodes (e.g. training seeds; the intervals then treat repeats of "
                        "one test episode as independent)")
    t.add_argument("--out", default=None, help="also write the markdown here")
    f = sub.add_parser("failures", help="how episodes fail, per bin: STOP short or step limit")
    f.add_argument("--episodes", nargs="+", required=True, metavar="NAME=PATH",
                   help="as for `table`: a NAME given more than once pools its files")
    f.add_argument("--near", type=float, default=1.0,
                   help="'passed near': a failure came this close (m, straight line)")
    f.add_argument("--detector-checkpoint", default=None,
                   help="a near-goal detector (a near-goal stage checkpoint): also its median "
                   "probability at the short and the successful STOP poses, re-rendered")
    f.add_argument("--views", type=int, default=4, help="as the agent saw them")
    f.add_argument("--size", type=int, default=64, help="pixels per view side, as the agent's")
    f.add_argument("--out", default=None, help="also write the markdown here")
    pa = sub.add_parser("paired", help="two methods episode by episode, per training seed")
    pa.add_argument("--a", required=True, help="method A's name in --episodes")
    pa.add_argument("--b", required=True, help="method B's name in --episodes")
    pa.add_argument("--episodes", nargs="+", required=True, metavar="METHOD@SEED=PATH",
                    help="a METHOD@SEED given more than once pools its files (test shards); "
                         "seed k of A is paired with seed k of B (no @SEED: seed 0)")
    pa.add_argument("--out", default=None, help="also write the markdown here")
    pa.add_argument("--json", default=None, help="also write the counts here")
    po = sub.add_parser("pool", help="a run's test shards as one small file to keep")
    po.add_argument("--episodes", nargs="+", required=True, metavar="PATH",
                    help="the shards' episodes.json (one method, one split, no repeats)")
    po.add_argument("--out", required=True, help="the pooled file")
    pi = sub.add_parser("pictures", help="trajectory and memory pictures")
    pi.add_argument("--episodes", required=True, help="an episodes.json")
    pi.add_argument("--out", required=True, help="directory")
    pi.add_argument("--scene", default=None, help="scene id (default: the busiest)")
    v = sub.add_parser("video", help="an mp4 of one episode")
    _env_args(v)
    v.add_argument("--ckpt", default=None, help="a PPO checkpoint (else --method)")
    v.add_argument("--method", default="oracle", choices=BASELINES)
    v.add_argument("--forward-steps", type=int, default=10)
    v.add_argument("--reachability-checkpoint", default=None)
    v.add_argument("--sptm-explore-steps", type=int, default=2000)
    v.add_argument("--sptm-subsample", type=int, default=5)
    v.add_argument("--episode", type=int, default=0, help="index in the split's stream")
    v.add_argument("--sample", action="store_true", help="sample actions instead of argmax")
    v.add_argument("--fps", type=int, default=10)
    v.add_argument("--out", default="runs/eval/episode.mp4")
    bl = sub.add_parser("blind", help="best blind walkers on the same episodes")
    _env_args(bl)
    bl.add_argument("--out", default="runs/eval/blind.json")
    h = sub.add_parser("heldout", help="a policy against the best blind walker (the main job's check)")
    h.add_argument("--ckpt", required=True, help="a stage-2 (PPO or imitation) checkpoint")
    h.add_argument("--protocol", required=True, help="a name in configs/eval/ or a path")
    h.add_argument("--sample", action="store_true", help="sample actions instead of argmax")
    h.add_argument("--out", required=True, help="the check's JSON")
    h.add_argument("--pictures", default=None, help="a folder for its pictures")
    sc = sub.add_parser("scaling", help="success against the training data's size (a PNG)")
    sc.add_argument("--episodes", nargs="+", required=True, metavar="SIZE=PATH",
                    help="one point per SIZE (a number: episodes, frames...); a SIZE given "
                         "more than once pools its files (shards, seeds)")
    sc.add_argument("--x-label", default="expert episodes")
    sc.add_argument("--title", default="")
    sc.add_argument("--out", required=True, help="the PNG")
    sc.add_argument("--json", default=None, help="also the points as JSON")
    sc.add_argument("--markdown", default=None, help="also the table as markdown")
    c = sub.add_parser("curve", help="a PPO run's learning curve against reference levels")
    c.add_argument("--metrics", required=True, nargs="+", metavar="[NAME=]PATH",
                   help="runs' metrics.csv (CSVLogger); NAME= labels each curve, and the "
                        "runs of a NAME given more than once (seeds) share its colour, as do "
                        "bare paths")
    c.add_argument("--blind", default=None, help="a `blind` JSON: its best walker and uniform")
    c.add_argument("--level", action="append", metavar="NAME=VALUE", help="another line")
    c.add_argument("--title", default="success on training houses")
    c.add_argument("--out", required=True)
    lc = sub.add_parser("learning", help="val success against env steps through imitation "
                        "and fine-tuning (the stages' summary.json)")
    lc.add_argument("--run", action="append", nargs="+", required=True,
                    metavar="LABEL_OR_PATH", help="a label, then the run's stages in order: "
                    "run or recipe-stage directories (or their summary.json)")
    lc.add_argument("--title", default="success on val houses")
    lc.add_argument("--out", required=True, help="the PNG (the points also as .json beside it)")
    sr = sub.add_parser("stop-rule", help="a run's episodes with a STOP where a goal-bearing "
                        "network or a near-goal detector says the goal is near, replayed")
    sr.add_argument("--episodes", nargs="+", required=True, metavar="PATH",
                    help="episodes.json files with trajectories (one split; shards pool)")
    which = sr.add_mutually_exclusive_group(required=True)
    which.add_argument("--bearing-checkpoint", default=None,
                       help="the goal-bearing network (a bearing stage checkpoint or its file): "
                       "STOP where its predicted distance is under a threshold (m)")
    which.add_argument("--detector-checkpoint", default=None,
                       help="the near-goal detector (a near-goal stage checkpoint): STOP where "
                       "its probability of 'within the radius' is above a threshold")
    sr.add_argument("--threshold", "--below", dest="threshold", nargs="+", type=float,
                    required=True, help="thresholds: metres for --bearing-checkpoint, "
                    "probabilities for --detector-checkpoint")
    sr.add_argument("--views", type=int, default=4, help="as the agent saw them")
    sr.add_argument("--size", type=int, default=64, help="pixels per view side, as the agent's")
    sr.add_argument("--out", default=None, help="also write the markdown here")
    sr.add_argument("--save", default=None,
                    help="directory: one episodes.json per threshold (below_<m>.json, "
                    "above_<p>.json)")
    sr.add_argument("--json", default=None,
                    help="the tables and every pose's score and true distance")
    o = sub.add_parser("oracle", help="the shortest-path follower on fresh training episodes")
    o.add_argument("--num-episodes", type=int, default=200)
    o.add_argument("--scenes", type=int, default=4, help="number of train houses used")
    o.add_argument("--difficulties", nargs="+", default=["easy", "medium", "hard"])
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--json", type=Path, default=Path("runs/oracle.json"))
    o.add_argument("--render", action="store_true", help="also render observations (slower)")
    rp = sub.add_parser("report", help="the results tables of docs/results.md and README.md, "
                                       "built from docs/episodes/registry.yaml")
    rp.add_argument("--check", action="store_true",
                    help="write nothing; fail where a doc differs from what the report builds")
    rp.add_argument("--root", type=Path, default=Path("."), help="the checkout")
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    _check_outputs(args)
    if args.which == "report":  # nor here
        return report(args)
    if args.which == "curve":  # no GL needed
        return curve(args)
    if args.which == "learning":  # nor here
        return learning(args)
    if args.which == "paired":  # nor here
        return paired(args)
    if args.which == "pool":  # nor here
        return pool(args)
    if args.which == "scaling":  # nor here
        return scaling(args)
    if args.which == "oracle" and not args.render:  # no GL needed either
        return oracle(args)
    from memnav.envs import gl

    gl.select_backend()
    commands = {"run": run, "baselines": baselines, "table": table, "failures": failures,
                "paired": paired, "pictures": pictures, "video": video,
                "blind": blind, "heldout": heldout, "curve": curve, "learning": learning,
                "scaling": scaling, "oracle": oracle, "stop-rule": stop_rule}
    commands[args.which](args)


FILE_OUTPUTS = {"table": ("out",), "failures": ("out",), "paired": ("out",), "pool": ("out",),
                "video": ("out",), "blind": ("out",), "heldout": ("out",), "curve": ("out",),
                "learning": ("out",),
                "scaling": ("out", "json", "markdown"),
                "stop-rule": ("out", "json"), "oracle": ("json",)}
"""Each command's options that name a file to write (the others' ``--out`` is a folder)."""


def _check_outputs(args) -> None:
    """Before any work: an output file that names a directory (or lies under a file) fails
    now, not after the episodes ran."""
    from memnav.atomic import check_output_file

    for name in FILE_OUTPUTS.get(args.which, ()):
        if getattr(args, name, None) is not None:
            check_output_file(getattr(args, name), f"--{name}")
    for name in ("out", "save") if args.which in ("run", "baselines", "pictures", "stop-rule") else ():
        value = getattr(args, name, None)
        if name == "out" and args.which == "stop-rule":
            continue
        if value is not None and Path(value).exists() and not Path(value).is_dir():
            raise ValueError(f"--{name} {value}: is a file; a folder is expected")


if __name__ == "__main__":
    main(sys.argv[1:])
