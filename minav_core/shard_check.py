"""A shard's completion mark, and the check that a stored shard is whole before it is read.

The writer seals a store last (`seal`): the group attribute `MARK` lists every array with its
shape and dtype. `problem` (run on every open) compares the arrays' metadata with the mark and
lists each array's chunk files against its chunk grid, so a deleted chunk or array is named
instead of read back as zeros. It reads no chunk data.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import zarr

MARK = "minav_complete"  # group attribute written last by every shard writer


def seal(group: zarr.Group) -> None:
    """Mark `group` complete: its arrays, shapes and dtypes, as the writer left them."""
    arrays = {name: {"shape": list(arr.shape), "dtype": str(arr.dtype)} for name, arr in sorted(group.arrays())}
    group.attrs[MARK] = {"arrays": arrays}


def user_attrs(group: zarr.Group) -> dict:
    """The group's attributes without the completion mark."""
    return {k: v for k, v in group.attrs.items() if k != MARK}


def _chunk_files(directory: Path) -> set[str]:
    """Relative paths of the files under an array's directory (its chunk keys), metadata excluded."""
    found = set()
    for root, _, files in os.walk(directory):
        rel = Path(root).relative_to(directory).as_posix()
        found.update(f if rel == "." else f"{rel}/{f}" for f in files if f != "zarr.json")
    return found


def problem(group: zarr.Group, path: Path) -> str | None:
    """What makes the store at `path` incomplete (one line, without the path), or None."""
    mark = group.attrs.get(MARK)
    if not isinstance(mark, dict) or not isinstance(mark.get("arrays"), dict):
        return (f"no completion mark '{MARK}' (written by an interrupted or older writer): "
                "re-create it with its stage (dvc repro -f <stage>)")
    for name, spec in mark["arrays"].items():
        if name not in group:
            return f"missing array '{name}'"
        arr = group[name]
        if list(arr.shape) != spec["shape"] or str(arr.dtype) != spec["dtype"]:
            return (f"array '{name}' is {arr.dtype} {list(arr.shape)}, its writer recorded "
                    f"{spec['dtype']} {spec['shape']}")
        encoding = arr.metadata.chunk_key_encoding
        expected = [encoding.encode_chunk_key(idx) for idx in np.ndindex(*arr.cdata_shape)]
        present = _chunk_files(path / name)
        missing = [key for key in expected if key not in present]
        if missing:
            return f"array '{name}' is missing chunk {missing[0]} ({len(missing)} of {len(expected)} chunks missing)"
    return None
