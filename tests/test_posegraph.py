"""The pose-graph map: odometry chains, loop closures, placement and the joint optimization."""

import pytest
import torch

from minav_core import posegraph as pg
from minav_core.config import MapConfig
from tests._places import episodes, loop_episode, place_codes


def test_compose_undoes_relative_pose():
    g = torch.Generator().manual_seed(0)
    a, b = (torch.rand(50, 3, generator=g, dtype=torch.float64) * 6 - 3 for _ in range(2))
    assert torch.allclose(pg.compose(a, pg.relative_pose(a, b)), torch.cat([b[:, :2], pg.wrap(b[:, 2:])], 1), atol=1e-9)


def test_exact_chains_and_closures_place_episodes_rigidly():
    truth, start, end = episodes(loop_episode(90, 2.0, 0.0), loop_episode(90, 2.0, 1.3), loop_episode(90, 2.0, 4.0))
    z = pg.relative_pose(truth[pg.odometry_steps(end)], truth[pg.odometry_steps(end) + 1])
    chains = pg.odometry_chains(z, start, end)
    assert chains[start.unique()].abs().max() == 0  # each episode starts at its own origin
    closures = pg.visual_closures(place_codes(truth), start, end, MapConfig())
    assert closures.shape[0] > 30
    placed, unplaced = pg.place_episodes(chains, torch.unique(start, return_inverse=True)[1], closures)
    assert unplaced == 0
    assert pg.aligned_errors(placed, truth).max() < 0.05
    # each chain alone is right, but not in one frame: the placement is what aligns them
    assert pg.aligned_errors(chains, truth).median() > 0.5


def test_closures_need_similar_neighbours_and_skip_near_frames_of_one_episode():
    truth, start, end = episodes(loop_episode(120, 2.0, 0.0))
    feat = place_codes(truth)
    cfg = MapConfig(closure_min_gap=20)
    pairs = pg.visual_closures(feat, start, end, cfg)
    assert pairs.shape[0] > 0 and bool((pairs[:, 1] - pairs[:, 0] >= 20).all())  # only the second lap's returns
    lap = (pairs[:, 1] - pairs[:, 0]) % 60
    assert bool(((lap <= 1) | (lap >= 59)).all())  # one lap apart: the same place
    scrambled = feat.clone()  # the second lap's odd frames seen 2 m away: no pair keeps both neighbours
    scrambled[61::2] = place_codes(truth[61::2] + torch.tensor([2.0, 0.0, 0.0], dtype=torch.float64))
    assert pg.visual_closures(scrambled, start, end, cfg).shape[0] == 0


def test_noisy_odometry_map_lands_near_the_truth():
    truth, start, end = episodes(loop_episode(150, 2.0, 0.0), loop_episode(150, 2.0, 2.0), loop_episode(150, 2.0, 3.5))
    odometry = pg.simulated_odometry(truth, end, relative_noise=0.2, seed=3)
    chains, episode = pg.odometry_chains(odometry, start, end), torch.unique(start, return_inverse=True)[1]
    closures = pg.visual_closures(place_codes(truth), start, end, MapConfig())
    placed, _ = pg.place_episodes(chains, episode, closures)
    graph = pg.build_map(place_codes(truth), start, end, odometry, MapConfig(iterations=30))
    assert torch.equal(graph.closures, closures)
    before, after = pg.aligned_errors(placed, truth).median(), pg.aligned_errors(graph.poses, truth).median()
    assert after < 0.1 and after < 0.5 * before  # the joint optimization removes the drift placement leaves


def test_odometry_of_the_wrong_length_is_named():
    truth, start, end = episodes(loop_episode(30, 2.0, 0.0))
    with pytest.raises(ValueError, match=r"odometry has shape \[28, 3\], expected \[29, 3\]"):
        pg.build_map(place_codes(truth), start, end, torch.zeros(28, 3))
