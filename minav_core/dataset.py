"""The offline dataset in memory: per-frame features, actions, episode bounds, goal set.

Frames are concatenated over shards in the order of `Params.shard_names()` (the global frame
index of docs/interfaces.md). Image mode: features are the encoder embeddings, centred
(subtract `center`, renormalize) when filter-goals stored a non-zero center. State mode
(diagnostic, simulation only): per-frame features from the pose,
[(x - cx)/s, (y - cy)/s, cos yaw, sin yaw], with cx, cy, s fitted on the data's pose bounds.
Map mode: the state is the same pose features of the frames' map poses (data/map/, the map
stage's pose graph of odometry and loop closures), and the embeddings are kept beside them as
the localizer's bank, with the map's thumbnails of the frames where it has them. Trajectory
frames are never read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from minav_core import store
from minav_core.config import Params
from minav_core.policy import embedding_features, pose_features
from minav_core.shard_dims import require_one_dim

# Hold features as float16 above this many bytes in float32 (they are gathered per batch
# and cast to float32 there, so the loss of precision is in storage only).
FLOAT16_ABOVE_BYTES = 512 * 2**20


class DatasetError(ValueError):
    """Offline data that is inconsistent across files (one line naming the file)."""


@dataclass
class OfflineData:
    feat: torch.Tensor  # [N, D] float32 (float16 if large); unit norm in image mode
    actions: torch.Tensor  # [N, 3] float32 in [-1, 1]
    ep_start: torch.Tensor  # int64 [N]: first global index of each frame's episode
    ep_end: torch.Tensor  # int64 [N]: last global index of each frame's episode
    track_end: torch.Tensor  # int64 [N]: last global index of each frame's odometry track (its episode's, or
    #                          its shard's where the robot drove on across episodes: attrs episode_start continue,
    #                          or a run of shards' where each drove on from the one before: attrs after)
    goal_index: torch.Tensor  # int64 [G]: valid goal set
    pose: torch.Tensor | None  # [N, 3] (x, y, yaw) or None
    reward_threshold: float  # delta_done on the similarity S
    success_threshold: float  # similarity proxy of success
    mode: str = "image"  # image | state
    center: torch.Tensor | None = None  # [D] embedding centre applied (image and map modes), else None
    state_norm: dict | None = None  # state and map modes: {"center": [cx, cy], "scale": s}
    bank: torch.Tensor | None = None  # map mode: [N, D] the frames' centred unit embeddings (localization)
    thumbs: torch.Tensor | None = None  # map mode: [N, T] the frames' thumbnails (placing goal images), None if the map has none
    encoder: dict = field(default_factory=dict)  # encoder info dict
    shards: list[str] = field(default_factory=list)
    odometry: torch.Tensor | None = None  # [N, 3] the robot's (dx, dy, dyaw) from frame t to t + 1 (None: a shard has none)

    @property
    def n_frames(self) -> int:
        return int(self.feat.shape[0])

    @property
    def feature_dim(self) -> int:
        return int(self.feat.shape[1])

    @property
    def n_episodes(self) -> int:
        return int(torch.unique(self.ep_start).numel())

    def to(self, device: torch.device | str) -> "OfflineData":
        move = lambda t: None if t is None else t.to(device)  # noqa: E731
        return replace(self, feat=move(self.feat), actions=move(self.actions), ep_start=move(self.ep_start),
                       ep_end=move(self.ep_end), track_end=move(self.track_end), goal_index=move(self.goal_index),
                       pose=move(self.pose),
                       odometry=move(self.odometry),
                       center=move(self.center), bank=move(self.bank), thumbs=move(self.thumbs))


def episode_bounds(episode_ends: np.ndarray, offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative episode ends [E] -> per-frame first and last global index [N], [N]."""
    ends = np.asarray(episode_ends, dtype=np.int64)
    starts = np.concatenate([[0], ends[:-1]])
    lengths = ends - starts
    return np.repeat(starts, lengths) + offset, np.repeat(ends - 1, lengths) + offset


def fit_state_norm(pose: np.ndarray) -> dict:
    """Centre and half-range of the visited x, y (so features lie in about [-1, 1])."""
    lo, hi = pose[:, :2].min(axis=0), pose[:, :2].max(axis=0)
    scale = float(max((hi - lo).max() / 2, 1e-6))
    return {"center": [float(v) for v in (lo + hi) / 2], "scale": scale}


def _read_goals(root: Path, n_frames: int) -> tuple[np.ndarray, np.ndarray, dict]:
    npz_path, stats_path = root / "data/goals/goals.npz", root / "data/goals/stats.json"
    try:
        with np.load(npz_path) as z:
            goal_index, center = np.asarray(z["goal_index"], np.int64), np.asarray(z["center"], np.float32)
    except FileNotFoundError:
        raise DatasetError(f"{npz_path}: not found (run filter-goals first)") from None
    except (KeyError, ValueError, OSError) as exc:
        raise DatasetError(f"{npz_path}: expected arrays goal_index and center ({exc})") from None
    try:
        stats = json.loads(stats_path.read_text())
        float(stats["reward_threshold"]), float(stats["success_threshold"])
    except FileNotFoundError:
        raise DatasetError(f"{stats_path}: not found (run filter-goals first)") from None
    except (KeyError, ValueError, TypeError) as exc:
        raise DatasetError(f"{stats_path}: expected reward_threshold and success_threshold ({exc})") from None
    if goal_index.ndim != 1 or goal_index.size == 0:
        raise DatasetError(f"{npz_path}: goal_index must be a non-empty 1-D array")
    if goal_index.min() < 0 or goal_index.max() >= n_frames:
        raise DatasetError(f"{npz_path}: goal_index outside [0, {n_frames}) (goals from other shards?)")
    return goal_index, center, stats


def read_map(root: Path, n_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The map stage's poses [N, 3] of the N frames, which of them the map holds [N] bool and
    their thumbnails [N, T] (None in maps written without them) (data/map/map.npz)."""
    path = root / "data/map/map.npz"
    try:
        with np.load(path) as z:
            poses = np.asarray(z["poses"], np.float32)
            mapped = np.asarray(z["mapped"], bool) if "mapped" in z else np.ones(len(poses), bool)
            thumbs = np.asarray(z["thumbs"], np.float32) if "thumbs" in z else None
    except FileNotFoundError:
        off = path.with_name("off.json")
        if off.is_file():
            raise DatasetError(f"{path}: the map stage built no map ({json.loads(off.read_text()).get('reason')})") from None
        raise DatasetError(f"{path}: not found (run the map stage first)") from None
    except (KeyError, ValueError, OSError) as exc:
        raise DatasetError(f"{path}: expected an array poses ({exc})") from None
    if poses.shape != (n_frames, 3) or mapped.shape != (n_frames,):
        raise DatasetError(f"{path}: poses has shape {list(poses.shape)} and mapped {list(mapped.shape)}, "
                           f"expected [{n_frames}, 3] and [{n_frames}] (re-run map)")
    if thumbs is not None and (thumbs.ndim != 2 or len(thumbs) != n_frames):
        raise DatasetError(f"{path}: thumbs has shape {list(thumbs.shape)}, expected [{n_frames}, T] (re-run map)")
    if not mapped.any():
        raise DatasetError(f"{path}: the map holds none of the frames")
    return poses, mapped, thumbs


def keep_frames(data: OfflineData, keep: torch.Tensor) -> OfflineData:
    """The data without the frames where keep [N] is False (whole episodes: the map's
    unplaced ones), renumbered; the goal set keeps its kept frames."""
    if bool(keep.all()):
        return data
    new = torch.cumsum(keep.long(), 0) - 1  # old global index -> new
    sub = lambda t: None if t is None else t[keep]  # noqa: E731
    goals = data.goal_index[keep[data.goal_index]]
    return replace(data, feat=data.feat[keep], actions=data.actions[keep], ep_start=new[data.ep_start[keep]],
                   ep_end=new[data.ep_end[keep]], track_end=new[data.track_end[keep]], goal_index=new[goals],
                   pose=sub(data.pose), odometry=sub(data.odometry), bank=sub(data.bank),
                   thumbs=sub(data.thumbs))


def load_offline_data(params: Params, root: Path = Path(".")) -> OfflineData:
    """Read every shard named in params (in order) plus data/goals/ into memory."""
    cfg = params.train
    root = Path(root)
    names = params.shard_names()
    need_pose = cfg.mode == "state" or cfg.reward == "ground_truth"
    actions, starts, ends, tracks, poses, odometry, embs, chained = [], [], [], [], [], [], [], []
    encoder_attrs: dict = {}
    offset = 0
    for name in names:
        traj = store.open_trajectory_shard(root / "data/traj" / f"{name}.zarr")
        n = len(traj)
        if need_pose and traj.pose is None:
            raise DatasetError(f"{traj.path}: no pose array, but train.mode={cfg.mode} / train.reward={cfg.reward} need it")
        if cfg.mode in ("image", "map"):
            emb = store.open_embedding_shard(root / "data/emb" / f"{name}.zarr")
            if len(emb) != n:
                raise DatasetError(f"{emb.path}: {len(emb)} embeddings for {n} trajectory frames (re-run encode)")
            embs.append(emb)
            encoder_attrs = encoder_attrs or dict(emb.attrs)
        s, e = episode_bounds(traj.episode_ends, offset)
        actions.append(traj.actions)
        starts.append(s)
        ends.append(e)
        tracks.append(np.full(n, offset + n - 1) if traj.attrs.get("episode_start") == "continue" else e)
        chained.append(bool(offset) and traj.attrs.get("after") == names[len(chained) - 1])
        poses.append(traj.pose)
        odometry.append(traj.odometry)
        offset += n

    join_tracks(tracks, chained)
    goal_index, center, stats = _read_goals(root, offset)
    pose = np.concatenate(poses) if all(p is not None for p in poses) else None
    odometry = np.concatenate(odometry) if all(z is not None for z in odometry) else None
    center_t, state_norm, bank, mapped, thumbs = None, None, None, None, None
    if cfg.mode in ("image", "map"):
        require_one_dim(embs)
        emb = np.concatenate([e.embeddings for e in embs])
        if center.shape != (emb.shape[1],):
            raise DatasetError(f"{root / 'data/goals/goals.npz'}: center has shape {list(center.shape)}, "
                               f"embeddings dim {emb.shape[1]}")
        center_t = torch.from_numpy(center) if np.any(center != 0) else None
        feat = _embedding_features_chunked(emb, center_t)
    if cfg.mode == "map":
        (pose, mapped, thumbs), bank = read_map(root, offset), feat
    if cfg.mode != "image":
        state_norm = fit_state_norm(pose if mapped is None else pose[mapped])  # the frames it keeps
        feat = pose_features(torch.from_numpy(pose), state_norm)
    if feat.numel() * 4 > FLOAT16_ABOVE_BYTES:
        feat = feat.half()
    data = OfflineData(
        feat=feat,
        actions=torch.from_numpy(np.concatenate(actions)),
        ep_start=torch.from_numpy(np.concatenate(starts)),
        ep_end=torch.from_numpy(np.concatenate(ends)),
        track_end=torch.from_numpy(np.concatenate(tracks)),
        goal_index=torch.from_numpy(goal_index),
        pose=None if pose is None else torch.from_numpy(pose),
        odometry=None if odometry is None else torch.from_numpy(odometry),
        reward_threshold=float(stats["reward_threshold"]),
        success_threshold=float(stats["success_threshold"]),
        mode=cfg.mode,
        center=center_t,
        state_norm=state_norm,
        bank=bank,
        thumbs=None if thumbs is None else torch.from_numpy(thumbs),
        encoder=dict(stats.get("encoder") or encoder_attrs),
        shards=names,
    )
    return data if mapped is None else keep_frames(data, torch.from_numpy(mapped))


def join_tracks(tracks: list[np.ndarray], chained: list[bool]) -> None:
    """Per shard, each frame's track end (global indices); where shard k drove on from shard k - 1
    (chained[k]), the last track of k - 1 runs on into k's first: its frames take that track's end."""
    for k in range(len(tracks) - 1, 0, -1):  # from the back, so that a chain of shards joins as one
        if chained[k]:
            last = tracks[k - 1][-1]
            tracks[k - 1][tracks[k - 1] == last] = tracks[k][0]


def _embedding_features_chunked(emb: np.ndarray, center: torch.Tensor | None, chunk: int = 65536) -> torch.Tensor:
    """float16 [N, D] -> centred unit-norm features, in chunks so float32 copies stay small."""
    big = emb.size * 4 > FLOAT16_ABOVE_BYTES
    out = torch.empty(emb.shape, dtype=torch.float16 if big else torch.float32)
    for i in range(0, emb.shape[0], chunk):
        out[i:i + chunk] = embedding_features(torch.from_numpy(emb[i:i + chunk]), center).to(out.dtype)
    return out
