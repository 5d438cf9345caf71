"""Verifying a sighting (NavigatorConfig.verify_sightings): goal-category cells that one
frame labelled but the votes do not trust yet become a goal to look at again, for every
method alike. On the hand-made tv room of tests/test_goal_region.py, with ground-truth
labels, so that which frames show the tv is known."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from test_goal_region import START, tv_room  # tests/ is on sys.path under pytest

from datagen.spec import STOP
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator


def unlabelled(obs):
    return SimpleNamespace(depth_m=obs.depth_m, semantic=np.full_like(obs.semantic, -1), rgb=obs.rgb, pose=obs.pose)


@pytest.fixture
def room(scene_kit):
    scene, td, gt = tv_room(scene_kit())
    return SimpleNamespace(scene=scene, td=td, gt=gt)


def first_frame(room, **kw):
    nav = Navigator(NavigatorConfig(strategy="random", look_around_turns=0, **kw))
    sim = Simulator(room.scene, room.td, SimConfig(semantic_mode="gt"))
    nav.reset("tv")
    obs = sim.reset(START)
    action = nav.act(obs)
    return nav, sim, obs, action


def drive(room, steps: int, **kw) -> tuple[Navigator, list[str], list[int]]:
    """Modes and actions of up to `steps` steps of RandomExp with no look-around from START."""
    nav = Navigator(NavigatorConfig(strategy="random", look_around_turns=0, verify_sightings=True, **kw))
    sim = Simulator(room.scene, room.td, SimConfig(semantic_mode="gt"))
    nav.reset("tv")
    obs = sim.reset(START)
    modes, actions = [], []
    for _ in range(steps):
        actions.append(nav.act(obs))
        modes.append(nav.mode)
        if actions[-1] == STOP:
            break
        obs = sim.step(actions[-1])
    return nav, modes, actions


def test_one_frame_is_a_sighting_not_a_target(room):
    nav, _, _, _ = first_frame(room, verify_sightings=True)
    tv = nav.mapper.global_map[nav.goal_channel]
    assert tv.sum() >= 4 and int(nav.votes[nav.goal_channel - 2].max()) == 1
    assert not nav.target_mask().any()  # two votes needed
    s = nav.sighting_mask()
    assert s.any() and not (s & ~tv).any() and nav.mode == "verify"
    off, _, _, _ = first_frame(room, verify_sightings=False)
    assert not off.sighting_mask().any() and off.mode == "random"
    assert NavigatorConfig().verify_sightings  # the default (chosen on validation)


def test_a_sighting_seen_again_without_its_label_is_dropped(room):
    """Each unlabelled frame over the tv cells adds a band vote and no tv vote: after
    verify_max_misses (2) of them the cells are still a sighting, after 3 they are not."""
    nav, sim, obs, _ = first_frame(room, verify_sightings=True)
    blank = unlabelled(obs)
    for k in range(3):
        nav.mapper.update(blank.depth_m, blank.semantic, blank.pose)
        nav._vote(blank.semantic)
        assert nav.sighting_mask().any() == (k < 2)


def test_the_second_sighting_makes_it_the_goal_and_the_agent_stops(room):
    """With three votes needed, the first frames are sightings: the agent drives to look
    (mode "verify") until the tv is trusted, then goes for it and stops by it."""
    _, modes, _ = drive(room, 60, target_min_votes=3)
    assert modes[0] == "verify" and modes[-1] == "stop"
    assert set(modes) <= {"verify", "target", "stop"}


def test_a_sighting_reached_unconfirmed_is_checked(room):
    """Votes that can never trust (100 needed): the agent drives to the sighting, and once
    there (or blocked) its cells are checked and it explores on, never stopping."""
    nav, modes, actions = drive(room, 60, target_min_votes=100)
    assert len(actions) == 60 and STOP not in actions
    assert modes[0] == "verify" and nav.checked.any() and "random" in modes


def test_verify_max_misses_is_checked():
    with pytest.raises(ValueError, match="verify_max_misses"):
        NavigatorConfig(verify_max_misses=-1)
