"""A training run's checkpoints as a set, complete only once the run has finished.

train writes its step_XXXXXX/ directories as it goes and, last, `MARKER` listing them. Readers
that choose among a run's checkpoints (fqe-select; evaluate given a checkpoints directory)
call `require_complete`: a killed run's checkpoints are refused in one line, not scored as if
they were the whole run.
"""

from __future__ import annotations

import json
from pathlib import Path

MARKER = "complete.json"  # written last by train: {"checkpoints": [directory names]}


class CheckpointSetError(ValueError):
    """A checkpoints directory whose training run did not finish, or that changed since."""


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
