"""The pose-graph map: odometry chains, loop closures, placement and the joint optimization."""

import math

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
    placed, mapped = pg.place_episodes(chains, torch.unique(start, return_inverse=True)[1], closures)
    assert bool(mapped.all())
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


def test_a_wider_closure_window_drops_pairs_whose_farther_neighbours_differ():
    truth, start, end = episodes(loop_episode(120, 2.0, 0.0))
    feat = place_codes(truth)
    # every 4th frame of lap 2 elsewhere
    feat[60::4] = place_codes(truth[60::4] + torch.tensor([2.0, 0.0, 0.0], dtype=torch.float64))
    near, wide = (pg.visual_closures(feat, start, end, MapConfig(closure_window=w)) for w in (1, 2))
    assert near.shape[0] > 0 and bool((near[:, 1] % 4 == 2).all())  # only pairs whose +-1 neighbours are intact
    assert wide.shape[0] == 0  # their +-2 neighbours are the moved frames
    exact = pg.visual_closures(place_codes(truth), start, end, MapConfig(closure_window=2))
    window_1 = pg.visual_closures(place_codes(truth), start, end, MapConfig())
    assert exact.shape[0] > 0 and set(map(tuple, exact.tolist())) <= set(map(tuple, window_1.tolist()))


def test_a_look_alike_view_that_the_motion_around_it_does_not_confirm_is_no_closure():
    """Three frames of a lap far away look like the first lap's: the appearance check takes their
    middle pair, but no closure nearby moves as it does; the first two laps' closures confirm each other."""
    lap_step = 2 * math.pi / 60
    truth, start, end = episodes(loop_episode(90, 2.0, 0.0), loop_episode(90, 2.0, 13 * lap_step),
                                 loop_episode(90, 0.8, 0.0, centre=(10.0, 0.0)))
    feat = place_codes(truth)
    feat[200:203] = feat[10:13]
    closures = pg.visual_closures(feat, start, end, MapConfig())
    look_alike = (closures[:, 0] < 180) & (closures[:, 1] >= 180)
    assert look_alike.any() and (~look_alike).sum() > 30  # the middle frame, once per time its place is seen
    t = pg.odometry_steps(end)
    chains = pg.odometry_chains(pg.relative_pose(truth[t], truth[t + 1]), start, end)
    kept = pg.consistent_closures(closures, chains, start, MapConfig())
    assert not bool(((kept[:, 0] < 180) & (kept[:, 1] >= 180)).any()) and kept.shape[0] >= 0.9 * (~look_alike).sum()
    assert torch.equal(pg.consistent_closures(closures, chains, start, MapConfig(closure_support=0)), closures)


def test_gauss_newton_recovers_exact_poses_from_a_perturbed_start():
    truth, start, end = episodes(loop_episode(240, 2.0, 0.0))  # four laps on one chain
    t = pg.odometry_steps(end)
    closures = pg.visual_closures(place_codes(truth), start, end, MapConfig())
    start_poses = truth + 0.3 * torch.randn(truth.shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    for sigma_start in (0.3, 30.0):
        poses = pg.optimize_graph(start_poses, t, pg.relative_pose(truth[t], truth[t + 1]), closures,
                                  MapConfig(closure_sigma_start=sigma_start, solver="gauss_newton", iterations=30))
        assert pg.aligned_errors(poses, truth).max() < 1e-4


def test_noisy_odometry_map_lands_near_the_truth():
    truth, start, end = episodes(loop_episode(150, 2.0, 0.0), loop_episode(150, 2.0, 2.0), loop_episode(150, 2.0, 3.5))
    odometry = pg.simulated_odometry(truth, end, relative_noise=0.2, seed=3)
    chains, episode = pg.odometry_chains(odometry, start, end), torch.unique(start, return_inverse=True)[1]
    closures = pg.visual_closures(place_codes(truth), start, end, MapConfig())
    placed, _ = pg.place_episodes(chains, episode, closures)
    graph = pg.build_map(place_codes(truth), start, end, odometry, MapConfig(iterations=30))
    assert torch.equal(graph.closures, pg.consistent_closures(closures, chains, start, MapConfig()))
    before, after = pg.aligned_errors(placed, truth).median(), pg.aligned_errors(graph.poses, truth).median()
    assert after < 0.1 and after < 0.5 * before  # the joint optimization removes the drift placement leaves


def test_keep_closures_filters_what_the_map_uses():
    """The diagnostics' hook (benchmarks/map_rungs.py): the map is built on the closures it keeps."""
    truth, start, end = episodes(loop_episode(150, 2.0, 0.0), loop_episode(150, 2.0, 2.0))
    odometry = pg.simulated_odometry(truth, end, relative_noise=0.2, seed=3)
    feat, cfg = place_codes(truth), MapConfig(iterations=10)
    every = pg.build_map(feat, start, end, odometry, cfg)
    first_half = pg.build_map(feat, start, end, odometry, cfg, keep_closures=lambda c: c[:, 0] < 75)
    assert every.closures.shape[0] > first_half.closures.shape[0] > 0
    assert torch.equal(first_half.closures, every.closures[every.closures[:, 0] < 75])


def test_odometry_sigma_loosens_the_heading_of_turning_steps_only():
    z = torch.tensor([[0.2, 0.0, 0.0], [0.0, 0.0, 0.5], [0.1, 0.0, -0.25]], dtype=torch.float64)
    sigma = pg.odometry_sigma(z, MapConfig(odometry_sigma_m=0.02, odometry_sigma_rad=0.03, odometry_sigma_turn=0.2))
    assert sigma[:, :2].tolist() == [[0.02, 0.02]] * 3
    assert sigma[0, 2] == pytest.approx(0.03) and sigma[1, 2] == pytest.approx(math.hypot(0.03, 0.1))
    assert sigma[1, 2] > sigma[2, 2] > sigma[0, 2]


def test_a_turn_scaled_heading_sigma_puts_a_spins_heading_error_where_it_happened():
    """A robot laps, spins once on the spot (its wheels over-report the turn by 15%, as scrubbing
    wheels do), then laps twice more: with the heading's scale growing with the turn, the map puts
    the error into the spin; with one scale for every step, it bends the laps."""
    lap = loop_episode(60, 2.0, 0.0)
    spin = lap[:1].repeat(16, 1)
    spin[:, 2] = pg.wrap(spin[:, 2] + torch.arange(1, 17, dtype=torch.float64) * (2 * math.pi / 16))
    truth, start, end = episodes(torch.cat([lap, spin, loop_episode(120, 2.0, 0.0)]))
    t = pg.odometry_steps(end)
    odometry = pg.relative_pose(truth[t], truth[t + 1])
    spinning = odometry[:, 2].abs() > 0.3
    odometry[spinning, 2] *= 1.15
    feat = place_codes(truth)
    errors = {turn: pg.aligned_errors(pg.build_map(feat, start, end, odometry, MapConfig(
        odometry_sigma_turn=turn, iterations=30)).poses, truth).median() for turn in (0.0, 0.2)}
    assert errors[0.2] < 0.5 * errors[0.0]


def test_odometry_of_the_wrong_length_is_named():
    truth, start, end = episodes(loop_episode(30, 2.0, 0.0))
    with pytest.raises(ValueError, match=r"odometry has shape \[28, 3\], expected \[29, 3\]"):
        pg.build_map(place_codes(truth), start, end, torch.zeros(28, 3))


def test_episodes_no_closure_joins_stay_off_the_map():
    """Two laps that see each other and a third elsewhere: the map holds the larger group only."""
    lap_step = 2 * math.pi / 60  # the second lap starts 13 of its steps on: the same places, seen again
    truth, start, end = episodes(loop_episode(90, 2.0, 0.0), loop_episode(90, 2.0, 13 * lap_step),
                                 loop_episode(90, 0.8, 0.0, centre=(10.0, 0.0)))
    odometry = pg.simulated_odometry(truth, end, relative_noise=0.05, seed=1)
    graph = pg.build_map(place_codes(truth), start, end, odometry, MapConfig(iterations=10))
    assert graph.episode_mapped.tolist() == [True, True, False] and graph.unplaced_episodes == 1
    assert torch.equal(graph.mapped, torch.arange(270) < 180)
    assert pg.aligned_errors(graph.poses[graph.mapped], truth[graph.mapped]).median() < 0.1


def test_bridges_place_the_episodes_of_one_track_both_ways():
    """A track of three episodes (A, B, C) driving on across their bounds, and an episode D of
    another track: only B and D share closures, so A is placed from B backwards, C forwards."""
    track = loop_episode(180, 2.0, 0.3)
    truth, start, end = episodes(track[:60], track[60:120], track[120:], loop_episode(60, 2.0, 0.3 + 2 * math.pi))
    t = pg.odometry_steps(end)
    chains = pg.odometry_chains(pg.relative_pose(truth[t], truth[t + 1]), start, end)
    episode = torch.unique(start, return_inverse=True)[1]
    closures = torch.stack([torch.arange(60, 120), torch.arange(180, 240)], 1)  # B's frames are D's places
    bridges = torch.tensor([[59, 60], [119, 120]])
    bridge_z = pg.relative_pose(truth[bridges[:, 0]], truth[bridges[:, 1]])
    placed, mapped = pg.place_episodes(chains, episode, closures, bridges, bridge_z)
    assert bool(mapped.all()) and pg.aligned_errors(placed, truth).max() < 1e-6
    _, alone = pg.place_episodes(chains, episode, closures)
    assert alone.tolist() == [False, True, False, True]  # without the bridges nothing joins A and C


def test_a_track_without_closures_is_mapped_by_its_odometry():
    truth, start, end = episodes(*loop_episode(150, 1.5, 0.0).split(50))
    feat = torch.nn.functional.normalize(torch.randn(150, 64, generator=torch.Generator().manual_seed(0)), dim=1)
    track_end = torch.full((150,), 149)
    t = pg.odometry_steps(track_end)
    exact = pg.relative_pose(truth[t], truth[t + 1])
    graph = pg.build_map(feat, start, end, exact, MapConfig(iterations=5), track_end)
    assert graph.closures.shape[0] == 0 and graph.unplaced_episodes == 0
    assert pg.aligned_errors(graph.poses, truth).max() < 1e-6
    per_episode = pg.simulated_odometry(truth, end, relative_noise=0.0)
    assert pg.build_map(feat, start, end, per_episode, MapConfig(iterations=5)).unplaced_episodes == 2
    with pytest.raises(ValueError, match=r"expected \[149, 3\]"):
        pg.build_map(feat, start, end, per_episode, MapConfig(iterations=5), track_end)


def test_the_largest_group_counts_frames_not_episodes():
    linked = torch.tensor([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=torch.bool)
    assert pg.largest_group(linked, torch.tensor([10, 10, 30, 5])).tolist() == [False, False, True, False]
    assert pg.largest_group(linked, torch.tensor([10, 10, 15, 5])).tolist() == [True, True, False, False]


def test_the_estimated_yaw_rate_bias_carries_into_a_stretch_no_closure_checks():
    """A robot laps a circle twice (the laps close on each other), then drives a lap of a small
    circle no closure reaches, its gyro drifting 0.01 rad per step throughout: the bias the laps
    reveal carries on into the small lap, which a map without the bias integrates bent."""
    truth, start, end = episodes(torch.cat([loop_episode(120, 2.0, 0.0), loop_episode(60, 0.8, 0.0, centre=(0.5, 0.0))]))
    t = pg.odometry_steps(end)
    odometry = pg.relative_pose(truth[t], truth[t + 1])
    odometry[:, 2] += 0.01
    feat, unclosed = place_codes(truth), torch.arange(180) >= 120
    errors = {walk: pg.aligned_errors(pg.build_map(feat, start, end, odometry, MapConfig(
        odometry_bias_walk_rad=walk, iterations=30)).poses, truth)[unclosed].median() for walk in (0.0, 0.0004)}
    assert errors[0.0004] < 0.3 * errors[0.0] and errors[0.0004] < 0.1


def test_calibration_follows_each_track():
    track_end = torch.tensor([3, 3, 3, 3, 6, 6, 6])
    cal = pg.calibration(pg.odometry_steps(track_end), track_end, MapConfig(odometry_bias_walk_rad=0.0004))
    assert cal.first.tolist() == [0, 3] and cal.walk.tolist() == [[0, 1], [1, 2], [3, 4]] and cal.size == 5 + 2
    assert pg.calibration(pg.odometry_steps(track_end), track_end, MapConfig()) is None  # off by default
