"""The run-time localizer: odometry predicts, the most consistent similar recorded frame corrects."""

import pytest
import torch

from minav_core.config import MapConfig
from minav_core.localize import MapLocalizer
from minav_core.posegraph import relative_pose
from tests._places import loop_episode, place_codes


def recorded_lap_with_decoys():
    """A recorded lap (its frames' features and poses) plus decoys: every fifth place also
    recorded 2.5 m away with a view more like the live robot's than the true record is."""
    lap = loop_episode(60, 2.0, 0.0)
    live = loop_episode(60, 2.0, 0.05)  # the robot drives the lap again, slightly off the records
    decoy_at = torch.arange(0, 60, 5)
    bank = torch.cat([place_codes(lap), place_codes(live[decoy_at])])
    poses = torch.cat([lap, live[decoy_at] + torch.tensor([2.5, 0.0, 0.0], dtype=torch.float64)])
    return bank, poses, live, decoy_at


def position_error(est: torch.Tensor, truth: torch.Tensor) -> float:
    return float((est[:, :2] - truth[:, :2]).norm(dim=1).max())


def test_odometry_keeps_the_estimate_off_the_decoys_that_retrieval_takes():
    bank, poses, live, decoy_at = recorded_lap_with_decoys()
    loc = MapLocalizer(bank, poses, n=1)
    rows = torch.tensor([0])
    feat = place_codes(live)
    loc.reset(rows, feat[1:2])
    retrieval_errors, tracked_errors = [], []
    for t in range(2, 60):
        odometry = relative_pose(live[t - 1:t], live[t:t + 1])
        tracked_errors.append(position_error(loc.update(rows, feat[t:t + 1], odometry), live[t:t + 1]))
        retrieval_errors.append(position_error(loc.retrieve(feat[t:t + 1]), live[t:t + 1]))
    decoy_steps = [t - 2 for t in decoy_at.tolist() if t >= 2]
    assert min(retrieval_errors[i] for i in decoy_steps) > 2.0  # retrieval alone jumps to the decoy
    assert max(tracked_errors) < 0.3


def test_a_lost_robot_restarts_from_retrieval():
    bank, poses, live, _ = recorded_lap_with_decoys()
    cfg = MapConfig(max_misses=3)
    loc = MapLocalizer(bank, poses, n=2, cfg=cfg)
    rows = torch.tensor([1])
    feat = place_codes(live)
    loc.reset(rows, feat[31:32])  # believes it is across the lap, 4 m from where it is
    for t in range(2, 2 + cfg.max_misses):
        est = loc.update(rows, feat[t:t + 1], relative_pose(live[t - 1:t], live[t:t + 1]))
        assert (position_error(est, live[t:t + 1]) < 0.3) == (t == 1 + cfg.max_misses)
    assert loc.estimate[0].abs().sum() == 0  # the other robot is untouched


def test_poses_that_do_not_match_the_embeddings_are_named():
    with pytest.raises(ValueError, match=r"map: 5 embeddings need poses of shape \[5, 3\], got \[4, 3\]"):
        MapLocalizer(torch.zeros(5, 8), torch.zeros(4, 3), n=1)
    with pytest.raises(ValueError, match=r"map: 5 embeddings need thumbnails \[5, T\], got \[4, 12\]"):
        MapLocalizer(torch.zeros(5, 8), torch.zeros(5, 3), n=1, thumbs=torch.zeros(4, 12))


def test_a_goal_image_goes_to_the_candidate_whose_thumbnail_matches_too():
    """Frame 0's embedding is the goal image's nearest, frame 1's a close second, frame 2's far;
    only frame 1's thumbnail matches. Among 2 candidates the thumbnail decides; among 1, or with
    no thumbnails, the most similar frame wins; a frame outside the candidates never does."""
    goal = torch.nn.functional.normalize(torch.tensor([[1.0, 0.0, 0.0]]), dim=1)
    bank = torch.nn.functional.normalize(torch.tensor([[1.0, 0.1, 0.0], [1.0, 0.3, 0.0], [0.0, 1.0, 0.0]]), dim=1)
    poses = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    thumb = torch.tensor([[0.0, 1.0]])
    thumbs = torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    def placed(cfg, t=thumbs):  # the winning candidate's own pose: no averaging
        cfg = cfg.model_copy(update={"goal_average_radius": 0.0})
        return MapLocalizer(bank, poses, 1, cfg, thumbs=t).place(goal, thumb)[0, 0].item()

    assert placed(MapConfig(goal_candidates=2)) == 1.0
    assert placed(MapConfig(goal_candidates=1)) == 0.0
    assert placed(MapConfig(goal_candidates=2, goal_thumbnail_weight=0.0)) == 0.0
    assert placed(MapConfig(goal_candidates=2), None) == 0.0
    assert placed(MapConfig(goal_candidates=3, goal_thumbnail_weight=10.0)) == 1.0  # frame 2: its embedding is far


def test_a_goal_placed_by_averaging_lies_between_the_close_candidates_by_their_scores():
    """Frames 0 and 1 (0.4 m apart) score alike, frame 2 (3 m off) nearly as well. Averaged
    within 1 m, the goal lies between 0 and 1, nearer the better-scored, with the best one's
    heading; frame 2 stays out. A radius of 0 places it at the best frame; a cold softmax
    weighs the best frame alone."""
    goal = torch.nn.functional.normalize(torch.tensor([[1.0, 0.0, 0.0]]), dim=1)
    bank = torch.nn.functional.normalize(torch.tensor([[1.0, 0.10, 0.0], [1.0, 0.12, 0.0], [1.0, 0.0, 0.14]]), dim=1)
    poses = torch.tensor([[0.0, 0.0, 0.5], [0.4, 0.0, -0.5], [3.0, 0.0, 0.0]])
    thumb, thumbs = torch.tensor([[1.0, 0.0]]), torch.ones(3, 2) / 2**0.5
    score = bank @ goal[0]  # the thumbnails score alike: the embeddings decide

    def placed(**cfg):
        return MapLocalizer(bank, poses, 1, MapConfig(goal_candidates=3, **cfg), thumbs=thumbs).place(goal, thumb)[0]

    w = torch.softmax(score[:2].double() / 0.05, dim=0)
    x = placed(goal_average_radius=1.0, goal_average_temperature=0.05)
    assert 0.0 < x[0].item() < 0.2 and x[0].item() == pytest.approx(0.4 * w[1].item())  # frame 0 scores best
    assert x[1].item() == 0.0 and x[2].item() == pytest.approx(0.5)
    assert placed(goal_average_radius=0.0).tolist() == pytest.approx([0.0, 0.0, 0.5])
    assert placed(goal_average_radius=1.0, goal_average_temperature=1e-6)[0].item() == pytest.approx(0.0, abs=1e-9)
    assert 1.0 < placed(goal_average_radius=5.0, goal_average_temperature=1.0)[0].item() < 1.2  # all three, nearly equal


def frames_with_cosines(cosines: list[float]) -> tuple[torch.Tensor, torch.Tensor]:
    """A live frame's feature [1, D] and recorded frames [K, D] at exactly these cosines to it."""
    k = len(cosines)
    live = torch.zeros(1, k + 1)
    live[0, 0] = 1.0
    bank = torch.zeros(k, k + 1)
    for i, c in enumerate(cosines):
        bank[i, 0], bank[i, i + 1] = c, (1 - c * c) ** 0.5
    return live, bank


def test_a_correction_moves_toward_the_candidates_in_the_gate_averaged_by_their_similarity():
    live, bank = frames_with_cosines([0.9, 0.8, 0.95])
    poses = torch.tensor([[1.0, 0.0, 0.2], [0.0, 1.0, -0.2], [5.0, 5.0, 3.0]], dtype=torch.float64)  # the last: outside the gate
    start = torch.tensor([[0.5, 0.5, 0.0]], dtype=torch.float64)
    cfg = MapConfig(gain=0.5, gate=1.0, correction_temperature=0.1)
    loc = MapLocalizer(bank, poses, n=1, cfg=cfg)
    loc.estimate[:] = start
    est = loc.update(torch.tensor([0]), live, torch.zeros(1, 3, dtype=torch.float64))
    w = torch.softmax(torch.tensor([0.9, 0.8], dtype=torch.float64) / 0.1, dim=0)
    target = torch.cat([w @ poses[:2, :2], (w @ poses[:2, 2:])])  # small angles: the circular mean is the mean
    assert torch.allclose(est[0], start[0] + 0.5 * (target - start[0]), atol=1e-3)
    nearest = MapLocalizer(bank, poses, n=1, cfg=cfg.model_copy(update={"correction_temperature": 0.0}))
    nearest.estimate[:] = torch.tensor([[0.9, 0.2, 0.0]], dtype=torch.float64)  # the first candidate is nearest
    est = nearest.update(torch.tensor([0]), live, torch.zeros(1, 3, dtype=torch.float64))
    assert torch.allclose(est[0], torch.tensor([0.95, 0.1, 0.1], dtype=torch.float64))
