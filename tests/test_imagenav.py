import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import memnav.envs  # noqa: F401  (registers memnav/ImageNav-v0)
from memnav.envs.episodes import Episode, save_episodes
from memnav.envs.imagenav import ImageNavConfig, ImageNavEnv, soft_spl, spl
from memnav.envs.motion import Action
from memnav.envs.oracle import follower_for
from memnav.eval.oracle_run import run_oracle

SMALL = dict(scenes=("house_000003", "house_000008"), episodes_per_scene=4,
             difficulties=("easy", "medium"))


@pytest.fixture(scope="module")
def env():
    e = ImageNavEnv(ImageNavConfig(**SMALL))
    yield e
    e.close()


def test_passes_gymnasium_env_checker():
    e = gym.make("memnav/ImageNav-v0", config=ImageNavConfig(**SMALL)).unwrapped
    check_env(e, skip_render_check=True)
    e.close()


def test_observation_and_info(env):
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert obs["rgb"].shape == (4, 128, 128, 3) and obs["goal"].dtype == np.uint8
    assert obs["goal"].std() > 5 and not np.array_equal(obs["rgb"], obs["goal"])
    for key in ("distance_to_goal", "success", "spl", "soft_spl", "path_length", "collisions",
                "episode_id", "scene_id", "difficulty", "pose"):
        assert key in info, key
    assert "pose" not in obs


def test_shaping_rewards_telescope(env):
    cfg = env.config
    _, info = env.reset(seed=2)
    d0 = info["distance_to_goal"]
    rng = np.random.default_rng(0)
    total, steps = 0.0, 0
    for _ in range(60):
        _, r, term, trunc, info = env.step(int(rng.choice([1, 1, 2, 3])))
        total += r
        steps += 1
        if term or trunc:
            break
    shaping = total - steps * cfg.slack_reward
    assert shaping == pytest.approx(d0 - info["distance_to_goal"], abs=1e-9)


def test_best_progress_pays_only_new_closest_approaches():
    env = ImageNavEnv(ImageNavConfig(**SMALL, progress_mode="best", render_observations=False))
    _, info = env.reset(seed=2)
    d0 = best = info["distance_to_goal"]
    rng = np.random.default_rng(0)
    total, retreats = 0.0, 0
    for _ in range(80):
        _, r, term, trunc, info = env.step(int(rng.choice([1, 1, 2, 3])))
        d = info["distance_to_goal"]
        shaping = r - env.config.slack_reward
        assert shaping == pytest.approx(max(0.0, best - d), abs=1e-9) and shaping >= 0
        retreats += d > best
        best = min(best, d)
        total += shaping
        if term or trunc:
            break
    assert retreats > 0  # the walk did move away somewhere: that cost nothing
    assert total == pytest.approx(d0 - best, abs=1e-9)
    with pytest.raises(ValueError, match="progress_mode.*'sideways'"):
        ImageNavConfig(**SMALL, progress_mode="sideways")


def test_goal_direction_labels_agree_with_the_oracle():
    env = ImageNavEnv(ImageNavConfig(**SMALL, goal_direction_info=True, render_observations=False))
    half_turn = math.radians(env.config.motion.turn_angle) / 2
    _, info = env.reset(seed=4)
    checked = {int(Action.MOVE_FORWARD): 0, int(Action.TURN_LEFT): 0, int(Action.TURN_RIGHT): 0}
    for _ in range(3):
        follower = follower_for(env)
        for _ in range(200):
            a = follower.act(env.pose)
            angle = math.atan2(info["goal_sin"], info["goal_cos"])
            assert info["goal_cos"] ** 2 + info["goal_sin"] ** 2 == pytest.approx(1.0)
            if a == Action.MOVE_FORWARD:  # the oracle walks only when facing its waypoint
                assert abs(angle) <= half_turn + 1e-9
            elif a == Action.TURN_LEFT:  # yaw grows counter-clockwise
                assert angle > half_turn
            elif a == Action.TURN_RIGHT:
                assert angle < -half_turn
            checked[a] = checked.get(a, 0) + 1
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        _, info = env.reset()
    assert all(n > 0 for n in checked.values()), checked
    ep = env.episode  # standing on the goal: no direction to learn
    at_goal = Episode("at_goal", ep.scene_id, start=(ep.goal[0], ep.goal[1], 0.0), goal=ep.goal,
                      geodesic_distance=0.0, difficulty="easy")
    _, info = env.reset(options={"episode": at_goal})
    assert (info["goal_cos"], info["goal_sin"]) == (0.0, 0.0)
    assert "goal_cos" not in ImageNavEnv(ImageNavConfig(**SMALL, render_observations=False)
                                         ).reset(seed=0)[1]


def test_success_needs_stop_near_goal(env):
    obs, info = env.reset(seed=3)
    ep = env.episode
    near = Episode("near", ep.scene_id, start=(ep.goal[0], ep.goal[1], 0.0), goal=ep.goal,
                   geodesic_distance=0.0, difficulty="easy")
    env.reset(options={"episode": near})
    _, r, term, trunc, info = env.step(Action.STOP)
    assert term and not trunc and info["success"] and info["spl"] == 1.0
    assert r == pytest.approx(env.config.success_reward + env.config.slack_reward)
    env.reset(options={"episode": ep})  # far from the goal: STOP fails
    _, r, term, _, info = env.step(Action.STOP)
    assert term and not info["success"] and info["spl"] == 0.0
    assert r == pytest.approx(env.config.slack_reward)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(Action.MOVE_FORWARD)


def test_an_episodes_own_radius_decides_success(env):
    """A file's ``goals[0].radius`` is honoured; ``None`` falls back to success_distance."""
    env.reset(seed=3)
    ep = env.episode
    d0 = env.unwrapped._d0
    for radius, wins in ((d0 + 0.5, True), (None, d0 < env.config.success_distance)):
        env.reset(options={"episode": Episode("r", ep.scene_id, ep.start, ep.goal,
                                              ep.geodesic_distance, "easy", goal_radius=radius)})
        assert env.success_radius == (radius or env.config.success_distance)
        *_, info = env.step(Action.STOP)
        assert info["success"] == wins
    assert d0 > env.config.success_distance  # so the two cases differ


@pytest.mark.parametrize("action", [1.7, 0.5, 2.0, np.array([1, 2]), np.array([1]), "1", True,
                                    4, -1])
def test_non_integer_actions_are_refused(env, action):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected an integer in 0\.\.3"):
        env.step(action)
    _, _, term, _, _ = env.step(np.int64(Action.TURN_LEFT))  # NumPy integers are actions
    assert not term


def test_truncation_after_max_steps():
    e = ImageNavEnv(ImageNavConfig(**SMALL, max_steps=5, render_observations=False))
    e.reset(seed=0)
    for k in range(5):
        _, _, term, trunc, _ = e.step(Action.TURN_LEFT)
        assert not term and trunc == (k == 4)
    e.close()


def test_spl_and_soft_spl_formulas():
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 3.0) == 1.0
    assert spl(False, 4.0, 4.0) == 0.0
    assert soft_spl(1.0, 4.0, 4.0, 8.0) == pytest.approx(0.75 * 0.5)
    assert soft_spl(6.0, 4.0, 4.0, 2.0) == 0.0  # moved away: no progress credit
    assert soft_spl(0.0, 4.0, 4.0, 4.0) == 1.0


def test_episodes_grouped_by_scene_and_scene_kept():
    e = ImageNavEnv(ImageNavConfig(**{**SMALL, "episodes_per_scene": 3},
                                   render_observations=True))
    scenes, renderers, models = [], [], []
    e.reset(seed=0)
    for _ in range(9):
        scenes.append(e.episode.scene_id)
        renderers.append(e._renderer)
        models.append(e.scene.model)
        e.reset()
    runs = [scenes[i:i + 3] for i in range(0, 9, 3)]
    assert all(len(set(r)) == 1 for r in runs), scenes
    assert runs[0][0] != runs[1][0]
    assert len({id(r) for r in renderers}) == 1  # one renderer, models swapped on switch
    assert models[0] is models[1] is models[2] and models[2] is not models[3]
    e.close()


def test_seeded_resets_repeat_the_stream():
    e = ImageNavEnv(ImageNavConfig(**SMALL, render_observations=False))
    ids = []
    for _ in range(2):
        e.reset(seed=7)
        ids.append([e.episode.episode_id] + [e.reset()[1]["episode_id"] for _ in range(3)])
    assert ids[0] == ids[1]
    e.close()


def test_episodes_from_a_file_and_bad_episodes(tmp_path, env):
    env.reset(seed=0)
    ep = env.episode
    path = save_episodes([ep], tmp_path / "eps.json.gz")
    e = ImageNavEnv(ImageNavConfig(episodes_file=str(path), render_observations=False))
    _, info = e.reset(seed=0)
    assert info["episode_id"] == ep.episode_id
    bad = Episode("bad-1", ep.scene_id, start=(-50.0, -50.0, 0.0), goal=ep.goal,
                  geodesic_distance=1.0, difficulty="easy")
    with pytest.raises(ValueError, match=r"episode 'bad-1'.*start .* off the navigable"):
        e.reset(options={"episode": bad})
    bad.start, bad.goal = ep.start, (-50.0, -50.0, 0.0)
    with pytest.raises(ValueError, match=r"episode 'bad-1'.*goal .* unreachable"):
        e.reset(options={"episode": bad})
    unknown = Episode("bad-2", "nowhere", start=ep.start, goal=ep.goal, geodesic_distance=1.0,
                      difficulty="easy")
    with pytest.raises(ValueError, match="scene 'nowhere'"):
        e.reset(options={"episode": unknown})
    e.close()


def test_oracle_reaches_goals():
    e = ImageNavEnv(ImageNavConfig(scenes=("house_000000", "house_000005"),
                                   episodes_per_scene=15, render_observations=False,
                                   difficulties=("easy", "medium", "hard")))
    result = run_oracle(e, 30, seed=0)
    assert result["success"] >= 0.98 and result["spl"] >= 0.9
    e.close()


def test_oracle_aims_down_the_field_from_anywhere():
    # a walled room with a pillar, the goal behind it: from every point of every cell (near
    # the pillar's corners the straight line to the next cell can graze it) the waypoint lies
    # down the field -- never the agent's own cell centre, which would point anywhere
    from memnav.envs.navgrid import GridConfig, NavGrid
    from memnav.envs.oracle import ShortestPathFollower

    occupied = np.zeros((30, 30), bool)
    occupied[[0, -1]], occupied[:, [0, -1]] = True, True
    occupied[10:20, 12:16] = True
    grid = NavGrid(occupied, (0.0, 0.0), GridConfig(resolution=0.1, agent_radius=0.0))
    goal = grid.to_world(15, 25)
    field = grid.distance_field(*goal).filled(np.inf)
    f = ShortestPathFollower(grid, field, goal, turn_angle=10.0, stop_distance=0.5)
    offsets = np.linspace(-0.45, 0.45, 4) * grid.res
    checked = 0
    for i, j in np.argwhere(grid.island):
        if (i, j) == grid.to_cell(*goal):
            continue
        cx, cy = grid.to_world(i, j)
        for dx in offsets:
            for dy in offsets:
                tx, ty = f.target(cx + dx, cy + dy)
                assert (tx, ty) != (cx, cy), (i, j, dx, dy)
                assert f.field[grid.to_cell(tx, ty)] < f.field[i, j]
                checked += 1
    assert checked > 10_000


def test_oracle_follows_the_geodesic(env):
    env.reset(seed=5)
    f = follower_for(env)
    d0 = env.goal_field[env.scene.grid.to_cell(env.pose.x, env.pose.y)]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(f.act(env.pose))
        done = term or trunc
    assert info["success"]
    # the path walked is no longer than the geodesic (it stops up to 1 m short) + 15 %
    assert info["path_length"] <= 1.15 * d0
    assert math.isfinite(info["distance_to_goal"])


def test_expert_action_is_the_followers_and_reaches_the_goal(monkeypatch):
    """``info["expert_action"]`` is the shortest-path follower's next action from the returned
    state (a fresh follower agrees at every step), and following it succeeds."""
    env = ImageNavEnv(ImageNavConfig(**SMALL, expert_action=True, render_observations=False))
    _, info = env.reset(seed=3)
    successes = 0
    for _ in range(3):
        for _ in range(200):
            assert info["expert_action"] == follower_for(env).act(env.pose)
            _, _, term, trunc, info = env.step(info["expert_action"])
            if term or trunc:
                break
        successes += info["success"]
        _, info = env.reset()
    assert successes == 3
    assert "goal_cos" not in info  # the direction labels stay off unless asked for
    env.close()


@pytest.mark.parametrize("fraction", [0.8, 0.4])
def test_the_expert_stops_under_its_fraction_of_the_radius(fraction):
    """Following ``info["expert_action"]`` ends every episode with a STOP under
    ``expert_stop_fraction`` x the success distance, and no earlier: before the STOP the
    geodesic distance was never under it."""
    env = ImageNavEnv(ImageNavConfig(scenes=("house_000000", "house_000005"),
                                     episodes_per_scene=6, render_observations=False,
                                     difficulties=("easy", "medium", "hard"),
                                     expert_action=True, expert_stop_fraction=fraction))
    _, info = env.reset(seed=0)
    for _ in range(8):
        seen = [info["distance_to_goal"]]
        while True:
            action = info["expert_action"]
            _, _, term, trunc, info = env.step(action)
            if term or trunc:
                break
            seen.append(info["distance_to_goal"])
        assert term and action == Action.STOP and info["success"]
        assert seen[-1] < fraction * env.success_radius  # it stopped under the fraction
        assert min(seen[:-1], default=np.inf) >= fraction * env.success_radius  # not before
        _, info = env.reset()
    env.close()


def test_the_expert_stop_fraction_must_be_a_fraction():
    for bad in (0.0, -0.5, 1.5):
        with pytest.raises(ValueError, match="expert_stop_fraction"):
            ImageNavConfig(**SMALL, expert_stop_fraction=bad)


def test_an_env_keeps_recent_scenes_built(monkeypatch):
    """Returning to a scene within ``scene_cache`` reuses its build; past it, it is rebuilt."""
    from memnav.envs import imagenav

    loads = []
    real = imagenav.Scene.load
    monkeypatch.setattr(imagenav.Scene, "load",
                        staticmethod(lambda sid, *a: loads.append(sid) or real(sid, *a)))
    config = ImageNavConfig(scenes=("house_000003", "house_000008", "house_000005"),
                            episodes_per_scene=1, difficulties=("easy",), shuffle_scenes=False,
                            render_observations=False, scene_cache=2)
    env = ImageNavEnv(config)
    env.reset(seed=0)
    for _ in range(5):
        env.reset()
    # order 3, 8, 5, 3, 8, 5: with two kept, every return comes after another two scenes
    assert loads == ["house_000003", "house_000008", "house_000005"] * 2
    env = ImageNavEnv(config, scenes=("house_000003", "house_000008"))
    loads.clear()
    env.reset(seed=0)
    for _ in range(5):
        env.reset()
    assert loads == ["house_000003", "house_000008"]


def test_consecutive_episodes_of_a_house_have_their_own_starts():
    """One start per episode by default; ``goals_per_start`` 10 lets the 8 episodes a house
    serves in a row share one start (correlated episodes, too narrow an interval)."""
    def starts(**kw) -> set:
        env = ImageNavEnv(ImageNavConfig(**{**SMALL, "episodes_per_scene": 8,
                                            "difficulties": ("easy", "medium")},
                                         render_observations=False, **kw))
        env.reset(seed=0)
        out = set()
        for _ in range(8):
            out.add(tuple(round(v, 6) for v in env.episode.start[:2]))
            env.reset()
        return out

    assert len(starts()) == 8
    assert len(starts(goals_per_start=10)) == 1
    with pytest.raises(ValueError, match="goals_per_start"):
        ImageNavConfig(**SMALL, goals_per_start=0)


def test_fewer_episodes_per_house_than_bins_is_named_and_draws_the_first_bins_only():
    """Bins fill in order per house: one episode per house over easy + medium is always easy,
    which a houses-count experiment would not notice (the 1,200-house clone of 2026-12-21, 9baaa89)."""
    import warnings
    from dataclasses import replace

    with pytest.warns(UserWarning, match=r"episodes_per_scene 1 < 2 difficulties.*\['easy'\]"):
        config = ImageNavConfig(scenes=("house_000003", "house_000008"), episodes_per_scene=1,
                                difficulties=("easy", "medium"), shuffle_scenes=False,
                                render_observations=False)

    def served(env: ImageNavEnv, n: int = 4) -> list[str]:
        """The difficulties of the first n episodes the env serves."""
        env.reset(seed=0)
        out = [env.episode.difficulty]
        for _ in range(n - 1):
            env.reset()
            out.append(env.episode.difficulty)
        return out

    assert served(ImageNavEnv(config)) == ["easy"] * 4
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # two per house cover both bins: no warning
        env = ImageNavEnv(replace(config, episodes_per_scene=2))
    assert sorted(served(env)) == ["easy", "easy", "medium", "medium"]
