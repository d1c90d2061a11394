"""Match a frame stream and a command stream in time and resample both at the policy rate.

Policy ticks are laid every 1/rate seconds over the time both streams cover (the last
command counts as held for one nominal command interval). A tick is
usable when a frame lies within `tolerance` of it and the command stream has no silence
longer than `max_gap` across the tick's period. The action of a tick is the time average
of the zero-order-held command over [tick, tick + period): exact for commands published
at the policy rate, the mean executed velocity for a faster (smoothed) command stream.
Where the log has odometry, a tick also needs odometry samples around its frame's time
with no silence longer than `max_gap` between them (importers/odometry.py).
Consecutive usable ticks form episodes; runs shorter than `min_steps` are dropped.
All of it is index arithmetic over sorted timestamps (no per-sample loops).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from minav_core.importers.errors import NoOverlapError

if TYPE_CHECKING:
    from minav_core.importers.odometry import OdometryTrack

NS = 1_000_000_000


@dataclass
class Alignment:
    tick_ns: np.ndarray  # int64 [N] policy tick times, nanoseconds (source clock)
    frame_index: np.ndarray  # int64 [N] index into the frame timestamps, strictly increasing
    frame_ns: np.ndarray  # int64 [N] those frames' timestamps
    velocity: np.ndarray  # float64 [N, 3] held-command average over each tick's period
    episode_ends: np.ndarray  # int64 [E] cumulative
    ticks_total: int  # ticks laid over the common time span
    ticks_without_frame: int  # of those, ticks with no frame within tolerance
    ticks_stale_command: int  # of those, ticks whose period crosses a command gap > max_gap
    ticks_without_odometry: int = 0  # of those, ticks whose frame time the odometry does not cover


def _nearest(sorted_t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index of the nearest element of sorted_t for every query value."""
    right = np.clip(np.searchsorted(sorted_t, query), 1, len(sorted_t) - 1)
    left = right - 1
    return np.where(np.abs(sorted_t[left] - query) <= np.abs(sorted_t[right] - query), left, right)


def _held_integral(cmd_t: np.ndarray, cmd_v: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Integral from cmd_t[0] to s of the zero-order-held command signal (s within the command span)."""
    k = np.clip(np.searchsorted(cmd_t, s, side="right") - 1, 0, len(cmd_t) - 1)
    return cum[k] + cmd_v[k] * (s - cmd_t[k])[:, None]


def _long_runs(usable: np.ndarray, min_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """bool [N] -> (indices of the True entries in runs of at least min_steps, cumulative run ends)."""
    edges = np.diff(np.concatenate([[0], usable.astype(np.int8), [0]]))
    run_start, run_stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep_run = run_stop - run_start >= min_steps
    usable_ticks = np.flatnonzero(usable)
    run_of_tick = np.searchsorted(run_start, usable_ticks, side="right") - 1
    return usable_ticks[keep_run[run_of_tick]], np.cumsum((run_stop - run_start)[keep_run]).astype(np.int64)


def drop_ticks(a: Alignment, bad_rows, min_steps: int) -> tuple[Alignment, np.ndarray]:
    """The alignment without the ticks at rows `bad_rows` (e.g. their frame would not decode): each
    ends its episode there, and the pieces shorter than min_steps go too. -> (alignment, kept rows)."""
    usable = np.ones(len(a.tick_ns), bool)
    usable[np.asarray(bad_rows, np.int64)] = False
    breaks = np.zeros(len(a.tick_ns) + len(a.episode_ends), bool)  # a False between episodes splits them
    slots = np.arange(len(a.tick_ns)) + np.searchsorted(a.episode_ends, np.arange(len(a.tick_ns)), side="right")
    breaks[slots] = usable
    kept_slots, ends = _long_runs(breaks, min_steps)
    kept = np.searchsorted(slots, kept_slots)
    return Alignment(tick_ns=a.tick_ns[kept], frame_index=a.frame_index[kept], frame_ns=a.frame_ns[kept],
                     velocity=a.velocity[kept], episode_ends=ends, ticks_total=a.ticks_total,
                     ticks_without_frame=a.ticks_without_frame, ticks_stale_command=a.ticks_stale_command,
                     ticks_without_odometry=a.ticks_without_odometry), kept


def align_streams(frame_ns: np.ndarray, cmd_ns: np.ndarray, cmd_vel: np.ndarray, *, rate_hz: float,
                  tolerance_s: float, max_gap_s: float, min_steps: int,
                  frames_label: str, commands_label: str, odometry: OdometryTrack | None = None) -> Alignment:
    """frame_ns int64 [F] and cmd_ns int64 [M] sorted; cmd_vel [M, 3]. Raises NoOverlapError."""
    period = 1.0 / rate_hz
    if tolerance_s >= period / 2:
        raise NoOverlapError(f"ingest.match_tolerance={tolerance_s:g} s must be below half the policy period "
                             f"({period / 2:g} s at robot.control_hz={rate_hz:g}), or frames repeat")
    origin = min(int(frame_ns[0]), int(cmd_ns[0]))
    ft = (np.asarray(frame_ns, np.int64) - origin) / NS  # seconds, float64 relative to the first message
    ct = (np.asarray(cmd_ns, np.int64) - origin) / NS
    cv = np.asarray(cmd_vel, np.float64)
    # the last command holds for one nominal command interval; a tick needs a frame near it and
    # commands over its whole period
    hold = float(np.median(np.diff(ct))) if len(ct) > 1 else 0.0
    start = max(ft[0], ct[0])
    last_tick = min(ft[-1] + tolerance_s, ct[-1] + hold - period)
    n_ticks = int(np.floor((last_tick - start) / period + 1e-9)) + 1 if last_tick >= start - 1e-9 else 0
    if n_ticks < min_steps:
        raise NoOverlapError(f"{frames_label} spans {ft[0]:.2f}-{ft[-1]:.2f} s and {commands_label} "
                             f"{ct[0]:.2f}-{ct[-1]:.2f} s: no overlap in time of {min_steps} policy periods")
    ticks = start + period * np.arange(n_ticks)

    frame_index = _nearest(ft, ticks)
    has_frame = np.abs(ft[frame_index] - ticks) <= tolerance_s

    # a long gap k leaves the robot uncommanded over (ct[k] + hold, ct[k+1]); a tick is stale
    # if its period overlaps one
    long_gap = np.diff(ct) > max_gap_s
    long_before = np.concatenate([[0], np.cumsum(long_gap)])
    first_gap = np.clip(np.searchsorted(ct, ticks, side="right") - 1, 0, len(long_gap))
    last_gap = np.clip(np.searchsorted(ct + hold, ticks + period - 1e-6, side="left") - 1, 0, len(long_gap) - 1)
    fresh = long_before[last_gap + 1] - long_before[first_gap] == 0

    frame_at = np.asarray(frame_ns, np.int64)[frame_index]
    has_odometry = np.ones(n_ticks, bool) if odometry is None else odometry.spans(frame_at, frame_at, max_gap_s)

    usable = has_frame & fresh & has_odometry
    kept, episode_ends = _long_runs(usable, min_steps)
    if kept.size == 0:
        raise NoOverlapError(
            f"{frames_label} and {commands_label}: no {min_steps} consecutive policy ticks with a frame within "
            f"{tolerance_s:g} s and commands without gaps over {max_gap_s:g} s "
            f"({np.mean(~has_frame):.0%} of {n_ticks} ticks lack a frame, {np.mean(~fresh):.0%} have stale commands"
            + (f", {np.mean(~has_odometry):.0%} lack odometry from {odometry.source}" if odometry is not None else "")
            + ")")

    cum = np.concatenate([np.zeros((1, 3)), np.cumsum(cv[:-1] * np.diff(ct)[:, None], axis=0)])
    t0 = ticks[kept]
    velocity = (_held_integral(ct, cv, cum, t0 + period) - _held_integral(ct, cv, cum, t0)) / period
    return Alignment(
        tick_ns=origin + np.round(t0 * NS).astype(np.int64),
        frame_index=frame_index[kept].astype(np.int64),
        frame_ns=frame_at[kept],
        velocity=velocity,
        episode_ends=episode_ends,
        ticks_total=n_ticks,
        ticks_without_frame=int(np.sum(~has_frame)),
        ticks_stale_command=int(np.sum(~fresh)),
        ticks_without_odometry=int(np.sum(~has_odometry)),
    )
