"""A training run's checkpoints as a set, complete only once the run has finished, and where
the pipeline keeps them.

train writes its step_XXXXXX/ directories as it goes and, last, `MARKER` listing
them. Readers that choose among a run's checkpoints (fqe-select; evaluate given a checkpoints
directory) take them through `checkpoint_dirs`, which calls `require_complete`: a killed run's
checkpoints are refused in one line, not scored as if they were the whole run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

CHECKPOINTS = Path("data/train/checkpoints")  # train's run of the policy, which fqe-select chooses from
BC_CHECKPOINTS = Path("data/train_bc/checkpoints")  # train --bc: the behaviour-cloning baseline's run
SELECTED = Path("data/select/policy")  # the ship stage's artifact (fqe-select's choice), the policy evaluate runs
MARKER = "complete.json"  # written last by train: {"checkpoints": [directory names]}
STEP_DIR = re.compile(r"^step_(\d+)$")


class CheckpointSetError(ValueError):
    """A checkpoints directory that is missing, holds no step_* checkpoints, or whose training run
    did not finish or changed since."""


def mark_incomplete(root: Path) -> None:
    """Remove the marker first: a run killed while it clears or rewrites the set leaves it unfinished."""
    (root / MARKER).unlink(missing_ok=True)


def mark_complete(root: Path, checkpoints: list[Path]) -> Path:
    """Record `checkpoints` (directories in `root`) as the finished run's set, atomically."""
    marker = root / MARKER
    tmp = marker.with_name(marker.name + ".tmp")
    tmp.write_text(json.dumps({"checkpoints": sorted(Path(c).name for c in checkpoints)}, indent=2) + "\n")
    tmp.replace(marker)
    return marker


def require_complete(root: Path, names: list[str]) -> None:
    """Raise CheckpointSetError unless `root` holds the marker and it lists exactly `names`."""
    marker = root / MARKER
    try:
        recorded = json.loads(marker.read_text())["checkpoints"]
    except FileNotFoundError:
        raise CheckpointSetError(f"{root}: unfinished checkpoint set (no {MARKER}: the train run that wrote it "
                                 "did not finish); rerun train") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointSetError(f"{marker}: unreadable ({type(exc).__name__}: {exc}); rerun train") from None
    if sorted(recorded) != sorted(names):
        missing, extra = sorted(set(recorded) - set(names)), sorted(set(names) - set(recorded))
        raise CheckpointSetError(f"{root}: the checkpoints differ from those its train run recorded in {MARKER} "
                                 f"(missing: {', '.join(missing) or 'none'}; not recorded: {', '.join(extra) or 'none'})")


def checkpoint_dirs(root: Path = CHECKPOINTS) -> list[tuple[int, Path]]:
    """(step, directory) of every step_* checkpoint of a finished train run, in step order."""
    if not root.is_dir():
        raise CheckpointSetError(f"{root}: checkpoint directory not found (run train first)")
    found = []
    for d in root.iterdir():
        if d.name.startswith("step_"):
            m = STEP_DIR.match(d.name)
            if m is None or not d.is_dir():
                raise CheckpointSetError(f"{d}: expected a directory named step_<number>")
            found.append((int(m.group(1)), d))
    if not found:
        raise CheckpointSetError(f"{root}: no step_* checkpoints (run train first)")
    require_complete(root, [d.name for _, d in found])  # a killed train's checkpoints are not its run's
    return sorted(found)


def resolve_policy(path: Path) -> Path:
    """An artifact directory as is; a checkpoints directory -> its last step_* checkpoint."""
    from minav_core.checkpoint import CONFIG

    if (path / CONFIG).exists() or not path.is_dir():
        return path  # read_config names what is wrong with it
    return checkpoint_dirs(path)[-1][1]
