"""Run a shipped policy artifact on a robot: `Navigator(policy_dir).act(frame, goal_image)`.

The artifact (a `checkpoint.save_policy` directory: config.json + model.safetensors) names
its encoder (id, revision, feature, input size), its embedding centre, its success
threshold, action ranges and control rate. Deployment needs only `policy.py`,
`checkpoint.py`, `encoders/`, `goals.apply_center` and, for a map-mode artifact (which also
carries its map), `localize.py`, `posegraph.py`, `waypoints.py` and `thumbnails.py`: no
dataset, trainer or simulator.

Per frame: the encoder embeds it (rounded through float16, exactly as the embedding shards
store what the policy was trained on), `goals.apply_center` subtracts the dataset mean and
renormalizes when the artifact carries a centre, and the feature joins a `history`-frame
stack (after `reset()`, the first frame fills every slot, as the dataset pads an episode's
start). The goal image is embedded the same way (once per distinct goal). Then

    command = policy(stack, goal)                      float32 [3] in [-1, 1]^3 = [vx, vy, wz]
    reached = S(stack, goal) >= success threshold,     S = mean_h cos(f_h, goal)

S is the paper's state-goal similarity over the newest `thresholds.similarity_frames` stacked
frames (the training reward's; older artifacts without it: the whole stack). The policy is the actor, or,
when the artifact carries its critic (train.candidates > 0, the default), the critic's choice
among the actor's action and random candidates (`choice.CriticChoice`). The caller sends `command`
to the robot at the artifact's control rate (`Navigator.control_hz`) and stops when
`reached`. `PolicyRuntime` is the batched core shared with the simulator evaluator.

A map-mode artifact's policy reads map poses instead of image features: the localizer's
estimate of the robot (localize.py), and for the goal its waypoint (waypoints.py), the point
`lookahead` metres along the map's path to the goal image's recorded frame: of its most
similar frames, the one whose thumbnail matches best too (localize.py, thumbnails.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from minav_core.artifact import artifact_encoder, check_encoder, encoder_config  # noqa: F401  (encoder_config: re-exported)
from minav_core.checkpoint import CheckpointError, load_policy
from minav_core.config import MapConfig
from minav_core.encoders import FrameEncoder
from minav_core.goals import apply_center
from minav_core.localize import MapLocalizer
from minav_core.policy import pose_features
from minav_core.thumbnails import thumbnails
from minav_core.waypoints import Route, Waypoints


def embed_frames(encoder: FrameEncoder, frames: np.ndarray, center: torch.Tensor | None,
                 device: torch.device | str = "cpu") -> torch.Tensor:
    """uint8 [B, H, W, 3] -> centred unit-norm features [B, D] (float16-rounded like the shards)."""
    emb, _ = encoder.encode(frames)
    emb = torch.from_numpy(emb.astype(np.float16).astype(np.float32)).to(device)
    return emb if center is None else apply_center(emb, center)


def similarity(stack: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """S(s, g) = mean over the stacked unit-norm frame features [B, H, D] of cos(f_h, g) -> [B]."""
    return torch.einsum("bhd,bd->b", stack.float(), goal.float()) / stack.shape[1]


class PolicyRuntime:
    """An artifact's policy, encoder and centre, batched: frames -> features -> commands."""

    def __init__(self, policy_dir: str | Path, *, device: str = "cpu", encoder: FrameEncoder | None = None,
                 encoder_model: str | None = None, load_image_encoder: bool = True):
        self.policy_dir = Path(policy_dir)
        self.device = torch.device(device)
        self.policy, self.meta = load_policy(self.policy_dir, self.device)  # Actor or CriticChoice
        self.policy.requires_grad_(False)
        self.mode = self.meta.get("mode", "image")
        self.history = int(self.meta["history"])
        self.center = self.meta.get("center")
        try:
            self.success_threshold = float(self.meta["thresholds"]["success"])
            self.similarity_frames = int(self.meta["thresholds"].get("similarity_frames", self.history))
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"{self.policy_dir}: config.json needs thresholds.success (a number) and, if given, "
                                  "thresholds.similarity_frames (an integer)") from None
        self.map = self.meta.get("map")
        if self.mode == "map" and (self.map is None or not self.meta.get("state_norm") or "localizer" not in self.meta):
            raise CheckpointError(f"{self.policy_dir}: a map-mode policy needs its map, state_norm and localizer in the artifact")
        self.encoder, self._waypoints = encoder, None
        sees_images = self.mode in ("image", "map")
        info = self.meta.get("encoder") or {}
        if encoder is None and sees_images and load_image_encoder:  # its own encoder/ folder when shipped
            self.encoder = artifact_encoder(self.policy_dir, info, model=encoder_model, device=device)
        elif encoder is not None and sees_images:
            check_encoder(self.policy_dir, info, encoder)
        if self.encoder is not None and sees_images:
            dim = self.encoder.info["dim"]
            want = int(self.meta["feature_dim"]) if self.mode == "image" else int(self.map["bank"].shape[1])
            if dim != want:
                raise CheckpointError(f"{self.policy_dir}: encoder '{self.encoder.info['id']}' gives {dim}-d features, "
                                      f"the {'actor' if self.mode == 'image' else 'map'} expects {want}")

    def features(self, frames: np.ndarray) -> torch.Tensor:
        """uint8 [B, H, W, 3] -> the actor's frame features [B, D] (`embed_frames`)."""
        return embed_frames(self.encoder, frames, self.center, self.device)

    def localizer(self, n: int) -> MapLocalizer:
        """A localizer of n robots on a map-mode artifact's map (its own settings)."""
        return MapLocalizer(self.map["bank"], self.map["poses"], n, MapConfig(**self.meta["localizer"]),
                            thumbs=self.map.get("thumbs"))

    def thumbnails(self, images: np.ndarray) -> torch.Tensor | None:
        """uint8 [B, H, W, 3] -> the goal images' thumbnails [B, T] as the map's (None: it has none)."""
        if self.map is None or self.map.get("thumbs") is None:
            return None
        return thumbnails(images, MapConfig(**self.meta["localizer"]).thumbnail_size).to(self.device)

    def waypoints(self) -> Waypoints:
        """A map-mode artifact's path graph (built once; at lookahead 0 it gives the goal itself)."""
        if self._waypoints is None:
            self._waypoints = Waypoints(self.map["poses"], MapConfig(**self.meta["localizer"]))
        return self._waypoints

    def pose_features(self, poses: torch.Tensor) -> torch.Tensor:
        """Map poses [B, 3] -> the actor's frame features [B, 4] (the artifact's state_norm)."""
        return pose_features(poses.float(), self.meta["state_norm"]).to(self.device)

    @torch.no_grad()
    def act(self, stack: torch.Tensor, goal: torch.Tensor) -> np.ndarray:
        """stack [B, H, D], goal [B, D] -> commands float32 [B, 3] in [-1, 1]."""
        return self.policy(stack.flatten(1).float(), goal.float()).cpu().numpy().astype(np.float32)


class Navigator:
    """One robot: `act(frame, goal_image[, odometry]) -> (command float32 [3], reached bool)`;
    `reset()` starts a new episode (clears the frame history). A map-mode artifact localizes
    the robot on its map: from the second frame of an episode on, `odometry` is the robot's
    motion since the previous frame (dx forward, dy left in metres, dyaw in rad, in the axes of
    the previous pose), as its wheel odometry reports it."""

    def __init__(self, policy_dir: str | Path, *, device: str = "cpu", encoder_model: str | None = None):
        self.runtime = PolicyRuntime(policy_dir, device=device, encoder_model=encoder_model)
        if self.runtime.mode not in ("image", "map"):
            raise CheckpointError(f"{policy_dir}: a mode={self.runtime.mode!r} policy needs ground-truth poses, "
                                  "not camera frames; Navigator runs image- and map-mode policies")
        robot = self.runtime.meta.get("robot") or {}
        self.control_hz = float(robot.get("control_hz", 2.0))
        self.action_ranges = {k: robot[k] for k in ("vx_max", "vy_max", "w_max") if k in robot}
        self.last_similarity = float("nan")
        self._goal_image: np.ndarray | None = None
        self._goal: torch.Tensor | None = None  # the goal image's features
        self._goal_thumb: torch.Tensor | None = None  # map mode: its thumbnail (None: the map has none)
        self._route: Route | None = None  # map mode: the goal image's paths on the map
        self.reset()

    def reset(self) -> None:
        self._stack: torch.Tensor | None = None  # [1, H, D'] what the policy reads
        self._seen: torch.Tensor | None = None  # [1, H, D] the frames' features (the success test)
        self._localizer = self.runtime.localizer(1) if self.runtime.mode == "map" else None
        self._localized = False

    def _check(self, name: str, image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"Navigator.act: {name} must be uint8 [H, W, 3], got {image.dtype} {list(image.shape)}")
        return image

    def _state(self, f: torch.Tensor, odometry) -> torch.Tensor:
        """The policy's feature of this frame: the image's, or the localizer's map pose."""
        if self._localizer is None:
            return f
        row = torch.zeros(1, dtype=torch.long)
        if not self._localized:
            self._localized = True
            return self.runtime.pose_features(self._localizer.reset(row, f))
        z = None if odometry is None else torch.as_tensor(np.asarray(odometry, dtype=np.float64))
        if z is None or z.shape != (3,) or not bool(torch.isfinite(z).all()):
            raise ValueError("Navigator.act: a map-mode policy needs odometry = (dx, dy, dyaw) since the last frame, "
                             f"3 finite numbers; got {odometry!r}")
        return self.runtime.pose_features(self._localizer.update(row, f, z[None]))

    def _goal_state(self) -> torch.Tensor:
        """The goal as the policy reads it: the goal image's features, or on the map the robot's
        waypoint (waypoints.py) toward the goal image's map pose (`MapLocalizer.place`)."""
        if self._localizer is None:
            return self._goal
        waypoints = self.runtime.waypoints()
        if self._route is None:
            self._route = waypoints.route(self._localizer.place(self._goal, self._goal_thumb)[0])
        return self.runtime.pose_features(waypoints.waypoint(self._route, self._localizer.estimate[0])[None])

    def act(self, frame: np.ndarray, goal_image: np.ndarray, odometry=None) -> tuple[np.ndarray, bool]:
        frame, goal_image = self._check("frame", frame), self._check("goal_image", goal_image)
        new_goal = self._goal_image is None or not np.array_equal(goal_image, self._goal_image)
        if new_goal and goal_image.shape == frame.shape:  # one encoder batch for frame and goal
            feats = self.runtime.features(np.stack([frame, goal_image]))
            f, self._goal = feats[:1], feats[1:]
        else:
            if new_goal:
                self._goal = self.runtime.features(goal_image[None])
            f = self.runtime.features(frame[None])
        if new_goal:
            self._goal_image, self._route = goal_image.copy(), None
            self._goal_thumb = None if self._localizer is None else self.runtime.thumbnails(goal_image[None])
        x = self._state(f, odometry)
        goal = self._goal_state()
        self._stack = push_frame(self._stack, x, self.runtime.history)
        self._seen = push_frame(self._seen, f, self.runtime.history)
        command = self.runtime.act(self._stack, goal)[0]
        self.last_similarity = float(similarity(self._seen[:, -self.runtime.similarity_frames:], self._goal)[0])
        return command, self.last_similarity >= self.runtime.success_threshold


def push_frame(stack: torch.Tensor | None, f: torch.Tensor, history: int) -> torch.Tensor:
    """A [1, H, D] history with f [1, D] as its newest frame (the first fills every slot)."""
    if stack is None:
        return f[:, None].repeat(1, history, 1)
    return torch.cat([stack[:, 1:], f[:, None]], dim=1)
