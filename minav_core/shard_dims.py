"""Embedding shards read together must share one dimension: checked up front, naming them."""

from __future__ import annotations

from minav_core.store import EmbeddingShard, StoreError


def require_one_dim(shards: list[EmbeddingShard]) -> int:
    """The common embedding dimension of `shards`; StoreError naming each dimension's shards if not one."""
    by_dim: dict[int, list[str]] = {}
    for shard in shards:
        by_dim.setdefault(int(shard.embeddings.shape[1]), []).append(str(shard.path))
    if len(by_dim) > 1:
        groups = "; ".join(f"{dim}-d: {', '.join(paths)}" for dim, paths in by_dim.items())
        raise StoreError(f"embedding shards of different dimensions ({groups}); re-encode every shard "
                         "with the same encode params")
    return next(iter(by_dim), 0)
