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

    command = policy(stack, goal)        float32 [3] in [-1, 1]^3 = [vx, vy, wz]
    reached = the artifact's arrival rule (arrival.py: its map pose at the goal image's place,
              or S(stack, goal) = mean_h cos(f_h, goal) >= the success threshold)

The policy is the actor, or, when the artifact carries its critic (train.candidates > 0, the
default), the critic's choice among the actor's action and random candidates
(`choice.CriticChoice`). The caller sends `command` to the robot at the artifact's control
rate (`Navigator.control_hz`) and stops when `reached`. `BatchNavigator` is the same run time
for n robots: `Navigator` is one of it, and the simulator evaluator runs it batched.

A map-mode artifact's policy reads map poses instead of image features: the localizer's
estimate of the robot (localize.py), and for the goal its waypoint (waypoints.py), the point
`lookahead` metres along the map's path to the goal image's recorded frame: of its most
similar frames, the one whose thumbnail matches best too (localize.py, thumbnails.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from minav_core.arrival import ArrivalRule
from minav_core.artifact import artifact_encoder, check_encoder, encoder_config  # noqa: F401  (encoder_config: re-exported)
from minav_core.checkpoint import CheckpointError, load_policy
from minav_core.config import MapConfig
from minav_core.encoders import FrameEncoder
from minav_core.goals import apply_center
from minav_core.localize import MapLocalizer
from minav_core.policy import pose_features
from minav_core.thumbnails import thumbnails
from minav_core.unblock import Unblocker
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
                 encoder_model: str | None = None, load_image_encoder: bool = True, settings: dict | None = None):
        self.policy_dir = Path(policy_dir)
        self.device = torch.device(device)
        self.policy, self.meta = load_policy(self.policy_dir, self.device)  # Actor or CriticChoice
        self.meta |= settings or {}  # run-time settings (ship.runtime_settings) in place of the artifact's
        self.policy.requires_grad_(False)
        self.mode = self.meta["mode"]  # config.json as artifact_config.py validated it
        self.history = self.meta["history"]
        self.center = self.meta["center"]
        self.success_threshold = float(self.meta["thresholds"]["success"])
        self.similarity_frames = self.meta["thresholds"]["similarity_frames"]
        self.map = self.meta["map"]
        if self.mode == "map" and "localizer" not in self.meta:  # a run-time setting: ship attaches it
            raise CheckpointError(f"{self.policy_dir}: config.json has no localizer (a map-mode checkpoint gets it when "
                                  "shipped): re-ship it with `dvc repro ship`")
        self.encoder, self._waypoints = encoder, None
        sees_images = self.mode in ("image", "map")
        info = self.meta["encoder"]
        if encoder is None and sees_images and load_image_encoder:  # its own encoder/ folder when shipped
            self.encoder = artifact_encoder(self.policy_dir, info, model=encoder_model, device=device)
        elif encoder is not None and sees_images:
            check_encoder(self.policy_dir, info, encoder)
        if self.encoder is not None and sees_images:
            dim = self.encoder.info["dim"]
            want = self.meta["feature_dim"] if self.mode == "image" else int(self.map["bank"].shape[1])
            if dim != want:
                raise CheckpointError(f"{self.policy_dir}: encoder '{self.encoder.info['id']}' gives {dim}-d features, "
                                      f"the {'actor' if self.mode == 'image' else 'map'} expects {want}")

    def features(self, frames: np.ndarray) -> torch.Tensor:
        """uint8 [B, H, W, 3] -> the actor's frame features [B, D] (`embed_frames`)."""
        return embed_frames(self.encoder, frames, self.center, self.device)

    @property
    def frame_dim(self) -> int:
        return int(self.encoder.info["dim"])

    def goal_features(self, images: np.ndarray) -> torch.Tensor:
        """Goal images -> [B, D + T]: their embeddings, then their thumbnails (T = 0 without a map's)."""
        feat = self.features(images)
        thumb = self.thumbnails(images)
        return feat if thumb is None else torch.cat([feat, thumb.to(feat.dtype)], dim=1)

    def arrival(self) -> ArrivalRule:
        """The artifact's arrival rule (config.json `arrival`)."""
        return ArrivalRule.from_meta(self.meta.get("arrival"), str(self.policy_dir))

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



class BatchNavigator:
    """n robots running one artifact, the run time of `Navigator` batched (the evaluator's).

    Per step, robots `rows` give their frames' features (`PolicyRuntime.features`) and, from
    the second frame of an episode on, their odometry since the previous frame (dx forward,
    dy left in metres, dyaw in rad, in the axes of the previous pose, as wheel odometry
    reports it); `act` returns their commands and whether each has arrived (the artifact's
    arrival rule, arrival.py). `controller` makes the commands (controllers.py; default: the
    learned policy); `arrival` replaces the artifact's rule (a checkpoint not yet shipped)."""

    def __init__(self, runtime: PolicyRuntime, n: int, controller=None, arrival: ArrivalRule | None = None):
        from minav_core.controllers import LearnedController

        self.runtime, self.n = runtime, n
        self.controller = controller or LearnedController(runtime.policy, n)
        self.arrival = arrival or runtime.arrival()
        if self.arrival.uses_map and runtime.mode != "map":
            raise CheckpointError(f"{runtime.policy_dir}: arrival rule {self.arrival.rule!r} needs a map-mode policy")
        self.localizer = runtime.localizer(n) if runtime.mode == "map" else None
        self.stack: torch.Tensor | None = None  # [n, H, D'] what the policy reads
        self.seen: torch.Tensor | None = None  # [n, H, D] the frames' features (the similarity)
        self.fresh = torch.ones(n, dtype=torch.bool)  # robots whose episode has seen no frame yet
        self.goal = [None] * n  # each robot's goal image features [D]
        self.goal_map = torch.full((n, 3), float("nan"), dtype=torch.float64)  # map mode: its place
        self.routes: list[Route | None] = [None] * n
        self.similarity = torch.full((n,), float("nan"))
        self.unblock = Unblocker(runtime.meta.get("unblock"), runtime.meta["robot"], n)

    def reset(self, rows: np.ndarray, streams: np.ndarray | None = None) -> None:
        """New episodes for robots rows (their frame history and pose estimate start afresh)."""
        rows = np.asarray(rows)
        self.fresh[torch.from_numpy(rows)] = True
        self.unblock.reset(rows)
        self.controller.start(rows, np.zeros(len(rows), np.int64) if streams is None else streams)

    def set_goals(self, rows: np.ndarray, goal_feat: torch.Tensor) -> None:
        """Robots rows' goal images, as `PolicyRuntime.goal_features` reads them [B, D (+ T)]."""
        d = self.runtime.frame_dim
        for i, row in enumerate(np.asarray(rows).tolist()):
            self.goal[row] = goal_feat[i, :d]
            if self.localizer is not None:
                thumb = goal_feat[i:i + 1, d:] if goal_feat.shape[1] > d else None
                self.goal_map[row] = self.localizer.place(goal_feat[i:i + 1, :d], thumb)[0]
                self.routes[row] = self.runtime.waypoints().route(self.goal_map[row])

    def _states(self, rows: torch.Tensor, feat: torch.Tensor, odometry) -> torch.Tensor:
        """The policy's features of these frames: the images', or the localized map poses."""
        if self.localizer is None:
            return feat
        fresh = self.fresh[rows]
        est = torch.empty(len(rows), 3, dtype=torch.float64)
        if fresh.any():
            est[fresh] = self.localizer.reset(rows[fresh], feat[fresh])
        if (~fresh).any():
            z = None if odometry is None else torch.as_tensor(np.asarray(odometry, dtype=np.float64)).reshape(-1, 3)
            if z is None or z.shape[0] != len(rows) or not bool(torch.isfinite(z[~fresh]).all()):
                raise ValueError("Navigator.act: a map-mode policy needs odometry = (dx, dy, dyaw) since the last frame, "
                                 f"3 finite numbers per robot; got {odometry!r}")
            est[~fresh] = self.localizer.update(rows[~fresh], feat[~fresh], z[~fresh])
        return self.runtime.pose_features(est)

    def _push(self, name: str, rows: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """Robots rows' [B, H, D] histories with x [B, D] as the newest frame (a fresh one fills every slot)."""
        h = self.runtime.history
        stack = getattr(self, name)
        if stack is None or stack.shape[2] != x.shape[1]:
            stack = torch.zeros(self.n, h, x.shape[1], dtype=x.dtype)
        fresh = self.fresh[rows]
        stack[rows] = torch.where(fresh[:, None, None], x[:, None].expand(-1, h, -1),
                                  torch.cat([stack[rows, 1:], x[:, None].to(stack.dtype)], dim=1))
        setattr(self, name, stack)
        return stack[rows]

    def act(self, rows: np.ndarray, feat: torch.Tensor, odometry=None) -> tuple[np.ndarray, np.ndarray]:
        """(commands float32 [B, 3], arrived bool [B]) of robots rows, given their frames' features [B, D]."""
        r = torch.from_numpy(np.asarray(rows, dtype=np.int64))
        states = self._states(r, feat, odometry)
        stack, seen = self._push("stack", r, states), self._push("seen", r, feat)
        self.fresh[r] = False
        goal_img = torch.stack([self.goal[row] for row in r.tolist()])
        self.similarity[r] = similarity(seen[:, -self.runtime.similarity_frames:], goal_img).float()
        here = waypoint = None
        if self.localizer is None:
            goal = goal_img
        else:
            here = self.localizer.estimate[r]
            waypoint = torch.stack([self.runtime.waypoints().waypoint(self.routes[row], self.localizer.estimate[row])
                                    for row in r.tolist()])
            goal = self.runtime.pose_features(waypoint)
        commands = self.unblock.adjust(rows, self.controller.command(np.asarray(rows), stack, goal, here, waypoint), odometry)
        arrived = self.arrival.arrived(self.similarity[r], self.runtime.success_threshold, here, self.goal_map[r])
        return commands, arrived.numpy()


class Navigator:
    """One robot: `act(frame, goal_image[, odometry]) -> (command float32 [3], reached bool)`;
    `reset()` starts a new episode (clears the frame history). A map-mode artifact localizes
    the robot on its map: from the second frame of an episode on, `odometry` is the robot's
    motion since the previous frame (dx forward, dy left in metres, dyaw in rad, in the axes of
    the previous pose), as its wheel odometry reports it. `reached` is the artifact's own
    arrival decision: the caller stops the robot there."""

    def __init__(self, policy_dir: str | Path, *, device: str = "cpu", encoder_model: str | None = None,
                 controller=None):
        self.runtime = PolicyRuntime(policy_dir, device=device, encoder_model=encoder_model)
        if self.runtime.mode not in ("image", "map"):
            raise CheckpointError(f"{policy_dir}: a mode={self.runtime.mode!r} policy needs ground-truth poses, "
                                  "not camera frames; Navigator runs image- and map-mode policies")
        self.batch = BatchNavigator(self.runtime, 1, controller)
        robot, camera = self.runtime.meta["robot"], self.runtime.meta["camera"]
        self.control_hz = float(robot["control_hz"])
        self.action_ranges = {k: robot[k] for k in ("vx_max", "vy_max", "w_max")}
        # the image size training saw and how frames reached it: every frame is prepared the same way
        self.image_size = (int(camera["width"]), int(camera["height"]))
        self.fit = self.runtime.meta["fit"]
        self._goal_image: np.ndarray | None = None
        self.reset()

    @property
    def last_similarity(self) -> float:
        return float(self.batch.similarity[0])

    @property
    def estimate(self) -> np.ndarray | None:
        """The robot's localized map pose (map mode), else None."""
        return None if self.batch.localizer is None else self.batch.localizer.estimate[0].numpy().copy()

    def reset(self, stream: int = 0) -> None:
        """A new episode; `stream` picks the critic's candidate stream (the evaluator's episode's)."""
        self.batch.reset(np.zeros(1, np.int64), np.array([stream]))

    def _check(self, name: str, image: np.ndarray) -> np.ndarray:
        """A uint8 RGB image, fitted to the artifact's camera size as import and the drivers fit frames
        (`fit_frame`: centre-crop to the aspect ratio, then resize; or the artifact's stretch)."""
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"Navigator.act: {name} must be uint8 [H, W, 3], got {image.dtype} {list(image.shape)}")
        from minav_core.importers.images import fit_frame

        return fit_frame(image, *self.image_size, self.fit)

    def act(self, frame: np.ndarray, goal_image: np.ndarray, odometry=None) -> tuple[np.ndarray, bool]:
        frame, goal_image = self._check("frame", frame), self._check("goal_image", goal_image)
        row = np.zeros(1, np.int64)
        if self._goal_image is None or not np.array_equal(goal_image, self._goal_image):
            self._goal_image = goal_image.copy()
            self.batch.set_goals(row, self.runtime.goal_features(goal_image[None]))
        f = self.runtime.features(frame[None])
        commands, arrived = self.batch.act(row, f, None if odometry is None else np.asarray(odometry)[None])
        return commands[0], bool(arrived[0])
