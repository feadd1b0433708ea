"""``python -m memnav.eval run --agent AGENT --protocol NAME``: the one way memnav scores an
agent on a protocol's episodes (``configs/eval/NAME.yaml``).

AGENT is ``policy:CKPT`` (a PPO or imitation checkpoint, greedy unless ``sample``), ``sptm``
(needs a stage-1 checkpoint), ``forward``, ``random``, ``oracle``, ``blind`` (the best blind
walker of ``memnav.eval.blind``, tuned on these very episodes) or ``bearing`` (the walker
steered by a goal-bearing network; not in the paper). Every method goes through
``memnav.eval.harness.run_episodes`` on the same episode stream, ``python -m memnav.lit
test`` included (``memnav.lit.policy_eval`` builds its agent with ``policy_agent`` and writes
through ``write_results``).

``workers`` > 1 runs that many processes over contiguous whole houses (``shard_range``) and
writes the pooled episodes in stream order: the same episodes as one process. Each
``episodes.json`` written here carries a ``provenance`` header: the agent, its checkpoint
and SHA-256, the protocol (name and fields), the commit, and whatever the caller adds (the
recipes: recipe, seed, stage, stage keys).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from memnav.atomic import write_json_atomic
from memnav.envs.render import CameraConfig
from memnav.eval.episodes_file import write_episodes
from memnav.eval.protocol import Protocol

AGENTS = ("policy:CKPT", "sptm", "forward", "random", "oracle", "blind", "bearing")
"""What ``--agent`` accepts."""


@dataclass
class AgentOptions:
    """How the non-policy agents act and see (a policy sees through its own camera)."""

    views: int = 4
    """Views per panorama for the baselines (sptm, bearing)."""
    size: int = 64
    """Pixels per view side for the baselines."""
    sample: bool = False
    """A policy samples its actions (seeded by the protocol) instead of the argmax."""
    forward_steps: int = 10
    """forward: steps before STOP."""
    reachability_checkpoint: str | None = None
    """sptm: the stage-1 checkpoint."""
    sptm_explore_steps: int = 2000
    """sptm: steps of its exploration of each house (the paper: 10,000)."""
    sptm_subsample: int = 5
    """sptm: keep every k-th exploration frame as a graph node (the paper: 1)."""
    bearing_checkpoint: str | None = None
    """bearing: the goal-bearing network (a bearing or perception checkpoint)."""
    bearing_stop_distance: float = 1.0
    """bearing: STOP under this predicted distance (m)."""
    bearing_turn_threshold: float = 15.0
    """bearing: turn, not walk, beyond this predicted bearing (degrees)."""
    veto_detector: str | None = None
    """policy: a near-goal detector checkpoint; a STOP where its probability is under
    ``veto_below`` is refused (``memnav.eval.stop_rule.NearGoalVeto``; not in the paper)."""
    veto_below: float = 0.9
    """policy, with ``veto_detector``: the probability under which a STOP is refused."""
    workdir: str | None = None
    """sptm: where its exploration walks are cached (default: beside the output)."""


def run_flags(options: dict) -> list[str]:
    """``run``'s command-line flags for ``options``: ``{"size": 64, "sample": True,
    "workdir": None}`` -> ``--size 64 --sample`` (False and None: left out)."""
    flags = []
    for k, v in options.items():
        flag = "--" + k.replace("_", "-")
        if isinstance(v, bool):
            flags += [flag] if v else []
        elif v is not None:
            flags += [flag, str(v)]
    return flags


def parse_agent(text: str) -> tuple[str, str | None]:
    """``policy:CKPT`` -> ("policy", CKPT); a baseline's name -> (name, None)."""
    kind, sep, ckpt = text.partition(":")
    if kind == "policy":
        if not sep or not ckpt:
            raise ValueError(f"--agent {text!r}: a policy is named policy:CHECKPOINT")
        if not Path(ckpt).is_file():
            raise ValueError(f"--agent {text!r}: no such checkpoint file {ckpt}")
        return kind, ckpt
    if sep or kind not in AGENTS:
        raise ValueError(f"--agent {text!r}: expected one of {', '.join(AGENTS)}")
    return kind, None


def policy_name(config) -> str:
    """A policy's row name from its ``AgentConfig`` (the results tables' names)."""
    return {"none": "RL baseline" + (" + data aug." if config.augment else ""),
            "episodic": "+ episodic memory", "long_term": "+ long-term memory"}[config.memory]


def policy_agent(trained, greedy: bool = True, seed: int = 0, stop_below: float | None = None,
                 stop_detector: str | None = None, stop_above: float = 0.5,
                 success_distance: float = 1.0, veto_detector: str | None = None,
                 veto_below: float = 0.9):
    """A ``MemoryAgent`` as the harness drives it (``PolicyAgent``), with the optional STOP
    rules of ``memnav.eval.stop_rule`` (a goal-bearing network's predicted distance under
    ``stop_below``, or a near-goal detector's probability above ``stop_above``) and the
    optional STOP veto (a near-goal detector's probability under ``veto_below``)."""
    from memnav.eval.agents import PolicyAgent
    from memnav.eval.stop_rule import NearGoalStop, NearGoalVeto

    agent = PolicyAgent(trained, greedy=greedy, seed=seed)
    if veto_detector is not None:
        agent = NearGoalVeto(agent, _detector(veto_detector, trained, success_distance,
                                              "--veto-detector"), veto_below)
    if stop_below is not None:
        if trained.bearing is None:
            raise ValueError("evaluation.stop_below: the policy reads no goal-bearing network "
                             "(model.bearing_checkpoint) to predict the distance")
        agent = NearGoalStop(agent, trained.bearing, stop_below)
    if stop_detector is not None:
        agent = NearGoalStop(agent, _detector(stop_detector, trained, success_distance,
                                              "evaluation.stop_detector"), stop_above)
    return agent


def _detector(path: str, trained, success_distance: float, where: str):
    """A near-goal detector checked against the policy's camera and the env's radius."""
    from memnav.models.near_goal import check_detector, load_near_goal_net

    det = load_near_goal_net(path)
    c = trained.config
    check_detector(det, c.views, c.size, success_distance, where)
    return det


def _baseline(kind: str, opts: AgentOptions, protocol: Protocol, out: Path):
    from memnav.eval.agents import ForwardAgent, OracleAgent, RandomAgent

    if kind == "random":
        return RandomAgent(protocol.seed)
    if kind == "forward":
        return ForwardAgent(opts.forward_steps)
    if kind == "oracle":
        return OracleAgent()
    if kind == "bearing":
        if not opts.bearing_checkpoint:
            raise ValueError("--agent bearing needs --bearing-checkpoint (a bearing or "
                             "perception stage's checkpoint)")
        from memnav.eval.agents import BearingAgent
        from memnav.models.bearing import load_bearing_net

        return BearingAgent(load_bearing_net(opts.bearing_checkpoint),
                            opts.bearing_stop_distance, opts.bearing_turn_threshold)
    if not opts.reachability_checkpoint:
        raise ValueError("--agent sptm needs --reachability-checkpoint (a stage-1 checkpoint)")
    from memnav.eval.sptm import SPTMAgent, SPTMConfig
    from memnav.models.reachability import load_reachability_net

    cfg = SPTMConfig(explore_steps=opts.sptm_explore_steps, subsample=opts.sptm_subsample,
                     seed=protocol.seed)
    return SPTMAgent(load_reachability_net(opts.reachability_checkpoint), cfg,
                     Path(opts.workdir or out) / "sptm_walks")


def env_config(protocol: Protocol, camera: CameraConfig, render: bool = True):
    """The env config of ``protocol``'s episodes, seen through ``camera``."""
    from memnav.eval.harness import eval_config

    return eval_config(protocol.split, protocol.scenes, protocol.episodes_per_scene,
                       protocol.difficulties, camera, max_steps=protocol.max_steps,
                       render_observations=render, allow_sliding=protocol.allow_sliding)


def provenance(agent: str, checkpoint: str | None, protocol: Protocol, extra: dict) -> dict:
    """What an episodes file says of where it came from."""
    from memnav.recipes.manifest import file_digest, git_state

    return {"agent": agent, "checkpoint": checkpoint,
            "checkpoint_sha256": file_digest(checkpoint) if checkpoint else None,
            "protocol": protocol.name, "protocol_fields": protocol.key(), **git_state(),
            **extra}


def write_results(out: Path, split: str, method: str, results: list[dict],
                  shard: tuple[int, int] | None = None, header: dict | None = None) -> Path:
    """``out/episodes.json`` (one episode per line), ``out/table.md`` and
    ``out/summary.json`` (per-bin success, SPL, ... with 95 % intervals)."""
    from memnav.eval.metrics import aggregate, as_json
    from memnav.eval.table import markdown

    table = aggregate(results)
    extra = {"shard": list(shard)} if shard and shard[1] > 1 else {}
    path = write_episodes(out / "episodes.json", {"split": split, "method": method, **extra,
                                                  **(header or {})}, results)
    (out / "table.md").write_text(markdown({method: table}))
    write_json_atomic(out / "summary.json", {"split": split, "method": method, **extra,
                                             "episodes": len(results),
                                             "results": as_json(table)})
    return path


def run_shard(agent: str, protocol: Protocol, out: str | Path, opts: AgentOptions | None = None,
              shard: int = 0, num_shards: int = 1, extra: dict | None = None,
              device: str = "cpu") -> Path:
    """One process: shard ``shard`` of ``num_shards`` of ``protocol``'s episodes; returns the
    episodes file."""
    from memnav.envs.imagenav import ImageNavEnv
    from memnav.eval.harness import run_episodes, shard_range

    opts, out = opts or AgentOptions(), Path(out)
    kind, ckpt = parse_agent(agent)
    part = shard_range(protocol.scenes, protocol.episodes_per_scene, shard, num_shards)
    if kind == "policy":
        from memnav.models.agent import MemoryAgent

        trained = MemoryAgent.from_checkpoint(ckpt, map_location=device)
        c = trained.config
        camera = CameraConfig(views=c.views, height=c.size, width=c.size)
        actor = policy_agent(trained, not opts.sample, protocol.seed,
                             success_distance=env_config(protocol, camera).success_distance,
                             veto_detector=opts.veto_detector, veto_below=opts.veto_below)
        method, render = policy_name(c), True
        if opts.veto_detector is not None:
            method += f" + no STOP at p(near) < {opts.veto_below:g}"
    elif kind == "blind":
        from memnav.eval.blind import best_walker

        camera = CameraConfig(views=opts.views, height=opts.size, width=opts.size)
        # tuned on the whole protocol (every shard picks the same walker), run on this shard
        actor, row = best_walker(env_config(protocol, camera, render=False), protocol.episodes,
                                 seed=protocol.seed)
        method, render = f"best blind walker ({row['walker']})", False
    else:
        camera = CameraConfig(views=opts.views, height=opts.size, width=opts.size)
        actor, method = _baseline(kind, opts, protocol, out), kind
        render = kind in ("sptm", "bearing")  # the others never look
    env = ImageNavEnv(env_config(protocol, camera, render))
    try:
        results = run_episodes(actor, env, len(part), seed=protocol.seed, first=part.start)
    finally:
        env.close()
    header = {"provenance": provenance(agent, ckpt, protocol, extra or {})}
    return write_results(out, protocol.split, method, results, (shard, num_shards), header)


def run(agent: str, protocol: Protocol, out: str | Path, opts: AgentOptions | None = None,
        workers: int = 1, extra: dict | None = None, device: str = "cpu",
        log=None) -> Path:
    """``protocol``'s episodes for ``agent`` in ``workers`` processes (whole houses each),
    pooled in stream order into ``out/episodes.json``; returns that file."""
    out = Path(out)
    if workers <= 1:
        return run_shard(agent, protocol, out, opts, 0, 1, extra, device)
    parse_agent(agent)  # a bad name fails before any process starts
    workers = min(workers, protocol.scenes)
    spec = protocol.write(out)  # OUT/NAME.yaml: the shards read the same protocol, by name
    flags = run_flags(asdict(opts or AgentOptions()))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}  # one core each
    procs = [subprocess.Popen(
        [sys.executable, "-m", "memnav.eval", "run", "--agent", agent, "--protocol", str(spec),
         "--shard", str(k), "--num-shards", str(workers), "--out", str(out / f"shard{k}"),
         "--device", device, *flags, "--provenance", json.dumps(extra or {})],
        env=env, stdout=log, stderr=log) for k in range(workers)]
    codes = [p.wait() for p in procs]
    failed = [k for k, c in enumerate(codes) if c]
    if failed:
        raise RuntimeError(f"memnav.eval run: shard(s) {failed} of {workers} failed (exit "
                           f"{[codes[k] for k in failed]}); their output is under {out}")
    runs = [json.loads((out / f"shard{k}" / "episodes.json").read_text()) for k in range(workers)]
    results = [e for r in runs for e in r["episodes"]]
    header = {"provenance": {**runs[0]["provenance"], "workers": workers}}
    return write_results(out, protocol.split, runs[0]["method"], results, None, header)
