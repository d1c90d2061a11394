"""Typed view of params.yaml: one pydantic model per stage section.

params.yaml is the single source of truth. Every model forbids unknown keys, so a typo
fails loudly; `load_params` turns any validation problem into one line naming the key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator


class ParamsError(ValueError):
    """A params.yaml problem, phrased as one line that names the key."""


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---------------------------------------------------------------- simulator
class GeneratedWorldConfig(Section):
    """A building generated from its seed (sim/layouts.py) when world.name is generated."""

    seed: int = Field(3_000_000, ge=0)  # fixes the map: sizes, rooms, doors, furniture (benchmark buildings: [3e6, 4e6))
    layout: Literal["building", "rooms", "maze", "hall"] = "building"  # building: rooms on a corridor, a hall, furniture
    area_m2: float = Field(120.0, ge=16, le=1000)  # floor area (walls excluded), met within 10%, square metres


class WorldConfig(Section):
    """The simulated world (sim/maps.py, sim/world.py): its map, scale and textures."""

    name: Literal["simple", "standard", "complex", "medium", "large", "custom", "generated"] = "standard"  # a built-in map
    custom_map: list[str] = Field(default_factory=list)  # rows when name == custom: '#' wall, '.' free, 'o' obstacle
    generated: GeneratedWorldConfig = GeneratedWorldConfig()  # the building when name == generated
    cell_size: float = Field(1.0, gt=0.1, le=10)  # metres per map cell
    wall_height: float = Field(2.0, gt=0.05, le=10)  # metres
    texture_seed: int = Field(0, ge=0)  # seeds the wall/floor colours and textures
    wall_faces: Literal["shared", "distinct"] = "shared"  # one material per wall cell, or one per visible face
    wall_materials: int = Field(0, ge=0, le=1000)  # 0: every wall (face) its own material; n: walls share n look-alike ones

    @model_validator(mode="after")
    def _map_builds(self) -> "WorldConfig":
        if self.name == "custom" and not self.custom_map:
            raise ValueError("world.custom_map must list the map rows when world.name is 'custom'")
        if self.name in ("custom", "generated"):
            from minav_core.sim.maps import load_grid  # numpy/scipy only; raises one line naming the key

            load_grid(self)
        return self


class CameraConfig(Section):
    """The robot's egocentric RGB camera (the simulator's; a real robot's frames are fitted to it)."""

    width: int = Field(128, ge=16, le=2048)  # egocentric RGB camera, pixels
    height: int = Field(128, ge=16, le=2048)  # pixels
    fovy: float = Field(90.0, gt=10, lt=170)  # vertical field of view, degrees
    mount_height: float = Field(0.3, gt=0)  # camera height above the floor, metres


class RobotConfig(Section):
    """The robot's velocity ranges, control and smoothing rates, and collision guard (sim and drivers alike)."""

    vx_max: float = Field(0.5, gt=0)  # surge speed at a_x = 1, m/s (a_x = -1 maps to 0)
    vy_max: float = Field(0.25, ge=0)  # sway speed at |a_y| = 1, m/s
    w_max: float = Field(1.0, gt=0)  # yaw rate at |a_z| = 1, rad/s
    radius: float = Field(0.15, gt=0)  # collision radius of the body, metres
    control_hz: float = Field(2.0, gt=0)  # policy rate (the paper: 2 Hz)
    smooth_hz: float = Field(20.0, gt=0)  # velocity smoothing filter rate (the paper: 20 Hz)
    smooth_tau: float = Field(0.25, ge=0)  # first-order smoothing time constant, seconds
    physics_dt: float = Field(0.01, gt=0, le=0.05)  # MuJoCo timestep, seconds
    guard_distance: float = Field(0.3, ge=0)  # stop translation when an obstacle is this close in its direction, metres
    guard_fov_deg: float = Field(60.0, gt=0, le=180)  # angular width of the LiDAR-style guard fan
    guard_rays: int = Field(7, ge=1, le=64)  # rays in the guard fan

    @model_validator(mode="after")
    def _rates_divide(self) -> "RobotConfig":
        ticks = self.smooth_hz / self.control_hz
        if round(ticks) < 1 or abs(ticks - round(ticks)) > 1e-6:
            raise ValueError(f"robot.smooth_hz ({self.smooth_hz:g}) must be a whole multiple of robot.control_hz")
        substeps = 1.0 / (self.smooth_hz * self.physics_dt)
        if round(substeps) < 1 or abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(f"robot.physics_dt ({self.physics_dt:g}) must divide 1/robot.smooth_hz a whole number of times")
        return self


# ---------------------------------------------------------------- collect
class OdometerConfig(Section):
    """The simulated robot's wheel odometry (sim/odometer.py): what its wheels report per step."""

    scale_std: float = Field(0.03, ge=0, le=0.5)  # per-robot scale error of each axis (dx, dy, dyaw), standard deviation
    yaw_bias_std_deg_s: float = Field(0.5, ge=0, le=20)  # yaw-rate bias, deg/s, standard deviation of its slow wander
    yaw_bias_tau_s: float = Field(120.0, gt=0)  # seconds: correlation time of the yaw-rate bias
    relative_noise: float = Field(0.05, ge=0, le=1)  # per-step noise relative to each component's motion
    translation_noise_m: float = Field(0.005, ge=0)  # per-step noise floor of dx and dy, metres
    yaw_noise_rad: float = Field(0.01, ge=0)  # per-step noise floor of dyaw, rad
    error_scale: float = Field(1.0, ge=0, le=100)  # multiplies every error above (0: exact wheel motion)
    seed: int = Field(0, ge=0)  # seeds every robot's odometer draws (with the shard's or the episode's own seed)


def shards_by_name(value, handler):
    """A shard list from params.yaml's mapping form {name: {key: value}} (DVC's foreach then names
    the stages <stage>@<name>), or the list of {name, ...} a caller builds in code. An entry's bad
    value names it: '<section>.shards: <name>.<key>: ...'."""
    if not isinstance(value, dict):
        return handler(value)
    entries = list(value.items())
    bad = next((name for name, spec in entries if not isinstance(spec, dict)), None)
    if bad is not None:
        raise ValueError(f"{bad}: expected a mapping of the shard's keys, got {value[bad]!r}")
    try:
        return handler([{"name": str(name), **spec} for name, spec in entries])
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join([str(entries[first["loc"][0]][0]), *map(str, first["loc"][1:])])
        raise ValueError(f"{where}: {first['msg']}") from None


class ShardConfig(Section):
    """One simulated exploration shard (the collect stage's foreach)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_-]+$")  # shard id: data/traj/<name>.zarr
    seed: int = Field(ge=0)  # seeds noise and reset poses of this shard
    minutes: float = Field(gt=0, le=24 * 60)  # budget in robot-minutes at control_hz


NoiseKind = Literal["pink_uniform", "pink_gaussian", "white_uniform", "white_gaussian", "ou"]


class CollectConfig(Section):
    """Autonomous exploration: the shards to collect and the noise that drives the robot."""

    shards: list[ShardConfig] = Field(default_factory=list)  # {name: {seed, minutes}}: one trajectory store each (simulator)
    episode_steps: int = Field(300, ge=8)  # policy steps per episode before a reset
    episode_start: Literal["random", "continue"] = "continue"  # continue: on from where the last episode ended; random: teleport
    shard_start: Literal["random", "continue"] = "continue"  # continue: on from where the shard before it ended; random: teleport
    noise: NoiseKind = "pink_uniform"  # exploration noise process
    beta: float = Field(1.0, ge=0, le=3)  # power-law exponent of coloured noise (1 = pink)
    ou_theta: float = Field(0.15, gt=0, le=1)  # Ornstein-Uhlenbeck mean reversion per step
    ou_sigma: float = Field(0.3, gt=0)  # Ornstein-Uhlenbeck noise scale per step
    frame_chunk: int = Field(256, ge=1)  # frames per Zarr chunk (few MB each)

    @field_validator("shards", mode="wrap")
    @classmethod
    def _by_name(cls, value, handler):
        return shards_by_name(value, handler)

    @model_validator(mode="after")
    def _unique_names(self) -> "CollectConfig":
        names = [s.name for s in self.shards]
        if len(set(names)) != len(names):
            raise ValueError("collect.shards: shard names must be unique")
        return self


# ---------------------------------------------------------------- encode / goals
class EncodeConfig(Section):
    """The frozen frame encoder (encoders/): which model, which feature, at what input size."""

    model: str = "minav_core/assets/sim_encoder"  # shipped ViT (the package's copy), hub id, folder, random-cnn or thumbnail
    revision: str | None = None  # hub revision for hub ids
    feature: Literal["cls", "mean", "grid"] = "cls"  # CLS token, mean patch token, or patch tokens pooled to grid x grid
    grid: int = Field(2, ge=1, le=16)  # pooling grid for feature == grid, cells per side
    input_height: int = Field(128, ge=16)  # model input, pixels (a multiple of the patch size)
    input_width: int = Field(128, ge=16)  # pixels (a multiple of the patch size)
    batch_size: int = Field(32, ge=1)  # frames per encoder pass
    ssd_crop: float = Field(0.5, gt=0, le=1)  # centre fraction of the patch grid used for SSD
    device: Literal["auto", "cpu", "cuda"] = "auto"  # auto: CUDA when torch sees a GPU, else the CPU
    precision: Literal["auto", "fp32", "bf16", "fp16"] = "auto"  # auto: bf16 on CUDA (else fp16) and bf16-unit CPUs, else fp32
    seed: int = Field(0, ge=0)  # seeds built-in random encoders


class GoalsConfig(Section):
    """filter_goals: the valid goal set (SSD filter) and the similarity thresholds of reward and success."""

    ssd_threshold: float | None = None  # absolute SSD threshold (the paper: 0.02 for DINOv3)
    ssd_quantile: float | None = Field(0.1, ge=0, lt=1)  # or: reject this lowest fraction of SSD
    center: bool = True  # subtract the dataset-mean embedding before cosine similarity
    calibrate: bool = True  # derive similarity thresholds from the data (no ground truth)
    near_steps: int = Field(1, ge=1)  # frames this many steps apart in an episode count as "same place"
    far_steps: int = Field(40, ge=2)  # frames at least this far apart count as "elsewhere"
    reward_threshold: float = Field(0.8, gt=-1, le=1)  # delta_done when calibrate is false
    success_threshold: float = Field(0.75, gt=-1, le=1)  # similarity proxy of success when calibrate is false
    calib_near_quantile: float = Field(0.25, gt=0, lt=1)  # calibrated reward threshold: this quantile of near-pair similarity
    calib_success_near_quantile: float = Field(0.25, gt=0, lt=1)  # calibrated success threshold: this quantile of near pairs
    calib_far_quantile: float = Field(0.99, ge=0.5, lt=1)  # floor: at most 1 - this of far pairs reach the reward threshold

    @model_validator(mode="after")
    def _one_threshold(self) -> "GoalsConfig":
        if (self.ssd_threshold is None) == (self.ssd_quantile is None):
            raise ValueError("filter_goals: set exactly one of ssd_threshold and ssd_quantile")
        if self.far_steps <= self.near_steps:
            raise ValueError("filter_goals.far_steps must exceed filter_goals.near_steps")
        return self


# ---------------------------------------------------------------- train
class TrainConfig(Section):
    """Goal-conditioned TD3+BC with hindsight relabelling (td3bc.py, relabel.py) and the run-time choice (choice.py).

    mode: map trains on pose-graph map poses (the robot is localized on the map at run time), with
    reward map (the map pose within gt_distance / gt_heading_deg of the goal's); image on frame
    embeddings (the paper), with reward similarity; state on ground-truth poses, with reward
    ground_truth (a diagnostic, simulation only). The run-time choice: the critic scores the actor's
    action and `candidates` random ones; of those it expects to arrive within choice_tie_steps steps
    of the best (value >= gamma^k x the best), the fastest forward, or toward the goal
    (choice_tie_break; auto: toward the goal where the state is a pose, map and state modes).
    """

    mode: Literal["image", "state", "map"] = "map"  # map: localized map poses; image: embeddings (paper); state: true poses (sim)
    reward: Literal["similarity", "ground_truth", "map"] = "map"  # map (mode map) | similarity (mode image) | ground_truth
    history: int = Field(8, ge=1, le=16)  # stacked frames per state (8: 4 s at 2 Hz)
    reward_history: int = Field(4, ge=1, le=16)  # similarity reward/success proxy: mean over the newest min(this, history) frames
    steps: int = Field(10000, ge=1)  # gradient steps
    batch_size: int = Field(256, ge=2)  # relabelled transitions per gradient step
    save_every: int = Field(1000, ge=1)  # checkpoint period, steps
    hidden: int = Field(256, ge=8)  # MLP width, units
    layers: int = Field(3, ge=1, le=8)  # hidden layers per MLP
    projector: int = Field(0, ge=0)  # width of the shared per-frame projector (0 = none)
    layer_norm: bool = True  # LayerNorm in the MLPs
    lr_actor: float = Field(3e-4, gt=0)  # AdamW learning rate of the actor
    lr_critic: float = Field(3e-4, gt=0)  # AdamW learning rate of the critics
    lr_decay: bool = False  # cosine-decay both learning rates to 10% over training
    grad_clip: float = Field(10.0, ge=0)  # gradient-norm clip (0 = off)
    weight_decay: float = Field(0.0, ge=0)  # AdamW decoupled weight decay
    log_every: int = Field(50, ge=1)  # steps between logged curve points (and NaN/Inf checks)
    threads: int = Field(1, ge=0)  # torch CPU threads (0: torch's default); 1: small GEMMs gain little, spin-waits collapse
    gamma: float = Field(0.99, gt=0, lt=1)  # discount per policy step
    n_step: int = Field(4, ge=1, le=32)  # TD over n recorded steps (reward: first arrival, discounted; bootstrap gamma^n)
    tau: float = Field(0.02, gt=0, le=1)  # Polyak rate of target networks
    policy_noise: float = Field(0.2, ge=0)  # target policy smoothing noise std, in action units ([-1, 1])
    noise_clip: float = Field(0.5, ge=0)  # ... clipped to +- this, action units
    policy_freq: int = Field(2, ge=1)  # actor and target update every this many critic steps
    critics: int = Field(2, ge=2, le=16)  # Q networks in the fused ensemble: targets and the choice take their minimum (TD3: 2)
    actor_loss: Literal["raw", "normalized"] = "raw"  # raw: -Q + lambda*BC (paper); normalized: -alpha*Q/mean|Q| + BC (TD3+BC)
    bc_lambda: float = Field(0.001, ge=0)  # paper's BC weight in the raw form
    alpha: float = Field(2.5, ge=0)  # TD3+BC alpha in the normalized form
    saturation_penalty: float = Field(0.01, ge=0)  # weight of sum relu(|pre-tanh| - saturation_knee)^2 in the actor loss
    saturation_knee: float = Field(2.0, gt=0)  # pre-tanh magnitude the penalty starts at (tanh(2) = 0.964)
    actor_last_init: float = Field(1e-3, gt=0)  # uniform init scale of the actor's last layer
    candidates: int = Field(256, ge=0)  # the critic chooses among the actor's action and this many random ones (0: the actor)
    choice_tie_steps: float = Field(1.0, ge=0, le=10)  # ties: candidates valued >= gamma^this x the best (0: plain argmax), steps
    choice_tie_break: Literal["auto", "forward", "toward_goal"] = "auto"  # ties: the fastest forward | toward the goal | auto
    geom_p: float = Field(0.99, gt=0, lt=1)  # geometric future offset: P(K=k) = p^(k-1)(1-p)
    critic_future: float = Field(0.5, ge=0, le=1)  # critic goals: share from the future of the same episode
    critic_uniform: float = Field(0.5, ge=0, le=1)  # critic goals: share uniform from the valid goal set
    critic_current: float = Field(0.0, ge=0, le=1)  # critic goals: share equal to the current frame
    gt_distance: float = Field(0.5, gt=0)  # ground-truth reward: within this distance, metres
    gt_heading_deg: float = Field(45.0, gt=0, le=180)  # and this heading error, degrees
    device: Literal["auto", "cpu", "cuda"] = "auto"  # auto: CUDA when torch sees a GPU, else the CPU
    precision: Literal["auto", "fp32", "bf16"] = "auto"  # auto: bf16 where native (CUDA, bf16-unit CPUs), else fp32
    seed: int = Field(0, ge=0)  # seeds initialisation and the sampled batches

    @model_validator(mode="after")
    def _mixture(self) -> "TrainConfig":
        total = self.critic_future + self.critic_uniform + self.critic_current
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"train.critic_future + critic_uniform + critic_current must sum to 1 (got {total:g})")
        if self.mode == "state" and self.reward != "ground_truth":
            raise ValueError("train.mode=state needs train.reward=ground_truth (pose features have no image similarity)")
        if (self.mode == "map") != (self.reward == "map"):
            raise ValueError("train.mode=map and train.reward=map go together (the reward reads the map's poses)")
        if self.choice_tie_break == "toward_goal" and self.mode == "image":
            raise ValueError("train.choice_tie_break=toward_goal needs a pose state (train.mode map or state): "
                             "image features carry no bearing to the goal")
        return self

    @property
    def choice_toward_goal(self) -> bool:
        """Whether the choice's ties go to the candidate fastest toward the goal (else forward)."""
        return self.choice_tie_break == "toward_goal" or (self.choice_tie_break == "auto" and self.mode != "image")

    @property
    def similarity_frames(self) -> int:
        """The newest frames of a state the similarity reward and success proxy average over."""
        return min(self.reward_history, self.history)


class DistanceConfig(Section):
    """The distance embedding learned before training (distance.py; image mode only)."""

    dim: int = Field(32, ge=0)  # k: embedded size per frame (0 = off: train on the encoder's features)
    steps: int = Field(40000, ge=1)  # expectile-TD steps
    width: int = Field(256, ge=8)  # MLP width, units
    batch_size: int = Field(256, ge=2)  # (frame, goal) pairs per step
    lr: float = Field(3e-4, gt=0)  # Adam learning rate
    tau: float = Field(0.005, gt=0, le=1)  # Polyak rate of the target embedding per step
    expectile: float = Field(0.95, gt=0.5, lt=1)  # > 0.5: values follow the best recorded futures
    gamma: float = Field(0.99, gt=0, lt=1)  # discount, and p of the geometric future goals
    seed: int = Field(0, ge=0)  # seeds initialisation and the sampled batches


class MapConfig(Section):
    """The pose-graph map of the recorded frames (posegraph.py) and the run-time localizer
    (localize.py), used when train.mode is map."""

    closure_similarity: float = Field(0.9, gt=0, le=1)  # cosine of a loop closure's frame pair
    closure_verify: float = Field(0.8, gt=0, le=1)  # cosine both step neighbours of the pair must keep
    closure_min_gap: int = Field(20, ge=1)  # frames of one episode closer than this in time never close
    closure_window: int = Field(1, ge=1)  # steps on both sides over which the pair's neighbours must keep closure_verify
    closure_support: int = Field(1, ge=0)  # closures whose neighbouring motion must confirm a closure (0: none)
    closure_support_window: int = Field(60, ge=1)  # ... lying within this many steps of it on both sides
    closure_support_move: float = Field(1.0, ge=0)  # ... from a view this many metres ...
    closure_support_turn_deg: float = Field(90.0, ge=0)  # ... or degrees apart
    closure_support_tolerance: float = Field(0.3, gt=0)  # ... with odometry motions agreeing this well (metres and rad)
    closure_sigma: float = Field(0.3, gt=0)  # metres (and rad): a closure's scale in the robust loss ...
    closure_sigma_start: float = Field(10.0, gt=0)  # ... reached from this one over factors of about 3 (graduated non-convexity)
    odometry_sigma_m: float = Field(0.02, gt=0)  # the odometry residuals' scale per step: metres on dx and dy ...
    odometry_sigma_rad: float = Field(0.03, gt=0)  # ... rad on dyaw ...
    odometry_sigma_turn: float = Field(0.2, ge=0)  # ... plus this share of the step's turn (wheel odometry spins worst)
    odometry_bias_sigma_rad: float = Field(0.005, gt=0)  # the map estimates a yaw-rate bias: about this size, rad per step ...
    odometry_bias_walk_rad: float = Field(0.0, ge=0)  # ... changing by about this much per step (0: no calibration) ...
    odometry_turn_scale_sigma: float = Field(0.05, gt=0)  # ... and per track a scale error of the turn of about this size
    solver: Literal["lbfgs", "gauss_newton"] = "gauss_newton"  # the joint optimization (gauss_newton: for long odometry tracks)
    iterations: int = Field(100, ge=0)  # solver steps at each closure scale
    top_k: int = Field(10, ge=1)  # localizer: similar recorded frames considered per step
    gate: float = Field(1.0, gt=0)  # localizer: metres from the odometry prediction a correction may lie
    gain: float = Field(0.3, gt=0, le=1)  # localizer: share of the difference corrected per step
    correction_temperature: float = Field(0.05, ge=0)  # localizer: candidates in the gate averaged by softmax(cos / this)
    max_misses: int = Field(4, ge=1)  # localizer: steps without a correction before restarting from retrieval
    goal_candidates: int = Field(10, ge=1)  # goal images: most similar frames re-ranked by embedding + thumbnail (1: the top one)
    goal_thumbnail_weight: float = Field(1.0, ge=0)  # goal images: the thumbnail cosine's weight beside the embedding's
    goal_average_radius: float = Field(1.0, ge=0)  # goal images: average candidates this near the best, metres (0: best alone)
    goal_average_temperature: float = Field(0.05, gt=0)  # goal images: ... weighted by softmax(score / this)
    thumbnail_size: int = Field(8, ge=1, le=64)  # map: pixels per side of the recorded frames' thumbnails (thumbnails.py)
    lookahead: float = Field(0.75, ge=0)  # waypoints: the policy's goal lies this far along the map's path, m (0: the goal)
    link: float = Field(0.3, gt=0)  # waypoints: map frames this close (metres) are joined in the path graph


class ArrivalConfig(Section):
    """How a shipped policy decides it has arrived (arrival.py), from what it knows at run time."""

    rule: Literal["map", "similarity", "map_and_similarity"] = "map_and_similarity"  # map pose near the goal's; paper's; both
    distance: float = Field(0.5, gt=0)  # map rules: metres between the robot's map pose and the goal image's
    heading_deg: float = Field(45.0, gt=0, le=180)  # map rules: heading difference, degrees


class UnblockConfig(Section):
    """Getting a held robot moving again from its odometry (unblock.py), shipped in the artifact."""

    enabled: bool = True  # slide (or turn) when the odometry shows the commanded forward motion did not happen
    progress: float = Field(0.3, gt=0, lt=1)  # held: less than this share of the commanded forward step happened


class PursuitConfig(Section):
    """The learning-free baseline: pure pursuit along the map's waypoints (controllers.py)."""

    speed: float = Field(1.0, gt=0, le=1)  # share of robot.vx_max on straight stretches
    turn_gain: float = Field(1.5, gt=0)  # yaw rate per radian of bearing to the waypoint, 1/s
    turn_in_place_deg: float = Field(60.0, gt=0, le=180)  # turn without driving when the waypoint is this far off the heading


class FQEConfig(Section):
    """fqe-select: fitted Q evaluation of every checkpoint (fqe.py), the best chosen. The fits' goals
    mix the geometric future and uniform goals (future_goals); the score's goals are uniform."""

    steps: int = Field(1000, ge=1)  # FQE gradient steps per checkpoint, each from a copy of the anchor
    anchor_steps: int = Field(2000, ge=0)  # steps of the shared anchor fit to the mixture of all checkpoints
    batch_size: int = Field(64, ge=2)  # transitions per FQE step and member
    hidden: int = Field(256, ge=8)  # FQE critic MLP width
    layers: int = Field(2, ge=1, le=8)  # FQE critic hidden layers
    lr: float = Field(1e-3, gt=0)  # Adam learning rate of the FQE critic
    tau: float = Field(0.3, gt=0, le=1)  # Polyak rate of the FQE target (fast: values must propagate in few steps)
    members: int = Field(8, ge=1, le=32)  # independent FQE fits side by side (own init, batches, target), scores averaged
    start_states: int = Field(512, ge=1)  # scored start states: episode-start frames (at most one per episode)
    eval_goals: int = Field(64, ge=1)  # scored goals: drawn uniformly from the valid goal set
    future_goals: float = Field(0.5, ge=0, le=1)  # share of fitting goals from the geometric future (train.geom_p), rest uniform
    measure_sr: bool = False  # fqe-audit: also evaluate every checkpoint in simulation (Spearman FQE vs SR)
    sr_task_sets: int = Field(1, ge=1, le=10)  # measure_sr: task sets per checkpoint, set k drawn with evaluate.seed + 1000 k
    seed: int = Field(0, ge=0)  # seeds the FQE fits, start states and goals


class EvalConfig(Section):
    """evaluate: the task sets in simulation and the ground truth the policies are judged by (evaluate.py).

    max_steps auto: the paper's 40 / 60 / 80 steps in simple / standard / complex, in other worlds
    twice the longest task at full speed.
    """

    goals: int = Field(40, ge=1)  # goal poses (40 x 5 starts: 200 episodes, standard error about 3 points at 20%)
    starts: int = Field(5, ge=1)  # random start poses per goal
    max_steps: int | Literal["auto"] = "auto"  # policy steps per episode (auto: per world, as above)
    compare_steps: int = Field(80, ge=0)  # the same episodes also scored at this step limit (0: not)
    min_start_distance: float = Field(1.0, ge=0)  # metres between start and goal
    goal_clearance: float = Field(0.35, ge=0)  # goal poses this far from walls and obstacles, metres (starts: robot.radius)
    success_distance: float = Field(0.5, gt=0)  # ground-truth success radius, metres
    success_heading_deg: float = Field(45.0, gt=0, le=180)  # ground-truth heading tolerance
    baselines: bool = True  # also evaluate the random, behaviour-cloning and pure-pursuit baselines
    baseline_episodes: int = Field(50, ge=0)  # ... on the first this many episodes (0: all); 50 = 10 goals x 5 starts
    batch: int = Field(25, ge=1)  # simulators stepped together
    seed: int = Field(1000, ge=0)  # seeds the tuning task set's goal and start poses (disjoint from collect seeds)
    heldout_seed: int = Field(424242, ge=0)  # seeds the held-out task set of the headline (never seed + 1000 k)
    heldout: bool = True  # also evaluate on the held-out task set

    @model_validator(mode="after")
    def _heldout_apart(self) -> "EvalConfig":
        if (self.heldout_seed - self.seed) % 1000 == 0:
            raise ValueError(f"evaluate.heldout_seed: {self.heldout_seed} is one of the tuning sets evaluate.seed + 1000 k")
        return self


# ---------------------------------------------------------------- real robots: import recorded logs
class IngestShard(Section):
    """One recorded real-robot log imported as a trajectory shard (the ingest stage's foreach)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_-]+$")  # shard id: data/traj/<name>.zarr
    source: str = Field(min_length=1)  # ROS 2 bag directory, ROS 1 .bag file, or a folder of frames + commands CSV


class IngestConfig(Section):
    """Importing recorded real-robot logs (importers/): topics, time matching, episode cuts, frame fit."""

    shards: list[IngestShard] = Field(default_factory=list)  # {name: {source}}: recorded logs to import (ingest@<name>)
    image_topic: str = "/camera/image_raw"  # bag topic of sensor_msgs/Image or sensor_msgs/CompressedImage
    command_topic: str = "/cmd_vel"  # bag topic of geometry_msgs/Twist (or TwistStamped) velocity commands
    match_tolerance: float = Field(0.1, gt=0)  # seconds: a frame must lie this close to its policy tick (< half a period)
    max_gap: float = Field(1.0, gt=0)  # seconds: a longer silence in the command stream ends an episode
    min_episode_steps: int = Field(8, ge=2)  # policy steps: shorter runs between gaps are dropped
    fit: Literal["center_crop", "stretch"] = "center_crop"  # how frames reach camera.width x height
    bad_frames: Literal["skip", "stop"] = "skip"  # an undecodable frame: skip it (its tick ends the episode; counted) or stop
    frames_dir: str = "frames"  # folder import: sub-folder of <timestamp_ns>.png/.jpg frames
    commands_csv: str = "commands.csv"  # folder import: CSV with t (s) or t_ns, vx, vy, wz (m/s, rad/s)
    odometry_topic: str = "/odom"  # bag topic of nav_msgs/Odometry (absent: the /tf transforms below)
    odometry_frame: str = "odom"  # /tf fallback: transforms from this frame ...
    base_frame: str = "base_link"  # ... to this one are the robot's odometry poses
    odometry_csv: str | None = "odometry.csv"  # folder import: CSV with t (s) or t_ns, x, y (m), yaw (rad); optional

    @field_validator("shards", mode="wrap")
    @classmethod
    def _by_name(cls, value, handler):
        return shards_by_name(value, handler)

    @model_validator(mode="after")
    def _unique_names(self) -> "IngestConfig":
        names = [s.name for s in self.shards]
        if len(set(names)) != len(names):
            raise ValueError("ingest.shards: shard names must be unique")
        return self


class Ros2Config(Section):
    """Live ROS 2 topics of collect-robot and navigate --robot ros2 (drivers/ros2.py)."""

    image_topic: str = "/camera/image_raw"  # live camera topic the driver subscribes to
    image_type: Literal["raw", "compressed"] = "raw"  # sensor_msgs/Image or sensor_msgs/CompressedImage
    command_topic: str = "/cmd_vel"  # velocity commands published at robot.smooth_hz
    command_type: Literal["twist", "twist_stamped"] = "twist"  # geometry_msgs/Twist or TwistStamped (Jazzy's diff_drive)
    command_frame_id: str = "base_link"  # TwistStamped header.frame_id
    guard_type: Literal["laserscan", "pointcloud2", "none"] = "laserscan"  # the guard's sensor; none: unguarded (warns)
    scan_topic: str = "/scan"  # the guard's LaserScan or PointCloud2 topic (never the policy's)
    scan_yaw_deg: float = Field(0.0, ge=-180, le=180)  # yaw of the scanner's zero angle from the robot's forward axis
    scan_x_offset: float = 0.0  # scanner position ahead of the body centre, metres
    cloud_z_min: float = -0.1  # PointCloud2: points from this height in the sensor frame (below: the floor) ...
    cloud_z_max: float = 0.5  # ... to this one (above: over the body) are obstacles, metres
    cloud_range_min: float = Field(0.0, ge=0)  # PointCloud2: points closer to the sensor are the robot itself, metres
    sensor_timeout: float = Field(1.0, gt=0)  # seconds: an older frame, scan or odometry counts as missing; the driver stops
    odometry_topic: str | None = "/odom"  # nav_msgs/Odometry the driver reads (null: none; map-mode policies refuse to run)
    node_name: str = Field("minav", pattern=r"^[A-Za-z][A-Za-z0-9_]*$")  # rclpy node name
    python: str | None = None  # the ROS 2 Python (e.g. /usr/bin/python3): rclpy runs in a bridge under it; null: in-process


class Params(Section):
    """The whole params.yaml: one section per stage (collect is required: it lists the shards)."""

    world: WorldConfig = WorldConfig()
    camera: CameraConfig = CameraConfig()
    robot: RobotConfig = RobotConfig()
    odometer: OdometerConfig = OdometerConfig()
    collect: CollectConfig
    encode: EncodeConfig = EncodeConfig()
    filter_goals: GoalsConfig = GoalsConfig()
    distance: DistanceConfig = DistanceConfig()
    map: MapConfig = MapConfig()
    train: TrainConfig = TrainConfig()
    fqe: FQEConfig = FQEConfig()
    arrival: ArrivalConfig = ArrivalConfig()
    pursuit: PursuitConfig = PursuitConfig()
    unblock: UnblockConfig = UnblockConfig()
    evaluate: EvalConfig = EvalConfig()
    ingest: IngestConfig = IngestConfig()  # optional: importing real-robot logs
    ros2: Ros2Config = Ros2Config()  # optional: live ROS 2 topics for collection and deployment

    def shard_names(self) -> list[str]:
        """Every trajectory shard, in the global frame order: simulated, then imported."""
        return [s.name for s in self.collect.shards] + [s.name for s in self.ingest.shards]

    @model_validator(mode="after")
    def _some_shards(self) -> "Params":
        names = self.shard_names()
        if not names:
            raise ValueError("collect.shards: list at least one shard (or import one under ingest.shards)")
        if len(set(names)) != len(names):
            raise ValueError("collect.shards and ingest.shards: shard names must be unique across both")
        return self


def _format_error(path: Path, err: ValidationError) -> str:
    first = err.errors()[0]
    key = ".".join(str(p) for p in first["loc"]) or "<root>"
    msg = first["msg"].removeprefix("Value error, ")  # pydantic's prefix to a validator's own message
    if first["type"] == "extra_forbidden":
        msg = "unknown key (typo?)"
    return f"{path}: {key}: {msg}"


def _yaml_where(exc: yaml.YAMLError) -> str:
    """' at line L, column C: problem (context)' of a YAML error, 1-based, on one line."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    where = "" if mark is None else f" at line {mark.line + 1}, column {mark.column + 1}"
    context, start = getattr(exc, "context", None), getattr(exc, "context_mark", None)
    if context and start is not None:
        problem += f" ({context} from line {start.line + 1}, column {start.column + 1})"
    return f"{where}: {problem}"


def read_mapping(path: str | Path, what: str) -> dict:
    """A YAML file's top-level mapping; ParamsError with one line when it is missing, not YAML or no mapping."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: not found (expected {what})") from None
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML{_yaml_where(exc)}") from None
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: expected a mapping of {what}, got {type(raw).__name__}")
    return raw


def load_model(path: str | Path, model: type[BaseModel], what: str):
    """Read a YAML file into a pydantic `model`; ParamsError with one line naming the key."""
    path = Path(path)
    raw = read_mapping(path, what)
    try:
        return model.model_validate(raw)
    except ValidationError as err:
        raise ParamsError(_format_error(path, err)) from None


def load_params(path: str | Path = "params.yaml") -> Params:
    """Read and validate params.yaml; raise ParamsError with one line naming the key."""
    return load_model(path, Params, "the pipeline's params.yaml")
