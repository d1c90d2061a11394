"""Real-robot logs -> trajectory shards: ROS bags (`rosbag`) and plain folders (`folder`).

`import_source` picks the importer from what the path is; `write_imported_shard` writes
the result atomically through `minav_core.store`. Every failure is an `IngestError`
(a ValueError) with one line naming the file, topic or key.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

from minav_core.config import Params
from minav_core.importers.errors import (BadCommandsError, EmptySourceError, IngestError, MissingTopicError,
                                         NoOverlapError, UnreadableImageError)

if TYPE_CHECKING:
    from minav_core.importers.shard import ImportedLog

# Imported on first use: the drivers read `importers.images` on a robot-side install, which has
# neither pandas (folder) nor the pipeline's storage (shard) nor rosbags.
_LAZY = {"import_folder": "folder", "is_folder_log": "folder", "import_rosbag": "rosbag", "is_bag": "rosbag",
         "ImportedLog": "shard", "write_imported_shard": "shard"}

__all__ = ["BadCommandsError", "EmptySourceError", "ImportedLog", "IngestError", "MissingTopicError",
           "NoOverlapError", "UnreadableImageError", "import_folder", "import_rosbag", "import_source",
           "write_imported_shard"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)


def import_source(source: str | Path, params: Params) -> "ImportedLog":
    """A ROS 2 bag directory (metadata.yaml), a ROS 1 .bag file, or a folder with the commands CSV."""
    from minav_core.importers.folder import import_folder, is_folder_log
    from minav_core.importers.rosbag import check_not_unindexed, import_rosbag, is_bag

    path = Path(source)
    if not path.exists():
        raise IngestError(f"{path}: not found (expected a ROS bag or a folder of frames + {params.ingest.commands_csv})")
    if is_bag(path):
        return import_rosbag(path, params)
    if is_folder_log(path, params):
        return import_folder(path, params)
    check_not_unindexed(path)
    raise IngestError(f"{path}: neither a ROS bag (a directory with metadata.yaml, or a .bag file) "
                      f"nor a folder with {params.ingest.commands_csv} (ingest.commands_csv)")
