"""A map of the recorded frames from odometry and visual loop closures (a pose graph).

Nodes are the frames' poses (x, y, yaw) in one map frame. Edges are each recorded step's
odometry (the next pose in the axes of the current one) and visual loop closures: frame pairs
whose centred embeddings are near-identical, and stay so one step before and one step after,
taken as the same pose. Odometry runs along a track: one episode where the simulator
teleports the robot to each episode's start, a shard's consecutive episodes where the robot
drove on across them (`collect.episode_start: continue`, a real robot), and consecutive shards
where each drove on from the one before (`collect.shard_start: continue`). Closures alone tie
tracks together: each episode's odometry chain is placed rigidly, one episode at a time (one
that a bridge, the odometry step from its track's previous or next episode, joins to those
placed, by that step; else the one with most closures to them, by a least-squares fit of the
closures' positions), then all poses are optimized jointly (L-BFGS or Gauss-Newton): squared odometry
residuals plus a Cauchy loss on the closures, which keeps the few false ones from pulling the
map apart.
The map is unique up to a rigid motion; ground truth, where there is one, only measures it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from minav_core.config import MapConfig


@dataclass
class PoseGraphMap:
    poses: torch.Tensor  # [N, 3] float64 map poses (x, y, yaw)
    closures: torch.Tensor  # [C, 2] int64 frame pairs taken as the same place
    mapped: torch.Tensor  # [N] bool: frames of the placed episodes (the largest group closures join)
    episode_mapped: torch.Tensor  # [E] bool: the same per episode

    @property
    def unplaced_episodes(self) -> int:
        """Episodes outside the map (no chain of closures joins them to it)."""
        return len(self.episode_mapped) - int(self.episode_mapped.sum())


def wrap(angle: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(angle), torch.cos(angle))


def relative_pose(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pose b in the axes of pose a ([..., 3] each)."""
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = torch.cos(a[..., 2]), torch.sin(a[..., 2])
    return torch.stack([c * dx + s * dy, -s * dx + c * dy, wrap(b[..., 2] - a[..., 2])], -1)


def compose(a: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """The pose reached from a by the relative motion z (the inverse of relative_pose)."""
    c, s = torch.cos(a[..., 2]), torch.sin(a[..., 2])
    return torch.stack([a[..., 0] + c * z[..., 0] - s * z[..., 1], a[..., 1] + s * z[..., 0] + c * z[..., 1],
                        wrap(a[..., 2] + z[..., 2])], -1)


def odometry_steps(ep_end: torch.Tensor) -> torch.Tensor:
    """Frames t whose successor t + 1 lies in the same episode (the odometry edges' tails)."""
    t = torch.arange(ep_end.numel())
    return t[t < ep_end]


def noisy_motion(z: torch.Tensor, relative_noise: float, gen: torch.Generator) -> torch.Tensor:
    """What a wheel odometer reads for the true relative motions z [M, 3]: each component scaled
    by 1 + N(0, relative_noise), plus N(0, 5 mm) on the translation and N(0, 0.01 rad) on the turn."""
    z = z.double()
    scale = 1 + relative_noise * torch.randn(z.shape, generator=gen, dtype=torch.float64)
    floor = torch.randn(z.shape, generator=gen, dtype=torch.float64) * torch.tensor([0.005, 0.005, 0.01], dtype=torch.float64)
    return z * scale + floor


def simulated_odometry(pose: torch.Tensor, ep_end: torch.Tensor, relative_noise: float = 0.05,
                       seed: int = 0) -> torch.Tensor:
    """The simulated robot's odometry of its recorded steps [M, 3] (rows follow odometry_steps)."""
    t = odometry_steps(ep_end)
    return noisy_motion(relative_pose(pose[t].double(), pose[t + 1].double()), relative_noise,
                        torch.Generator().manual_seed(seed))


def visual_closures(feat: torch.Tensor, ep_start: torch.Tensor, ep_end: torch.Tensor, cfg: MapConfig,
                    chunk: int = 2048) -> torch.Tensor:
    """Pairs (i < j) [C, 2] with cos(f_i, f_j) >= closure_similarity and cos(f_{i-k}, f_{j-k}),
    cos(f_{i+k}, f_{j+k}) >= closure_verify for k = 1 .. closure_window, all these neighbours
    inside their episodes; rows of one episode closer than closure_min_gap steps are never a
    closure (they are odometry's)."""
    f = feat.float()
    n, w = f.shape[0], cfg.closure_window
    idx = torch.arange(n)
    inner = (idx - w >= ep_start) & (idx + w <= ep_end)  # the window's neighbours exist
    prev, nxt = f[(idx - 1).clamp(min=0)], f[(idx + 1).clamp(max=n - 1)]
    pairs = []
    for a in range(0, n, chunk):
        rows = idx[a:a + chunk]
        ok = (f[rows] @ f.T >= cfg.closure_similarity) & (prev[rows] @ prev.T >= cfg.closure_verify)
        ok &= nxt[rows] @ nxt.T >= cfg.closure_verify
        ok &= inner[rows, None] & inner[None, :] & (idx[None, :] > rows[:, None])
        ok &= ~((ep_start[rows, None] == ep_start[None, :]) & (idx[None, :] - rows[:, None] < cfg.closure_min_gap))
        i, j = ok.nonzero(as_tuple=True)
        pairs.append(torch.stack([rows[i], j], 1))
    pairs = torch.cat(pairs)
    for k in range(2, w + 1):  # the wider window, on the pairs found (few)
        i, j = pairs[:, 0], pairs[:, 1]
        keep = ((f[i - k] * f[j - k]).sum(1) >= cfg.closure_verify) & ((f[i + k] * f[j + k]).sum(1) >= cfg.closure_verify)
        pairs = pairs[keep]
    return pairs


def consistent_closures(closures: torch.Tensor, chains: torch.Tensor, ep_start: torch.Tensor, cfg: MapConfig) -> torch.Tensor:
    """The closures [C, 2] that at least cfg.closure_support others confirm: a closure (i', j') of
    the same two episodes, within closure_support_window steps of (i, j) on both sides, whose
    odometry motion i -> i' matches j -> j' (within closure_support_tolerance, metres and rad),
    from a view apart (at least closure_support_move metres or closure_support_turn_deg away).
    Look-alike places (a blank wall seen close up) match in appearance but not in the motion
    around them. chains [N, 3] are the episodes' odometry poses (odometry_chains)."""
    if cfg.closure_support == 0 or closures.shape[0] == 0:
        return closures
    ci, cj, chains = closures[:, 0], closures[:, 1], chains.double()
    key = ep_start[ci] * ep_start.numel() + ep_start[cj]  # one group per pair of episodes
    order = torch.argsort(key, stable=True)
    support = torch.zeros(closures.shape[0], dtype=torch.int64)
    tol, w, turn = cfg.closure_support_tolerance, cfg.closure_support_window, math.radians(cfg.closure_support_turn_deg)
    for group in torch.split(order, torch.unique_consecutive(key[order], return_counts=True)[1].tolist()):
        i, j = ci[group], cj[group]
        near = ((i[:, None] - i[None, :]).abs() <= w) & ((j[:, None] - j[None, :]).abs() <= w)
        a = relative_pose(chains[i][:, None], chains[i][None, :])  # i -> i' in i's axes, [k, k, 3]
        b = relative_pose(chains[j][:, None], chains[j][None, :])
        agree = ((a[..., :2] - b[..., :2]).norm(dim=-1) < tol) & (wrap(a[..., 2] - b[..., 2]).abs() < tol)
        apart = (a[..., :2].norm(dim=-1) >= cfg.closure_support_move) | (a[..., 2].abs() >= turn)
        support[group] = (near & agree & apart).sum(1)
    return closures[support >= cfg.closure_support]


def inverse(a: torch.Tensor) -> torch.Tensor:
    """The relative motion undoing a ([..., 3]): compose(a, inverse(a)) is the identity."""
    return relative_pose(a, torch.zeros_like(a))


def odometry_chains(z: torch.Tensor, ep_start: torch.Tensor, ep_end: torch.Tensor) -> torch.Tensor:
    """Each episode's poses integrated from its own origin [N, 3] (z rows follow odometry_steps)."""
    chains = np.zeros((ep_start.numel(), 3))
    zz = z.numpy()
    for row, t in enumerate(odometry_steps(ep_end).tolist()):
        x, y, yaw = chains[t]
        dx, dy, dyaw = zz[row]
        c, s = math.cos(yaw), math.sin(yaw)
        chains[t + 1] = (x + c * dx - s * dy, y + s * dx + c * dy, math.atan2(math.sin(yaw + dyaw), math.cos(yaw + dyaw)))
    return torch.from_numpy(chains)


def fit_rigid(src: torch.Tensor, dst: torch.Tensor, rounds: int = 3) -> torch.Tensor:
    """The rotation + translation (tx, ty, theta) taking points src [K, 2] onto dst [K, 2] in least
    squares, refitted `rounds` times without the pairs beyond 3 median residuals (at least 0.3 m)."""
    keep = torch.ones(src.shape[0], dtype=torch.bool)
    for _ in range(rounds):
        a, b = src[keep], dst[keep]
        ma, mb = a.mean(0), b.mean(0)
        h = (a - ma).T @ (b - mb)
        theta = math.atan2(float(h[0, 1] - h[1, 0]), float(h[0, 0] + h[1, 1]))
        rot = torch.tensor([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]], dtype=src.dtype)
        shift = mb - rot @ ma
        residual = (src @ rot.T + shift - dst).norm(dim=1)
        keep = residual <= max(3 * float(residual[keep].median()), 0.3)
    return torch.tensor([float(shift[0]), float(shift[1]), theta], dtype=torch.float64)


def place_episodes(chains: torch.Tensor, episode: torch.Tensor, closures: torch.Tensor, bridges: torch.Tensor | None = None,
                   bridge_z: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Chains moved into one frame, greedily: start from the best-linked episode of the
    largest group that closures and bridges join (most frames), then always place an episode
    bridged to one placed (by the bridge's odometry step: exact up to one step's noise), else
    the one with most closures to those placed. Bridges [B, 2] are frame pairs (an episode's
    last frame, the next episode's first) one odometry step bridge_z [B, 3] apart. Returns the
    poses and which episodes were placed [E] (bool); the others share no link with that group,
    so no map can hold them with it, and keep their own chains' poses."""
    n_ep = int(episode.max()) + 1
    if bridges is None:
        bridges, bridge_z = torch.zeros(0, 2, dtype=torch.long), torch.zeros(0, 3, dtype=torch.float64)
    ea, eb = episode[closures[:, 0]], episode[closures[:, 1]]
    cross = ea != eb
    counts = torch.zeros(n_ep, n_ep, dtype=torch.long)
    counts.index_put_((ea[cross], eb[cross]), torch.ones(int(cross.sum()), dtype=torch.long), accumulate=True)
    counts = counts + counts.T
    ba, bb = episode[bridges[:, 0]], episode[bridges[:, 1]]
    bridged = torch.zeros(n_ep, n_ep, dtype=torch.bool)
    bridged[ba, bb] = True
    bridged |= bridged.T.clone()
    group = largest_group((counts > 0) | bridged, torch.bincount(episode, minlength=n_ep))
    placed = torch.zeros(n_ep, dtype=torch.bool)
    placed[int(counts.sum(1).masked_fill(~group, -1).argmax())] = True
    poses = chains.clone()
    while True:
        by_bridge = bridged[:, placed].any(1) & ~placed
        if bool(by_bridge.any()):
            e = int(by_bridge.nonzero()[0])
            move = bridge_move(e, chains, poses, placed, ba, bb, bridges, bridge_z)
        else:
            links = counts[:, placed].sum(1).masked_fill(placed, 0)
            e = int(links.argmax())
            if int(links[e]) == 0:
                return poses, placed
            here = (ea == e) & placed[eb] & (eb != e)
            there = (eb == e) & placed[ea] & (ea != e)
            mine = torch.cat([closures[here, 0], closures[there, 1]])
            theirs = torch.cat([closures[here, 1], closures[there, 0]])
            move = fit_rigid(chains[mine, :2], poses[theirs, :2])
        placed[e] = True
        rows = episode == e
        poses[rows] = compose(move.expand(int(rows.sum()), 3), chains[rows])


def bridge_move(e: int, chains, poses, placed, ba, bb, bridges, bridge_z) -> torch.Tensor:
    """The rigid motion placing episode e's chain by one bridge to a placed episode: its first
    frame one step after the previous episode's last, or its last one step before the next's first."""
    after = (bb == e) & placed[ba]
    if bool(after.any()):  # the previous episode is placed: e's first frame follows its last
        k = int(after.nonzero()[0])
        target, frame = compose(poses[bridges[k, 0]], bridge_z[k]), bridges[k, 1]
    else:  # the next episode is placed: e's last frame precedes its first
        k = int(((ba == e) & placed[bb]).nonzero()[0])
        target, frame = compose(poses[bridges[k, 1]], inverse(bridge_z[k])), bridges[k, 0]
    return compose(target, inverse(chains[frame]))


def largest_group(linked: torch.Tensor, size: torch.Tensor) -> torch.Tensor:
    """The connected group of nodes (linked: [E, E] bool adjacency) of the largest total `size`, as a mask [E]."""
    label = torch.arange(linked.shape[0])
    while True:  # every node takes the smallest label among itself and its neighbours, until none changes
        spread = torch.where(linked, label[None, :], label[:, None]).min(dim=1).values
        if torch.equal(spread, label):
            break
        label = spread
    totals = torch.zeros(linked.shape[0], dtype=size.dtype).index_add_(0, label, size)
    return label == int(totals.argmax())


def odometry_sigma(z: torch.Tensor, cfg: MapConfig) -> np.ndarray:
    """Each step's odometry residual scale [M, 3] (m, m, rad) for odometry z [M, 3]: a floor, and on
    the yaw a share of the step's own turn, as wheel odometry's heading errs most where it spins."""
    turn = np.abs(z[:, 2].double().numpy())
    sigma = np.empty((len(turn), 3))
    sigma[:, :2] = cfg.odometry_sigma_m
    sigma[:, 2] = np.hypot(cfg.odometry_sigma_rad, cfg.odometry_sigma_turn * turn)
    return sigma


@dataclass
class Calibration:
    """The correlated errors of wheel odometry's heading, estimated by the map beside the poses:
    a yaw-rate bias (a drifting gyro, unequal wheels), one unknown per odometry step in rad per
    step, near 0 at each track's start and wandering slowly along it (a random walk), and per
    track a scale error of the turn (a wrong wheel base). theta = [biases (M), turn scales (T)]."""

    track: np.ndarray  # [M] each step's track
    first: np.ndarray  # [T] each track's first step (rows of odometry_steps)
    walk: np.ndarray  # [W, 2] consecutive steps of one track
    bias_sigma: float
    walk_sigma: float
    scale_sigma: float

    @property
    def size(self) -> int:
        return len(self.track) + len(self.first)

    def corrected(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The motion the odometry z [M, 3] stands for once its heading's errors theta are taken out."""
        out = z.copy()
        out[:, 2] = z[:, 2] * (1 + theta[len(z) + self.track]) + theta[:len(z)]
        return out

    def prior(self, theta: np.ndarray) -> np.ndarray:
        """The whitened prior residuals: each track's first bias near 0, then slow steps; scales near 1."""
        bias = theta[:len(self.track)]
        walk = (bias[self.walk[:, 1]] - bias[self.walk[:, 0]]) / self.walk_sigma
        return np.concatenate([bias[self.first] / self.bias_sigma, walk, theta[len(self.track):] / self.scale_sigma])


def calibration(t: torch.Tensor, track_end: torch.Tensor, cfg: MapConfig) -> Calibration | None:
    """The Calibration of the odometry steps t (odometry_steps(track_end)); None where cfg turns it off."""
    if cfg.odometry_bias_walk_rad == 0:
        return None
    same = track_end[t[1:]] == track_end[t[:-1]]
    rows = torch.arange(t.numel())
    first = torch.cat([rows[:1], rows[1:][~same]])
    track = torch.cat([torch.zeros(1, dtype=torch.long), torch.cumsum((~same).long(), 0)])
    return Calibration(track.numpy(), first.numpy(), torch.stack([rows[:-1][same], rows[1:][same]], 1).numpy(),
                       cfg.odometry_bias_sigma_rad, cfg.odometry_bias_walk_rad, cfg.odometry_turn_scale_sigma)


def optimize_graph(init: torch.Tensor, t: torch.Tensor, z: torch.Tensor, closures: torch.Tensor,
                   cfg: MapConfig, cal: Calibration | None = None) -> torch.Tensor:
    """Poses minimizing sum ||(relative_pose(x_t, x_{t+1}) - m_t) / sigma_t||^2 (odometry_sigma)
    + sum log(1 + (||p_i - p_j||^2 + wrap(yaw_i - yaw_j)^2) / sigma_c^2) over the closures, where
    m_t is the odometry z_t, or with cal (gauss_newton only) z_t with its heading's errors,
    estimated jointly under their prior, taken out (Calibration).

    sigma_c shrinks from closure_sigma_start to closure_sigma over factors of about 3 (graduated
    non-convexity: far-off closures pull first, then only near ones count), `iterations` steps
    of `cfg.solver` at each scale."""
    ratio = max(cfg.closure_sigma_start / cfg.closure_sigma, 1.0)
    x, sigma = init.double(), odometry_sigma(z, cfg)
    theta = np.zeros(cal.size if cal is not None else 0)
    for sigma_c in np.geomspace(max(cfg.closure_sigma_start, cfg.closure_sigma), cfg.closure_sigma,
                                1 + math.ceil(math.log(ratio, 3) - 1e-9)):
        if cfg.solver == "lbfgs":
            x = lbfgs(x, t, z.double(), closures, float(sigma_c), cfg.iterations, torch.from_numpy(sigma))
        else:
            xn, theta = gauss_newton(x.numpy().copy(), t.numpy(), z.double().numpy(), closures[:, 0].numpy(),
                                     closures[:, 1].numpy(), float(sigma_c), cfg.iterations, sigma, cal, theta)
            x = torch.from_numpy(xn)
    return x


def lbfgs(init: torch.Tensor, t: torch.Tensor, z: torch.Tensor, closures: torch.Tensor, sigma_c: float,
          iterations: int, sigma: torch.Tensor) -> torch.Tensor:
    """`iterations` L-BFGS steps on optimize_graph's loss at closure scale sigma_c, odometry scales
    sigma [M, 3] (converges slowly on long odometry chains, which are stiff: the gauss_newton solver is for those)."""
    x = init.clone().requires_grad_(True)
    ci, cj = closures[:, 0], closures[:, 1]
    opt = torch.optim.LBFGS([x], lr=1, max_iter=50, history_size=20, line_search_fn="strong_wolfe")

    def loss() -> torch.Tensor:
        opt.zero_grad()
        r = relative_pose(x[t], x[t + 1]) - z
        r = torch.cat([r[:, :2], wrap(r[:, 2:])], 1) / sigma
        c = ((x[ci, :2] - x[cj, :2]).pow(2).sum(1) + wrap(x[ci, 2] - x[cj, 2]).pow(2)) / sigma_c ** 2
        total = r.pow(2).sum() + torch.log1p(c).sum()
        total.backward()
        return total

    for _ in range(iterations):
        opt.step(loss)
    return x.detach()


def graph_residuals(x: np.ndarray, t: np.ndarray, z: np.ndarray, ci: np.ndarray, cj: np.ndarray, sigma_c: float,
                    sigma: np.ndarray):
    """Whitened odometry residuals [M, 3] (scales sigma [M, 3]) against the motions z, closure residuals [C, 3]
    and the odometry terms' partials."""
    xt = torch.from_numpy(x)
    rel = relative_pose(xt[t], xt[t + 1]) - torch.from_numpy(z)
    odo = torch.cat([rel[:, :2], wrap(rel[:, 2:])], 1).numpy()
    closure = torch.cat([xt[ci, :2] - xt[cj, :2], wrap(xt[ci, 2:] - xt[cj, 2:])], 1).numpy()
    fwd, side = odo[:, 0] + z[:, 0], odo[:, 1] + z[:, 1]  # relative_pose(a, b)'s translation
    yaw = x[t, 2]
    return odo / sigma, closure / sigma_c, (np.cos(yaw), np.sin(yaw), fwd, side)


def graph_jacobian(n: int, t: np.ndarray, ci: np.ndarray, cj: np.ndarray, partials, closure_scale: np.ndarray,
                   sigma: np.ndarray):
    """The sparse Jacobian [3M + 3C, 3N] of the whitened residuals (odometry rows by sigma [M, 3], closure
    rows scaled by closure_scale [C])."""
    import scipy.sparse as sp  # the map's solver only: the run time (localize.py) needs no scipy

    c, s, fwd, side = partials
    sx, sy, syaw = sigma.T
    one = np.ones(len(t))
    ia, ib, rows = 3 * t, 3 * (t + 1), 3 * np.arange(len(t))
    # d relative_pose(a, b) / d(a, b), rows fwd, side, yaw
    parts = [(rows, ia, -c / sx), (rows, ia + 1, -s / sx), (rows, ia + 2, side / sx), (rows, ib, c / sx),
             (rows, ib + 1, s / sx), (rows + 1, ia, s / sy), (rows + 1, ia + 1, -c / sy), (rows + 1, ia + 2, -fwd / sy),
             (rows + 1, ib, -s / sy), (rows + 1, ib + 1, c / sy), (rows + 2, ia + 2, -one / syaw), (rows + 2, ib + 2, one / syaw)]
    closure_rows = 3 * len(t) + 3 * np.arange(len(ci))
    for d in range(3):
        parts += [(closure_rows + d, 3 * ci + d, closure_scale), (closure_rows + d, 3 * cj + d, -closure_scale)]
    r, col, val = (np.concatenate(v) for v in zip(*parts))
    return sp.csr_matrix((val, (r, col)), shape=(3 * len(t) + 3 * len(ci), 3 * n))


def calibration_jacobian(cal: Calibration, z: np.ndarray, sigma: np.ndarray, n_closure_rows: int):
    """The Jacobian columns [3M + 3C + P, M + T] of the residuals in the calibration unknowns (the last P rows: the prior's)."""
    import scipy.sparse as sp

    m, n_track, n_walk = len(z), len(cal.first), len(cal.walk)
    prior_rows = 3 * m + n_closure_rows + np.arange(2 * n_track + n_walk)
    yaw_rows = 3 * np.arange(m) + 2
    parts = [(yaw_rows, np.arange(m), -1 / sigma[:, 2]), (yaw_rows, m + cal.track, -z[:, 2] / sigma[:, 2]),
             (prior_rows[:n_track], cal.first, np.full(n_track, 1 / cal.bias_sigma)),
             (prior_rows[n_track:n_track + n_walk], cal.walk[:, 1], np.full(n_walk, 1 / cal.walk_sigma)),
             (prior_rows[n_track:n_track + n_walk], cal.walk[:, 0], np.full(n_walk, -1 / cal.walk_sigma)),
             (prior_rows[n_track + n_walk:], m + np.arange(n_track), np.full(n_track, 1 / cal.scale_sigma))]
    r, col, val = (np.concatenate(v) for v in zip(*parts))
    return sp.csr_matrix((val, (r, col)), shape=(int(prior_rows[-1]) + 1, m + n_track))


def solve_normal(h, g: np.ndarray, n_dense: int) -> np.ndarray:
    """h^-1 g for the sparse symmetric h [K, K] whose last n_dense unknowns touch most others: their
    Schur complement keeps those dense columns out of the sparse factorization."""
    from scipy.sparse.linalg import splu, spsolve

    if n_dense == 0:
        return spsolve(h, g)
    k = h.shape[0] - n_dense
    h = h.tocsc()
    b, d = h[:k, k:].toarray(), h[k:, k:].toarray()
    y = splu(h[:k, :k].tocsc()).solve(np.column_stack([g[:k], b]))
    tail = np.linalg.solve(d - b.T @ y[:, 1:], g[k:] - b.T @ y[:, 0])
    return np.concatenate([y[:, 0] - y[:, 1:] @ tail, tail])


def gauss_newton(x: np.ndarray, t: np.ndarray, z: np.ndarray, ci: np.ndarray, cj: np.ndarray, sigma_c: float,
                 iterations: int, sigma: np.ndarray, cal: Calibration | None = None, theta: np.ndarray | None = None,
                 prior: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Up to `iterations` damped Gauss-Newton steps on optimize_graph's loss at closure scale sigma_c
    (odometry scales sigma [M, 3]), from poses x and (with cal) calibration theta; returns both:
    the sparse normal equations, the Cauchy loss as iteratively reweighted least squares (weight
    1 / (1 + r^2)) and Levenberg-Marquardt damping; a tiny ridge keeps them solvable along the
    map's free rigid motion and for any group that no link joins."""
    import scipy.sparse as sp

    theta = np.zeros(0) if theta is None or cal is None else theta
    n_dense = 0 if cal is None else len(cal.first)

    def residuals(x, theta):
        motion = z if cal is None else cal.corrected(z, theta)
        odo, closure, partials = graph_residuals(x, t, motion, ci, cj, sigma_c, sigma)
        return odo, closure, partials, (np.zeros(0) if cal is None else cal.prior(theta))

    def loss(odo, closure, calib):
        return float((odo ** 2).sum() + np.log1p((closure ** 2).sum(1)).sum() + (calib ** 2).sum())

    odo, closure, partials, calib = residuals(x, theta)
    current, damping = loss(odo, closure, calib), 1e-4
    cal_jac = None if cal is None else calibration_jacobian(cal, z, sigma, 3 * len(ci))  # constant: linear in theta
    for _ in range(iterations):
        root_w = 1.0 / np.sqrt(1.0 + (closure ** 2).sum(1))  # IRLS: the square root of the Cauchy loss's weight
        jac = graph_jacobian(len(x), t, ci, cj, partials, root_w / sigma_c, sigma)
        if cal is not None:
            jac = sp.vstack([jac, sp.csr_matrix((len(calib), jac.shape[1]))])
            jac = sp.hstack([jac, cal_jac]).tocsr()
        hessian = (jac.T @ jac).tocsc()
        grad = jac.T @ np.concatenate([odo.reshape(-1), (closure * root_w[:, None]).reshape(-1), calib])
        while True:
            step = solve_normal(hessian + sp.diags(damping * hessian.diagonal() + prior), -grad, n_dense)
            trial, t_theta = x + step[:x.size].reshape(-1, 3), theta + step[x.size:]
            trial[:, 2] = np.arctan2(np.sin(trial[:, 2]), np.cos(trial[:, 2]))
            t_odo, t_closure, t_partials, t_calib = residuals(trial, t_theta)
            if (value := loss(t_odo, t_closure, t_calib)) < current:
                break
            damping *= 10
            if damping > 1e4:  # no step lowers the loss: converged
                return x, theta
        converged = current - value < 1e-9 * current
        x, theta, odo, closure, partials, calib, current = trial, t_theta, t_odo, t_closure, t_partials, t_calib, value
        damping = max(damping / 10, 1e-7)
        if converged:
            break
    return x, theta


def build_map(feat: torch.Tensor, ep_start: torch.Tensor, ep_end: torch.Tensor, odometry: torch.Tensor,
              cfg: MapConfig = MapConfig(), track_end: torch.Tensor | None = None,
              keep_closures: Callable[[torch.Tensor], torch.Tensor] | None = None) -> PoseGraphMap:
    """The pose-graph map of N frames: features [N, D] (centred, unit norm), episode bounds [N],
    odometry [M, 3] on the rows of odometry_steps(track_end); track_end [N] is each frame's
    last frame of odometry (default: its episode's end; later ones where the robot drove on).
    keep_closures (closures [C, 2] -> bool [C]) filters the closures: for diagnostics only
    (benchmarks/map_rungs.py keeps the truly near ones)."""
    track_end = ep_end if track_end is None else track_end
    t = odometry_steps(track_end)
    if odometry.shape != (t.numel(), 3):
        raise ValueError(f"odometry has shape {list(odometry.shape)}, expected [{t.numel()}, 3] (one row per step)")
    odometry = odometry.double()
    episode = torch.unique(ep_start, return_inverse=True)[1]
    bridge = t == ep_end[t]  # steps from an episode's last frame into the next episode of its track
    chains = odometry_chains(odometry[~bridge], ep_start, ep_end)
    closures = consistent_closures(visual_closures(feat, ep_start, ep_end, cfg), chains, ep_start, cfg)
    if keep_closures is not None:
        closures = closures[keep_closures(closures)]
    bridges = torch.stack([t[bridge], t[bridge] + 1], 1)
    init, placed = place_episodes(chains, episode, closures, bridges, odometry[bridge])
    cal = calibration(t, track_end, cfg) if cfg.solver == "gauss_newton" else None
    return PoseGraphMap(optimize_graph(init, t, odometry, closures, cfg, cal), closures, placed[episode], placed)


def aligned_errors(map_pose: torch.Tensor, true_pose: torch.Tensor) -> torch.Tensor:
    """Per-frame position errors [N] after the rigid motion that best fits the map onto the truth."""
    move = fit_rigid(map_pose[:, :2].double(), true_pose[:, :2].double(), rounds=1)
    moved = compose(move.expand(map_pose.shape[0], 3), map_pose.double())
    return (moved[:, :2] - true_pose[:, :2].double()).norm(dim=1)
