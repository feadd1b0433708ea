"""Evaluation: metric aggregation and intervals (hand-computed), the table, the harness."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from memnav.envs.imagenav import ImageNavEnv
from memnav.eval.agents import ForwardAgent, OracleAgent, RandomAgent
from memnav.eval.harness import eval_config, run_episodes, shard_range
from memnav.eval.metrics import aggregate, t_interval, wilson
from memnav.eval.table import markdown


def test_wilson_interval_by_hand():
    # 3/10, z = 1.95996: centre (0.3 + z²/20) / (1 + z²/10) = 0.35550,
    # half z / (1 + z²/10) * sqrt(0.021 + z²/400) = 0.24771
    e = wilson(3, 10)
    assert e.mean == 0.3 and e.n == 10
    assert math.isclose(e.low, 0.35550 - 0.24771, abs_tol=1e-4)
    assert math.isclose(e.high, 0.35550 + 0.24771, abs_tol=1e-4)
    zero = wilson(0, 20)  # never a zero-width interval at 0
    assert zero.low == 0 and 0.1 < zero.high < 0.2
    assert math.isnan(wilson(0, 0).mean)


def test_t_interval_by_hand():
    # mean 3, s = sqrt(2.5), t(0.975, 4) = 2.776445: half = 2.776445 * 1.58114 / sqrt(5)
    e = t_interval([1, 2, 3, 4, 5])
    half = 2.776445 * math.sqrt(2.5) / math.sqrt(5)
    assert e.mean == 3 and math.isclose(e.high - 3, half, rel_tol=1e-5)
    assert math.isclose(3 - e.low, half, rel_tol=1e-5)
    single = t_interval([0.7])
    assert single.mean == 0.7 and math.isnan(single.low)


def _ep(d, s, spl, dist=0.5, length=10):
    return dict(difficulty=d, success=s, spl=spl, soft_spl=spl, distance_to_goal=dist,
                episode_length=length)


def test_aggregate_groups_by_difficulty():
    eps = [_ep("easy", True, 0.8), _ep("easy", False, 0.0, 2.0), _ep("hard", True, 0.5, 0.2, 30)]
    table = aggregate(eps)
    assert list(table) == ["easy", "hard", "overall"]
    assert table["easy"]["success"].mean == 0.5 and table["easy"]["spl"].mean == 0.4
    assert table["easy"]["distance_to_goal"].mean == 1.25
    assert table["overall"]["success"].n == 3
    assert math.isclose(table["overall"]["episode_length"].mean, 50 / 3)
    spl = aggregate([_ep("easy", True, 1.0), _ep("easy", True, 0.2)])["easy"]["spl"]
    assert spl.low == 0.0 and spl.high == 1.0  # t interval clipped to SPL's range
    with pytest.raises(ValueError, match="episode result 0.*spl"):
        aggregate([{"difficulty": "easy", "success": True}])


def test_markdown_table_layout():
    eps = [_ep("easy", True, 0.8), _ep("easy", False, 0.0), _ep("medium", True, 0.6)]
    text = markdown({"A": aggregate(eps), "B": aggregate(eps[:2])})
    lines = text.splitlines()
    assert lines[0] == ("| Method | easy Succ. | easy SPL | medium Succ. | medium SPL | "
                        "overall Succ. | overall SPL |")
    assert lines[2].startswith("| A | 50.0 [") and "| 66.7 [" in lines[2]
    assert lines[3].split(" | ")[3:5] == ["–", "–"]  # B has no medium episodes
    assert "Episodes: easy 2, medium 1, overall 3" in text


def test_table_cli_pools_a_name_given_twice(tmp_path):
    import json

    from memnav.eval.__main__ import main

    seeds = [[_ep("easy", True, 0.8), _ep("easy", False, 0.0)], [_ep("easy", True, 0.4)]]
    paths = []
    for k, eps in enumerate(seeds):
        paths.append(tmp_path / f"seed{k}.json")
        paths[-1].write_text(json.dumps({"episodes": eps}))
    out = tmp_path / "table.md"
    main(["table", "--episodes", f"A={paths[0]}", f"A={paths[1]}", f"B={paths[1]}",
          "--out", str(out)])
    rows = {line.split(" | ")[0][2:]: line for line in out.read_text().splitlines()[2:4]}
    assert rows["A"].split(" | ")[1].startswith("66.7 [")  # 2 of the 3 pooled episodes
    assert rows["A"].split(" | ")[2].startswith("40.0 [")  # SPL (0.8 + 0 + 0.4) / 3
    assert rows["B"].split(" | ")[1].startswith("100.0 [")
    with pytest.raises(SystemExit, match="expected NAME=PATH"):
        main(["table", "--episodes", str(paths[0])])


def _walk(difficulty, success, stopped, length, left, closest):
    """An episode whose straight path ends ``left`` m from the goal after passing
    ``closest`` m from it."""
    trajectory = [[0.0, 5.0, 0.0]] + [[0.0, closest, 0.0]] * (length - 1) + [[0.0, left, 0.0]]
    return {"difficulty": difficulty, "success": success, "stopped": stopped,
            "episode_length": length, "distance_to_goal": left, "goal": [0.0, 0.0, 0.0],
            "trajectory": trajectory}


def test_failure_modes_by_hand(tmp_path, capsys):
    from memnav.eval.__main__ import main
    from memnav.eval.failures import closest_approach, failure_modes

    eps = [_walk("easy", True, True, 20, 0.5, 0.5),
           _walk("easy", False, True, 10, 2.0, 2.0),    # stopped short, never near
           _walk("easy", False, True, 30, 3.0, 0.8),    # stopped short after passing near
           _walk("easy", False, False, 500, 4.0, 4.0),  # step limit
           _walk("hard", False, False, 500, 6.0, 0.9)]  # step limit, passed near
    assert closest_approach(eps[2]) == pytest.approx(0.8)
    modes = failure_modes(eps)
    easy, hard, overall = modes["easy"], modes["hard"], modes["overall"]
    assert list(modes) == ["easy", "hard", "overall"]
    assert (easy["episodes"], easy["success"], easy["stopped short"], easy["step limit"]) == \
        (4, 0.25, 0.5, 0.25)
    assert easy["passed near"] == pytest.approx(1 / 3)  # of the 3 failures
    assert easy["steps before stopping short"] == 20.0  # median of 10 and 30
    assert easy["metres left at stopping short"] == 2.5
    assert hard["passed near"] == 1.0 and math.isnan(hard["steps before stopping short"])
    assert overall["episodes"] == 5 and overall["passed near"] == 0.5
    assert failure_modes(eps, near=0.85)["overall"]["passed near"] == 0.25
    path = tmp_path / "e.json"
    path.write_text(json.dumps({"episodes": eps}))
    main(["failures", "--episodes", f"A={path}", f"A={path}"])  # pooled: the same fractions
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith("| A | easy |"))
    assert row.split(" | ")[2:7] == ["8", "25.0 %", "50.0 %", "25.0 %", "33.3 %"]


def test_failure_modes_with_stop_scores_by_hand(capsys):
    """With the detector's probability at each STOP pose: its medians over the short stops
    and over the successes, per bin; nan where a bin has none; the columns appear in the
    table only where every method has them."""
    from memnav.eval.failures import STOP_SCORE_COLUMNS, failure_modes, failures_markdown

    eps = [_walk("easy", True, True, 20, 0.5, 0.5), _walk("easy", True, True, 22, 0.4, 0.4),
           _walk("easy", False, True, 10, 2.0, 2.0), _walk("easy", False, False, 500, 4.0, 4.0),
           _walk("hard", False, True, 40, 3.0, 1.0)]
    scores = [0.9, 0.7, 0.6, math.nan, 0.3]  # the step-limit episode has no STOP pose
    modes = failure_modes(eps, stop_scores=scores)
    short, good = STOP_SCORE_COLUMNS
    assert modes["easy"][short] == pytest.approx(0.6)
    assert modes["easy"][good] == pytest.approx(0.8)  # median of 0.9 and 0.7
    assert modes["hard"][short] == pytest.approx(0.3) and math.isnan(modes["hard"][good])
    assert modes["overall"][short] == pytest.approx(0.45)
    assert short not in failure_modes(eps)["easy"]
    with pytest.raises(ValueError, match="4 stop scores for 5 episodes"):
        failure_modes(eps, stop_scores=scores[:4])
    table = failures_markdown({"A": modes})
    assert short in table.splitlines()[0] and "| A | easy |" in table and "0.80" in table
    assert short not in failures_markdown({"A": modes, "B": failure_modes(eps)})


def _outcomes(difficulty: str, successes: str, prefix: str = "e") -> list[dict]:
    """One episode per character of ``successes`` ('1' success, '0' failure), ids in order."""
    return [{"episode_id": f"{prefix}{difficulty}{k}", "difficulty": difficulty,
             "success": c == "1"} for k, c in enumerate(successes)]


def test_mcnemar_exact_p_by_hand():
    from memnav.eval.paired import mcnemar_p

    assert mcnemar_p(10, 0) == pytest.approx(2 / 2 ** 10)  # all ten discordant pairs one way
    assert mcnemar_p(0, 10) == mcnemar_p(10, 0)
    assert mcnemar_p(2, 1) == 1.0 and mcnemar_p(0, 0) == 1.0
    assert mcnemar_p(5, 1) == pytest.approx(2 * (1 + 6) / 2 ** 6)  # P(X <= 1) twice, n = 6


def test_paired_counts_only_the_discordant_episodes():
    from memnav.eval.paired import pair_episodes, paired_counts

    a = _outcomes("easy", "11100") + _outcomes("hard", "10")
    b = _outcomes("easy", "10011") + _outcomes("hard", "01")
    counts = paired_counts(pair_episodes(a, b[::-1]))  # pairing is by id, not by position
    # hard + extra is left out: with extra absent it would repeat hard; easy + medium + hard
    # too: with medium absent it would repeat overall
    assert list(counts) == ["easy", "hard", "overall"]
    three = _outcomes("easy", "10") + _outcomes("medium", "1") + _outcomes("hard", "0") \
        + _outcomes("extra", "1")
    assert list(paired_counts(pair_episodes(three, three))) == [
        "easy", "medium", "hard", "extra", "hard + extra", "easy + medium + hard", "overall"]
    easy = counts["easy"]
    assert (easy["episodes"], easy["A success"], easy["B success"]) == (5, 3, 3)
    assert (easy["A only"], easy["B only"]) == (2, 2) and easy["p"] == 1.0
    overall = counts["overall"]
    assert (overall["episodes"], overall["A only"], overall["B only"]) == (7, 3, 3)
    with pytest.raises(ValueError, match="B lacks 1 .* ehard1"):
        pair_episodes(a, b[:-1])
    with pytest.raises(ValueError, match="appears twice"):
        pair_episodes(a + a[:1], b)


def test_paired_cli_sums_the_seeds_and_pools_their_shards(tmp_path):
    from memnav.eval.__main__ import main

    runs = {"mem@0": _outcomes("easy", "1111100000"), "base@0": _outcomes("easy", "0000000000"),
            "mem@1": _outcomes("easy", "1100000000"), "base@1": _outcomes("easy", "0011100000")}
    args = []
    for name, eps in runs.items():  # each seed's episodes in two shard files
        for k, half in enumerate((eps[:5], eps[5:])):
            path = tmp_path / f"{name}.{k}.json"
            path.write_text(json.dumps({"episodes": half}))
            args.append(f"{name}={path}")
    out = tmp_path / "paired.json"
    main(["paired", "--a", "mem", "--b", "base", "--episodes", *args, "--json", str(out)])
    seeds = json.loads(out.read_text())["seeds"]
    assert list(seeds) == ["0", "1", "all seeds"]
    assert (seeds["0"]["easy"]["A only"], seeds["0"]["easy"]["B only"]) == (5, 0)
    assert (seeds["1"]["easy"]["A only"], seeds["1"]["easy"]["B only"]) == (2, 3)
    total = seeds["all seeds"]["easy"]
    assert (total["episodes"], total["A only"], total["B only"]) == (20, 7, 3)
    assert total["p"] == pytest.approx(2 * sum(math.comb(10, k) for k in range(4)) / 2 ** 10)
    with pytest.raises(SystemExit, match="neither --a"):
        main(["paired", "--a", "mem", "--b", "other", "--episodes", *args])
    with pytest.raises(SystemExit, match="seeds differ"):
        main(["paired", "--a", "mem", "--b", "base", "--episodes", *args[:-2]])


@pytest.fixture(scope="module")
def blind_env():
    env = ImageNavEnv(eval_config("test", num_scenes=2, episodes_per_scene=4,
                                  render_observations=False))
    yield env
    env.close()


def test_harness_is_deterministic_and_orders_episodes(blind_env):
    a = run_episodes(RandomAgent(seed=1), blind_env, 8, seed=3)
    b = run_episodes(RandomAgent(seed=1), blind_env, 8, seed=3)
    assert [r["episode_id"] for r in a] == [r["episode_id"] for r in b]
    assert [r["trajectory"] for r in a] == [r["trajectory"] for r in b]
    scenes = [r["scene_id"] for r in a]
    assert scenes[:4] == [scenes[0]] * 4 and scenes[4:] == [scenes[4]] * 4 != scenes[:4]
    assert sorted(r["difficulty"] for r in a[:4]) == ["easy", "extra", "hard", "medium"]
    for r in a:
        assert len(r["trajectory"]) == r["episode_length"] + 1
        assert r["trajectory"][0][:2] == r["start"][:2]


def test_shards_split_whole_houses_and_pool_into_the_whole_stream(blind_env):
    assert [shard_range(8, 50, k, 2) for k in range(2)] == [range(0, 200), range(200, 400)]
    # 5 houses of 3 over 3 shards: 2 + 2 + 1 houses
    assert [shard_range(5, 3, k, 3) for k in range(3)] == [range(0, 6), range(6, 12),
                                                           range(12, 15)]
    assert shard_range(3, 4) == range(0, 12)
    for bad in [(2, 4, 2, 2), (2, 4, -1, 2), (2, 4, 0, 0), (2, 4, 0, 3)]:
        with pytest.raises(ValueError, match="shard"):
            shard_range(*bad)
    whole = run_episodes(OracleAgent(), blind_env, 8, seed=3)
    pooled = [row for k in range(2) for part in [shard_range(2, 4, k, 2)]
              for row in run_episodes(OracleAgent(), blind_env, len(part), 3, first=part.start)]
    assert len(pooled) == 8 and len({r["scene_id"] for r in pooled[4:]}) == 1
    for key in ("episode_id", "scene_id", "difficulty", "start", "goal", "trajectory"):
        assert [r[key] for r in pooled] == [r[key] for r in whole], key


def test_baselines_cli_runs_one_shard(tmp_path):
    """``--shard 1 --num-shards 2`` runs the second house's episodes and marks the file;
    more shards than houses is refused naming the options."""
    args = [sys.executable, "-m", "memnav.eval", "baselines", "--methods", "forward",
            "--scenes", "2", "--episodes-per-scene", "2", "--max-steps", "6",
            "--out", str(tmp_path)]
    proc = subprocess.run(args + ["--shard", "1", "--num-shards", "2"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads((tmp_path / "forward" / "episodes.json").read_text())
    env = ImageNavEnv(eval_config("test", 2, 2, render_observations=False))
    try:
        second = run_episodes(ForwardAgent(), env, 2, seed=0, first=2)
    finally:
        env.close()
    assert data["shard"] == [1, 2]
    assert [e["episode_id"] for e in data["episodes"]] == [e["episode_id"] for e in second]
    proc = subprocess.run(args + ["--num-shards", "3"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode != 0 and "--shard/--num-shards: num_shards 3" in proc.stderr


def test_stopped_means_ended_by_stop_even_on_the_last_step():
    env = ImageNavEnv(eval_config("test", num_scenes=1, episodes_per_scene=2, max_steps=5,
                                  render_observations=False))
    last = run_episodes(ForwardAgent(stop_after=4), env, 1)[0]  # STOP as the 5th step
    walked = run_episodes(ForwardAgent(stop_after=99), env, 1)[0]  # the step limit ends it
    env.close()
    assert last["episode_length"] == walked["episode_length"] == 5
    assert last["stopped"] and not walked["stopped"]


def test_baselines_order(blind_env):
    oracle = aggregate(run_episodes(OracleAgent(), blind_env, 8, seed=0))
    rand = aggregate(run_episodes(RandomAgent(), blind_env, 8, seed=0))
    fwd = run_episodes(ForwardAgent(stop_after=5), blind_env, 8, seed=0)
    assert oracle["overall"]["success"].mean == 1.0
    assert rand["overall"]["success"].mean < oracle["overall"]["success"].mean
    assert all(r["episode_length"] == 6 for r in fwd)  # 5 forward steps, then STOP
    assert np.all([r["path_length"] <= 5 * 0.25 + 1e-6 for r in fwd])


def test_video_has_one_frame_per_step_and_reads_back(tmp_path):
    import cv2

    from memnav.envs.render import CameraConfig
    from memnav.eval.harness import run_episode
    from memnav.eval.video import EpisodeVideo

    env = ImageNavEnv(eval_config("test", num_scenes=1, episodes_per_scene=1,
                                  difficulties=("easy",),
                                  camera=CameraConfig(views=4, height=32, width=32)))
    try:
        obs, info = env.reset(seed=0)
        rec = EpisodeVideo(tmp_path / "ep.mp4")
        row = run_episode(OracleAgent(), env, obs, info, on_step=rec)
        rec.write()
    finally:
        env.close()
    cap = cv2.VideoCapture(str(tmp_path / "ep.mp4"))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    assert len(frames) == row["episode_length"] + 1 == len(rec.frames)
    assert frames[0].shape == rec.frames[0].shape
    # the map panel changes as the agent moves: frames are not all the same picture
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1


def test_pictures_from_results(tmp_path, blind_env):
    import cv2

    from memnav.eval.pictures import best_and_worst, memory_over_episodes, ranked

    results = run_episodes(OracleAgent(), blind_env, 4, seed=0)
    results[0]["memory_episodic"] = [results[0]["start"][:2]]
    a = cv2.imread(str(best_and_worst(results, tmp_path / "t.png")))
    b = cv2.imread(str(memory_over_episodes(results, tmp_path / "m.png", episodes=3)))
    assert a is not None and b is not None and b.shape[1] > a.shape[1]  # 3 panels vs 2
    with pytest.raises(ValueError, match="no episodes of scene"):
        best_and_worst(results, tmp_path / "x.png", scene_id="house_999999")
    # over every house (the main job's check): the best and the worst of all episodes, each
    # drawn on its own house, the same two episodes as the check's panoramas
    results[1]["spl"], results[2]["spl"] = 1.5, -1.0
    assert ranked(results) == (1, 2)  # (best, worst)
    c = cv2.imread(str(best_and_worst(results, tmp_path / "e.png", every_scene=True)))
    assert c is not None and c.shape == a.shape and (c != a).any()  # two panels, others drawn


def test_bearing_agent_turns_toward_the_predicted_bearing_and_stops_near():
    """Each prediction (cos, sin, distance / 3) maps to the action that closes on it, and the
    goal's panorama is encoded once per episode."""
    import torch

    from memnav.envs.motion import Action
    from memnav.eval.agents import BearingAgent
    from memnav.models.bearing import BearingNet

    net = BearingNet("small", "batch", views=4)
    encoded, pred = [], torch.zeros(1, 3)
    net.encode = lambda pano: encoded.append(len(pano)) or torch.zeros(len(pano), 4, 8)
    net.head = lambda a, g: pred
    agent = BearingAgent(net, stop_distance=1.0, turn_threshold=15.0)
    obs = {"rgb": np.zeros((4, 8, 8, 3), np.uint8), "goal": np.zeros((4, 8, 8, 3), np.uint8)}
    cases = [(30.0, 3.0, Action.TURN_LEFT), (-30.0, 3.0, Action.TURN_RIGHT),
             (10.0, 3.0, Action.MOVE_FORWARD), (-170.0, 3.0, Action.TURN_RIGHT),
             (90.0, 0.9, Action.STOP)]
    agent.reset(None, obs, {})
    for deg, metres, want in cases:
        a = math.radians(deg)
        pred[:] = torch.tensor([[math.cos(a), math.sin(a), metres / 3]])
        assert agent.act(None, obs, {}) == want, (deg, metres)
    assert encoded == [1] + [1] * len(cases)  # the goal once, then one panorama a step
    agent.reset(None, obs, {})  # a new episode: its goal is encoded again
    agent.act(None, obs, {})
    assert len(encoded) == 1 + len(cases) + 2


def test_random_agent_action_frequencies():
    p = RandomAgent(stop_prob=0.1, forward_prob=0.6).p
    assert p == pytest.approx([0.1, 0.6, 0.15, 0.15])
    assert RandomAgent().p == pytest.approx([0.25] * 4)
    assert RandomAgent(stop_prob=0.1).p == pytest.approx([0.1, 0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="forward_prob 0.95"):
        RandomAgent(stop_prob=0.1, forward_prob=0.95)


def test_blind_references_rank_walkers_on_the_same_episodes(blind_env):
    from memnav.eval.blind import BlindGrid, blind_references

    grid = BlindGrid(stop_probs=(1.0, 0.05), forward_probs=(None, 0.9), forward_steps=(0, 5))
    rows = blind_references(blind_env.config, 8, grid)
    assert len(rows) == 2 + 2 + 1  # STOP 1.0 + forward 0.9 exceeds 1: skipped
    assert [r["success"] for r in rows] == sorted((r["success"] for r in rows), reverse=True)
    by = {r["walker"]: r for r in rows}
    # stopping at once never succeeds: every episode starts >= 1.5 m from its goal
    for name in ("random, STOP 1.00, forward 0.00", "forward x0, then STOP"):
        assert by[name]["success"] == 0 and by[name]["episode_length"] == 1
    direct = run_episodes(ForwardAgent(5), blind_env, 8, seed=0, trajectories=False)
    assert by["forward x5, then STOP"]["spl"] == pytest.approx(np.mean([r["spl"] for r in direct]))


def test_learning_curve_from_metrics_csv(tmp_path):
    from memnav.eval.__main__ import main
    from memnav.eval.curve import curve_lines, read_curve

    csv_path = tmp_path / "metrics.csv"
    csv_path.write_text("env_steps,train_success,train/entropy\n256,,1.3\n256,0.05,\n"
                        "512,0.10,1.2\n")  # CSVLogger: one metric per row, gaps elsewhere
    assert read_curve(csv_path) == ([256.0, 512.0], [0.05, 0.10])
    out = tmp_path / "curve.png"
    main(["curve", "--metrics", str(csv_path), f"second run={csv_path}", "--level", "random=0.02",
          "--out", str(out)])
    import cv2

    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 200 and img.std() > 10
    # the runs of one label (seeds) share its colour and one legend entry
    (tmp_path / "seed1.csv").write_text("env_steps,train_success\n256,0.2\n")
    lines = curve_lines({"A": [csv_path, tmp_path / "seed1.csv"], "B": str(csv_path)})
    assert [(label, colour) for label, colour, *_ in lines] == [
        ("A (2 runs)", "C0"), (None, "C0"), ("B", "C1")]
    assert lines[1][2:] == ([256.0], [0.2])
    main(["curve", "--metrics", f"A={csv_path}", f"A={tmp_path / 'seed1.csv'}", "--out", str(out)])
    assert cv2.imread(str(out)) is not None
    (tmp_path / "other.csv").write_text("epoch,val_acc\n0,0.5\n")
    with pytest.raises(SystemExit, match="other.csv.*not a PPO run"):
        read_curve(tmp_path / "other.csv")


def test_oracle_cli_writes_its_json(tmp_path):
    out = tmp_path / "oracle.json"
    proc = subprocess.run([sys.executable, "-m", "memnav.eval", "oracle", "--num-episodes", "4",
                           "--scenes", "1", "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(out.read_text())
    assert {"success", "spl", "soft_spl", "num_episodes", "episodes", "seconds"} <= set(r)
    assert r["num_episodes"] == 4 and len(r["episodes"]) == 4
    assert {e["scene_id"] for e in r["episodes"]} == {"house_000000"}
    assert r["success"] == 1.0 and r["spl"] >= 0.9
    assert proc.stdout.startswith("oracle over 4 episodes: success 1.000, SPL ")
    assert proc.stdout.rstrip().endswith(f"-> {out}")


def test_baselines_cli_runs_the_bearing_walker(tmp_path, bearing_ckpt):
    """``baselines --methods bearing`` acts on rendered panoramas through the saved network
    and writes its episodes; without ``--bearing-checkpoint`` it says what is missing."""
    args = [sys.executable, "-m", "memnav.eval", "baselines", "--methods", "bearing",
            "--split", "val", "--scenes", "1", "--episodes-per-scene", "2", "--difficulties",
            "easy", "--size", "16", "--max-steps", "6", "--out", str(tmp_path)]
    proc = subprocess.run(args + ["--bearing-checkpoint", bearing_ckpt], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads((tmp_path / "bearing" / "episodes.json").read_text())
    assert data["method"] == "bearing" and len(data["episodes"]) == 2
    assert all(1 <= e["episode_length"] <= 6 for e in data["episodes"])
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "--bearing-checkpoint" in proc.stderr


def test_pool_keeps_each_episode_once_without_its_lists(tmp_path):
    from memnav.eval.__main__ import main
    from memnav.eval.failures import failure_modes

    eps = _outcomes("easy", "1100")
    for i, e in enumerate(eps):  # the goal 3 m east of the start; episode i walks i m
        e["trajectory"] = [[float(x), 0.0, 0.0] for x in range(i + 1)]
        e.update(goal=[3.0, 0.0, 0.0], spl=0.5 * e["success"], stopped=True, episode_length=i,
                 distance_to_goal=3.0 - i, memory_episodic=[[0.0, 0.0]] * i)
    shards = []
    for k, half in enumerate((eps[:2], eps[2:])):
        shards.append(tmp_path / f"shard{k}.json")
        shards[-1].write_text(json.dumps({"split": "test", "method": "mem", "episodes": half}))
    out = tmp_path / "kept" / "mem.json"
    main(["pool", "--episodes", *map(str, shards), "--out", str(out)])
    kept = json.loads(out.read_text())
    assert (kept["split"], kept["method"]) == ("test", "mem")
    assert [e["episode_id"] for e in kept["episodes"]] == [e["episode_id"] for e in eps]
    assert all("trajectory" not in e and "memory_episodic" not in e and e["goal"][0] == 3.0
               for e in kept["episodes"])
    assert [e["closest_approach"] for e in kept["episodes"]] == [3.0, 2.0, 1.0, 0.0]
    # `failures` reads the same from the pooled file as from the shards' trajectories
    assert failure_modes(kept["episodes"], near=0.5) == failure_modes(eps, near=0.5)
    assert failure_modes(kept["episodes"], near=0.5)["easy"]["passed near"] == 0.5
    # the pooled file pairs like the shards it came from
    main(["paired", "--a", "mem", "--b", "base", "--episodes", f"mem={out}",
          f"base={shards[0]}", f"base={shards[1]}", "--json", str(tmp_path / "p.json")])
    easy = json.loads((tmp_path / "p.json").read_text())["seeds"]["0"]["easy"]
    assert (easy["A success"], easy["A only"], easy["B only"]) == (2, 0, 0)
    with pytest.raises(SystemExit, match="also in"):
        main(["pool", "--episodes", str(shards[0]), str(shards[0]), "--out", str(out)])
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"split": "val", "method": "mem", "episodes": []}))
    with pytest.raises(SystemExit, match="'val'"):
        main(["pool", "--episodes", str(shards[0]), str(other), "--out", str(out)])


def test_scaling_cli_scores_each_size_per_bin_and_on_hard_plus_extra(tmp_path):
    import json

    from memnav.eval.__main__ import main

    small = [_ep("easy", True, 0.8), _ep("hard", False, 0.0), _ep("extra", False, 0.0)]
    big = [_ep("easy", True, 0.8), _ep("hard", True, 0.5), _ep("extra", False, 0.0),
           _ep("extra", True, 0.3)]
    paths = []
    for k, eps in enumerate((small, big)):
        paths.append(tmp_path / f"{k}.json")
        paths[-1].write_text(json.dumps({"episodes": eps}))
    png, js, md = tmp_path / "c.png", tmp_path / "c.json", tmp_path / "c.md"
    main(["scaling", "--episodes", f"1,200={paths[0]}", f"4800={paths[1]}", "--out", str(png),
          "--json", str(js), "--markdown", str(md)])
    points = json.loads(js.read_text())
    assert list(points) == ["1200", "4800"]
    assert points["1200"]["hard + extra"]["mean"] == 0 and points["1200"]["hard + extra"]["n"] == 2
    assert points["4800"]["hard + extra"]["mean"] == pytest.approx(2 / 3)
    assert points["4800"]["extra"]["n"] == 2 and "medium" not in points["4800"]
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert md.read_text().splitlines()[2].startswith("| 1200 (n=3) | 0.333 [")
    with pytest.raises(SystemExit, match="the data size, a number"):
        main(["scaling", "--episodes", f"big={paths[1]}", "--out", str(png)])
