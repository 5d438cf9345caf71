"""SemExp (issue 23): the policy's input against hand-set maps, the environment's reward
and step contract on hand-built houses, a tiny PPO run that beats random goals, the
export's round trip, checkpoints and resuming, and SemExp rows in the evaluator."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from datagen.explore.mapper import MapperConfig, SemanticMapper
from datagen.spec import STOP
from datagen.world.camera import Pose
from datagen.world.geodesic import target_distance_maps
from datagen.world.topdown import compute_topdown
from model.semexp_net import SemExpNet, SemExpNetConfig, load_semexp_export, save_semexp_export
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.agent.semexp import LearnedGoalPolicy, goal_cell, nearest_reachable, orientation_bin, semexp_input
from navigator.eval.episodes import EpisodeSpec
from navigator.rl.env import SemExpEnv, SemExpEnvConfig, make_house

SMALL_MAP = MapperConfig(local_size_cells=64)  # a 3.2 m window: a 14x cheaper network for the PPO tests


def _room(scene_kit, width_m: float, depth_m: float, chair_xy):
    kit = scene_kit()
    t = 0.1
    kit.floor(0, 0, width_m, depth_m)
    for box in ((0, 0, width_m, t), (0, depth_m - t, width_m, depth_m), (0, 0, t, depth_m), (width_m - t, 0, width_m, depth_m)):
        kit.wall(*box)
    kit.obj("chair", chair_xy, (0.45, 0.5, 0.9))
    scene = kit.build()
    td = compute_topdown(scene)
    return make_house(7, scene, td, target_distance_maps(scene, td))


def _west_starts(house, max_x_m: float):
    """The house with episode starts only west of max_x_m (its `near` map inf elsewhere)."""
    near = house.near.copy()
    cols = np.arange(near.shape[-1])
    x = house.topdown.grid.origin_xy_m[0] + (cols + 0.5) * house.topdown.grid.cell_size_m
    near[:, :, x > max_x_m] = np.inf
    return dataclasses.replace(house, near=near)


# ----------------------------------------------------------------------------- the policy's input
def test_semexp_input_against_hand_set_maps():
    cfg = MapperConfig(local_size_cells=8, global_size_cells=32)
    m = SemanticMapper(cfg)
    pose = Pose(0.0, 0.0, 97.0)
    m.reset(pose)
    g = m.global_map
    r, c = m.agent_cell(pose)
    assert (r, c) == (16, 16)
    g[0, 13, 14] = True  # an obstacle inside the local window (rows 12..19)
    g[1, 12:20, 12:20] = True  # explored: exactly the local window
    g[2 + 3, 15, 17] = True  # a bed cell (channel 2 + category 3)
    g[0, 2, 3] = True  # an obstacle outside the local window, inside the 16-cell wide one
    visited = np.zeros(g.shape[1:], bool)
    visited[10, 10] = True
    q = semexp_input(m, visited, pose, goal_index=4)
    assert q.maps.shape == (23, 8, 8) and q.maps.dtype == np.uint8
    assert q.origin_rc == (12, 12) and q.goal == 4 and q.orientation == 19  # 97 deg // 5
    assert q.maps[0].sum() == 1 and q.maps[0, 1, 2]
    assert q.maps[1].all()
    here = np.zeros((8, 8), bool)
    here[2:7, 2:7] = True  # the 5 x 5 block around (16, 16), local (4, 4)
    assert (q.maps[2] == here).all()
    assert not q.maps[3].any()  # (10, 10) lies outside the local window
    assert q.maps[8 + 3, 3, 5] and q.maps[8:].sum() == 1
    # channels 4-7: the 16 x 16 window of global rows/cols 8..23 (centred on the local one), pooled 2 x 2:
    # the obstacle at (13, 14) pools to (2, 3); the one at (2, 3) lies outside
    assert q.maps[4].sum() == 1 and q.maps[4, 2, 3]
    pooled = np.zeros((4, 16, 16), bool)
    pooled[0] = g[0, 8:24, 8:24]
    pooled[1] = g[1, 8:24, 8:24]
    hb = np.zeros((32, 32), bool)
    hb[14:19, 14:19] = True
    pooled[2] = hb[8:24, 8:24]
    pooled[3] = visited[8:24, 8:24]
    expect = pooled.reshape(4, 8, 2, 8, 2).max(axis=(2, 4))
    assert (q.maps[4:8] == expect).all()
    assert q.maps[7, 1, 1]  # visited (10, 10) -> window (2, 2) -> pooled (1, 1)


def test_orientation_bins_and_goal_cells():
    assert [orientation_bin(h) for h in (0.0, 4.99, 5.0, 359.9, 360.0, -5.0)] == [0, 0, 1, 71, 0, 71]
    assert goal_cell((0.0, 0.0), 240) == (120, 120)
    assert goal_cell((50.0, -50.0), 240) == (239, 0)  # capped at S - 1
    assert goal_cell((math.log(3.0), 0.0), 240) == (180, 120)  # sigmoid = 0.75
    with pytest.raises(ValueError, match="not finite"):
        goal_cell((math.nan, 0.0), 240)


def test_an_unreachable_goal_gives_way_to_the_nearest_reachable_cell():
    reach = np.full((10, 10), np.inf, np.float32)
    reach[2:5, 2:5] = 1.0  # what the agent at (3, 3) can reach
    reach[3, 3] = 0.0
    assert nearest_reachable(reach, (3, 9), (3, 3), min_m=0.5) == (3, 4)
    assert nearest_reachable(reach, (9, 9), (3, 3), min_m=0.5) == (4, 4)
    assert nearest_reachable(reach, (3, 3.4), (3, 3), min_m=0.5) is None  # the agent is as near as it gets
    assert nearest_reachable(np.full((4, 4), np.inf), (0, 0), (2, 2), min_m=0.5) is None


# ----------------------------------------------------------------------------- the environment
def test_reward_is_the_drop_of_the_geodesic_distance(scene_kit):
    house = _room(scene_kit, 8.0, 3.0, (7.4, 1.5))
    env = SemExpEnv(SemExpEnvConfig(world="small", explored_reward_per_m2=0.0, semantics="gt_map"), houses=lambda rng: house)
    spec = EpisodeSpec(0, house.key, "chair", (1.0, 1.5, 180.0), 4.9)
    env.reset(seed=0, options={"episode": spec, "house": house})
    gt, grid = house.gt[0], house.topdown.grid

    def d_m(pose):  # the geodesic to the success region, read off the ground truth by hand
        r, c = grid.cell_index(np.array([pose.x_m, pose.y_m]))
        return max(float(gt[r, c]) - 1.0, 0.0)

    before = env.sim.pose
    # the chair stands ~6 m east in an open room: the geodesic is the straight line to its face
    assert d_m(before) == pytest.approx(7.4 - 0.225 - 1.0 - 1.0, abs=0.08)
    _, reward, *_ = env.step(np.array([0.0, 5.0]))  # the window's east edge
    after = env.sim.pose
    assert after.x_m > before.x_m + 0.5, "the agent did not drive towards the east goal"
    assert reward == pytest.approx(0.1 * (d_m(before) - d_m(after)), abs=1e-6)
    assert reward == pytest.approx(0.1 * (after.x_m - before.x_m), abs=0.02)  # straight east, open floor


def test_explored_reward_and_success_reward(scene_kit):
    house = _room(scene_kit, 8.0, 3.0, (7.4, 1.5))
    cfg = SemExpEnvConfig(world="small", geodesic_reward_per_m=0.0, explored_reward_per_m2=0.02, success_reward=2.5, semantics="gt_map")
    env = SemExpEnv(cfg, houses=lambda rng: house)
    env.reset(seed=0, options={"episode": EpisodeSpec(0, house.key, "chair", (4.0, 1.5, 180.0), 1.9), "house": house})
    explored0 = np.count_nonzero(env.nav.mapper.global_map[1]) * 0.05**2
    total, done, info = 0.0, False, {}
    while not done:
        _, r, term, trunc, info = env.step(np.array([0.0, 5.0]))
        total += r
        done = term or trunc
    explored1 = np.count_nonzero(env.nav.mapper.global_map[1]) * 0.05**2
    assert info["is_success"] and term
    assert total == pytest.approx(0.02 * (explored1 - explored0) + 2.5, abs=1e-6)


def test_step_contract_25_low_level_steps_or_the_end(scene_kit):
    house = _room(scene_kit, 12.0, 6.0, (11.4, 5.4))
    env = SemExpEnv(SemExpEnvConfig(world="small", max_steps=120, semantics="gt_map"), houses=lambda rng: house)
    obs, info = env.reset(seed=3, options={"episode": EpisodeSpec(0, house.key, "chair", (1.0, 1.0, 180.0), 9.0), "house": house})
    assert env.nav.step == 11, "the first query comes after the 11 turns of the look-around"
    assert obs["map"].shape == (23, 240, 240) and env.observation_space.contains(obs)
    frames, done = [], False
    while not done:
        obs, _, term, trunc, info = env.step(np.array([-5.0, -5.0]))  # the window's corner: often unreachable
        frames.append(info["frames"])
        done = term or trunc
        assert env.observation_space.contains(obs)
    assert all(f == 25 for f in frames[:-1]) and 1 <= frames[-1] <= 25
    assert sum(frames) + 11 == info["steps"]
    if trunc:
        assert info["steps"] == 120 and not info["is_success"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_the_long_term_goal_is_the_sigmoid_cell_of_the_queried_window(scene_kit):
    house = _room(scene_kit, 8.0, 3.0, (7.4, 1.5))
    nav = Navigator(NavigatorConfig(strategy="semexp", look_around_turns=0), map_override=None)
    from datagen.world.simulator import SimConfig, Simulator

    sim = Simulator(house.scene, house.topdown, SimConfig())
    nav.reset("chair")
    nav.observe(sim.reset(Pose(1.0, 1.5, 0.0)))
    assert nav.long_term_goal_due
    with pytest.raises(RuntimeError, match="long-term goal is due"):
        nav.decide()
    q = nav.semexp_query()
    goal = nav.set_long_term_goal((0.0, math.log(3.0)), q)  # 3 m east of the agent, inside the room
    assert goal == (q.origin_rc[0] + 120, q.origin_rc[1] + 180)
    assert nav.decide() != STOP and nav.mode == "semexp"


# ----------------------------------------------------------------------------- learning
def test_a_tiny_ppo_run_beats_random_goals(scene_kit):
    """A 9 x 1.6 m corridor, the chair at its east end, starts at its west end. PPO learns,
    from 512 one-decision episodes (8 steps each: the reward is the progress a goal gives),
    to put its goals east; in full episodes (56 steps) that policy reaches the chair far
    more often than random goals. A 40x higher learning rate than SemExp's and a short
    horizon, so that the test learns in under a minute; the real run's settings are SemExp's."""
    from navigator.rl.train import SemExpTrainConfig, make_ppo, make_vec_env

    house = _west_starts(_room(scene_kit, 9.0, 1.6, (8.6, 0.8)), 1.5)
    nav = NavigatorConfig(strategy="semexp", look_around_turns=0, semexp_every_steps=8, mapper=SMALL_MAP)
    ecfg = SemExpEnvConfig(world="small", semantics="gt_map", max_steps=56, navigator=nav, explored_reward_per_m2=0.0)
    cfg = SemExpTrainConfig(env=dataclasses.replace(ecfg, max_steps=8), n_envs=2, vec_env="dummy", n_steps=16, batch_size=16,
                            n_epochs=10, learning_rate=1e-3, gamma=0.5)

    def score(policy, n: int = 16) -> tuple[float, float]:
        env = SemExpEnv(ecfg, lambda rng: house)
        rets, succ = [], []
        for i in range(n):
            obs, _ = env.reset(seed=1000 + i)
            ret, done = 0.0, False
            while not done:
                obs, r, term, trunc, info = env.step(policy(obs))
                ret, done = ret + r, term or trunc
            rets.append(ret)
            succ.append(info["is_success"])
        return float(np.mean(rets)), float(np.mean(succ))

    rng = np.random.default_rng(0)
    random_ret, random_sr = score(lambda o: rng.uniform(-5, 5, 2))
    torch.manual_seed(0)
    model = make_ppo(cfg, make_vec_env(cfg, 0, lambda rng: house), None)
    model.learn(total_timesteps=16 * 2 * 16)
    ret, sr = score(lambda o: model.predict(o, deterministic=True)[0])
    assert sr >= random_sr + 0.25, f"trained success {sr:.2f} vs random goals {random_sr:.2f}"
    assert ret > random_ret, f"trained return {ret:.3f} vs random goals {random_ret:.3f}"


def test_the_export_round_trip_gives_the_policys_mean(tmp_path, scene_kit):
    from navigator.rl.policy import to_semexp_net
    from navigator.rl.train import SemExpTrainConfig, make_ppo, make_vec_env

    house = _room(scene_kit, 8.0, 3.0, (7.4, 1.5))
    nav = NavigatorConfig(strategy="semexp", mapper=SMALL_MAP)
    ecfg = SemExpEnvConfig(world="small", semantics="gt_map", navigator=nav)
    cfg = SemExpTrainConfig(env=ecfg, n_envs=1, vec_env="dummy", n_steps=4, batch_size=4)
    model = make_ppo(cfg, make_vec_env(cfg, 0, lambda rng: house), None)
    with torch.no_grad():  # move the weights off their initialisation
        for p in model.policy.parameters():
            p.add_(0.01 * torch.randn_like(p))
    save_semexp_export(to_semexp_net(model.policy), tmp_path / "semexp", {"note": "test"})
    net, doc = load_semexp_export(tmp_path / "semexp")
    assert doc["network"]["map_size_cells"] == 64 and doc["provenance"] == {"note": "test"}
    env = SemExpEnv(ecfg, lambda rng: house)
    obs, _ = env.reset(seed=1)
    obs_t, _ = model.policy.obs_to_tensor(obs)
    with torch.no_grad():
        dist = model.policy.get_distribution(obs_t)
        sb3_mean = dist.distribution.mean[0].numpy()
        value = model.policy.predict_values(obs_t)[0, 0].item()
    policy = LearnedGoalPolicy(str(tmp_path / "semexp"))
    q = env.nav.semexp_query()
    assert np.allclose(policy(q), sb3_mean, atol=1e-5)
    mean, v = net(torch.from_numpy(q.maps)[None], torch.tensor([q.orientation]), torch.tensor([q.goal]))
    assert v.item() == pytest.approx(value, abs=1e-5)
    assert torch.allclose(net.log_std, model.policy.log_std.detach())
    (tmp_path / "semexp" / "model.safetensors").write_bytes(b"x")
    with pytest.raises(ValueError, match="sha256"):
        load_semexp_export(tmp_path / "semexp")
    with pytest.raises(ValueError, match="map_size_cells"):
        SemExpNetConfig(map_size_cells=8)
    with pytest.raises(ValueError, match="expected"):
        SemExpNet(SemExpNetConfig(map_size_cells=64))(torch.zeros(1, 23, 32, 32), torch.zeros(1), torch.zeros(1))


def test_training_checkpoints_resumes_and_exports(tmp_path, scene_kit):
    from safetensors.torch import load_file

    from navigator.rl.train import SemExpTrainConfig, latest_checkpoint, train

    house = _west_starts(_room(scene_kit, 9.0, 4.0, (8.6, 2.0)), 1.5)
    nav = NavigatorConfig(strategy="semexp", look_around_turns=0, semexp_every_steps=8, mapper=SMALL_MAP)
    ecfg = SemExpEnvConfig(world="small", semantics="gt_map", max_steps=40, navigator=nav)
    cfg = SemExpTrainConfig(env=ecfg, out=str(tmp_path / "run"), export_dir=str(tmp_path / "export"), total_frames=300,
                            n_envs=2, vec_env="dummy", n_steps=8, batch_size=16, checkpoint_every_frames=150,
                            val_every_frames=10**6, val_houses=1, val_episodes_per_house=1)
    first = train(cfg, progress=False, houses=lambda rng: house)
    assert first["frames"] >= 300 and first["timesteps"] >= 1
    ckpt = latest_checkpoint(cfg.out)
    state = json.loads((ckpt / "state.json").read_text())
    assert state["frames"] == first["frames"] and ckpt.name == f"frames_{first['frames']}"
    assert len(list((tmp_path / "run" / "checkpoints").iterdir())) >= 2  # every 150 frames and at the end
    weights = load_file(str(ckpt / "policy.safetensors"))
    assert any(".trunk.linear1." in k for k in weights) and "log_std" in weights
    # one validation at the end of the budget (procedural val house 0), and the export
    assert len(first["val"]) == 1 and 0.0 <= first["val"][0]["spl"] <= 1.0
    net, doc = load_semexp_export(tmp_path / "export")
    assert doc["provenance"]["frames"] == first["frames"]
    with pytest.raises(FileExistsError, match="--resume"):
        train(cfg, progress=False, houses=lambda rng: house)
    more = dataclasses.replace(cfg, total_frames=600)
    second = train(more, resume=True, progress=False, houses=lambda rng: house)
    assert second["frames"] >= 600 and second["timesteps"] > first["timesteps"]
    assert second["updates"] > first["updates"]
    assert (tmp_path / "run" / "tb").is_dir()
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(dataclasses.replace(cfg, out=str(tmp_path / "empty")), resume=True, progress=False, houses=lambda rng: house)
    # a resume with settings other than the run's is refused, naming them; nothing is written
    before = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir())
    other = dataclasses.replace(more, learning_rate=1e-4, env=dataclasses.replace(ecfg, max_steps=50))
    with pytest.raises(ValueError, match=r"other settings \(env.max_steps: 40 -> 50, learning_rate: 2.5e-05 -> 0.0001\)"):
        train(other, resume=True, progress=False, houses=lambda rng: house)
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir()) == before
    # keep_checkpoints: only the newest n stay, the latest whole
    kept = dataclasses.replace(more, total_frames=900, keep_checkpoints=1)
    third = train(kept, resume=True, progress=False, houses=lambda rng: house)
    (only,) = (tmp_path / "run" / "checkpoints").iterdir()
    assert only.name == f"frames_{third['frames']}" and json.loads((only / "state.json").read_text())["frames"] == third["frames"]
    assert json.loads((only / "state.json").read_text())["settings"] == kept.run_settings()
    with pytest.raises(ValueError, match="keep_checkpoints must be an integer >= 0"):
        dataclasses.replace(cfg, keep_checkpoints=-1)


# ----------------------------------------------------------------------------- the evaluator
def test_semexp_rows_in_the_evaluator(tmp_path, learned_baseline_rows):
    save_semexp_export(SemExpNet().eval(), tmp_path / "semexp")
    learned_baseline_rows("SemExp", "--semexp-export", tmp_path / "semexp", max_steps=40)


def test_runs_without_semexp_compare_as_before_its_setting_existed():
    from navigator.eval.records import comparable, differences

    old = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "predict_every_steps": 4}}}
    new = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "predict_every_steps": 4, "semexp_every_steps": 25}}}
    assert differences(comparable(old), comparable(new)) == []
    with_semexp = {"settings": {**new["settings"], "methods": ["SemExp"]}}
    other = {"settings": {"methods": ["SemExp"], "navigator": {**new["settings"]["navigator"], "semexp_every_steps": 10}}}
    assert differences(comparable(with_semexp), comparable(other)) != []
