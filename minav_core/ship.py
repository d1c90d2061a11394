"""Shipping: fqe-select's choice -> the artifact, with its run-time settings attached.

A checkpoint carries what its weights were trained on (mode, encoder, thresholds, robot, camera,
a map-mode policy's map bank, poses and thumbnails). What only matters when the policy runs, the
arrival rule and a map-mode policy's localizer and waypoints settings (`LOCALIZER_KEYS`), comes
from params when the artifact ships, so changing one re-ships without retraining or re-running FQE.

fqe-select writes its choice (`write_choice`: the selected checkpoint's name and step, every
checkpoint's FQE score); `ship` copies that checkpoint byte for byte, bundles its encoder
(artifact.py) and writes the settings into config.json, atomically.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from minav_core.artifact_config import LOCALIZER_KEYS  # config.json "localizer": params.map's run-time keys
from minav_core.checkpoint import CheckpointError
from minav_core.checkpoint_set import CHECKPOINTS, checkpoint_dirs

CHOICE = Path("data/select/choice.json")  # fqe-select's output, ship's and fqe-audit's input


def runtime_settings(params, mode: str) -> dict:
    """The config.json keys params give an artifact of `mode` at shipping: "arrival" (a policy
    without a map can only use the similarity proxy), "unblock" and, for a map-mode policy, "localizer"."""
    arrival, unblock = params.arrival.model_dump(), params.unblock.model_dump()
    if mode != "map":
        return {"arrival": arrival | {"rule": "similarity"}, "unblock": unblock}
    return {"arrival": arrival, "unblock": unblock, "localizer": {k: getattr(params.map, k) for k in LOCALIZER_KEYS}}


def write_choice(steps: list[int], dirs: list[Path], scores: list[float], best: int, path: Path = CHOICE) -> Path:
    """Record the selected checkpoint (by name, in `dirs`' run) and every checkpoint's FQE score, atomically."""
    choice = {"selected": dirs[best].name, "step": int(steps[best]),
              "checkpoints": [{"name": d.name, "step": int(s), "fqe_score": float(f)} for s, d, f in zip(steps, dirs, scores)]}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(choice, indent=2) + "\n")
    tmp.replace(path)
    return path


def read_choice(path: Path = CHOICE, root: Path = CHECKPOINTS) -> tuple[Path, dict]:
    """(the selected checkpoint's directory, the choice) for the finished run in `root`; one line
    naming the file when it is missing, malformed or names a checkpoint that run does not hold."""
    try:
        choice = json.loads(Path(path).read_text())
        name = choice["selected"]
        names = sorted(str(c["name"]) for c in choice["checkpoints"])
    except FileNotFoundError:
        raise CheckpointError(f"{path}: not found (run fqe-select first)") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: expected {{'selected': name, 'step': n, 'checkpoints': [{{name, step, "
                              f"fqe_score}}]}} ({type(exc).__name__}: {exc}); re-run fqe-select") from None
    dirs = {d.name: d for _, d in checkpoint_dirs(root)}
    if name not in dirs or names != sorted(dirs):
        raise CheckpointError(f"{path}: chose {name!r} among {len(names)} checkpoints, but {root} holds "
                              f"{', '.join(sorted(dirs))}: re-run fqe-select")
    return dirs[name], choice


def _check_thumbnails(src: Path, size: int) -> None:
    """Refuse a map whose thumbnails are not `size` pixels a side (3 * size^2 values per frame)."""
    from safetensors import safe_open

    from minav_core.checkpoint import WEIGHTS

    with safe_open(str(src / WEIGHTS), "pt") as f:
        if "map.thumbs" not in f.keys():
            return
        width = f.get_slice("map.thumbs").get_shape()[1]
    if width != 3 * size * size:
        raise CheckpointError(f"{src}: its map's thumbnails have {width} values, map.thumbnail_size {size} gives "
                              f"{3 * size * size}: re-run map onward")


def ship(src: Path, settings: dict, dst: Path) -> Path:
    """Copy checkpoint `src` to `dst` with `settings` (runtime_settings) in config.json and its
    encoder's files in `encoder/` (a directory or hub encoder; artifact.py), atomically (the
    previous artifact survives a kill)."""
    from minav_core.artifact import bundle_encoder
    from minav_core.atomic import atomic_dir
    from minav_core.checkpoint import read_config, write_config

    src = Path(src)
    if "thumbnail_size" in settings.get("localizer", {}):
        _check_thumbnails(src, int(settings["localizer"]["thumbnail_size"]))
    with atomic_dir(dst) as tmp:
        shutil.copytree(src, tmp, dirs_exist_ok=True)
        bundle_encoder(src, tmp)  # rewrites config.json from src's: the settings go in after
        write_config(tmp, read_config(tmp) | settings)
    return dst
