"""Zarr shard layout round-trips; broken shards fail with one line naming the file."""

import shutil

import numpy as np
import pytest

from minav_core import store


def _traj(n=10):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, size=(n, 4, 5, 3), dtype=np.uint8)
    actions = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
    pose = rng.normal(size=(n, 3)).astype(np.float32)
    return frames, actions, np.array([4, n]), pose


def test_trajectory_round_trip(tmp_path):
    frames, actions, ends, pose = _traj()
    path = store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, ends, pose, {"noise": "pink_uniform"}, chunk_rows=3)
    shard = store.open_trajectory_shard(path)
    np.testing.assert_array_equal(shard.frames[...], frames)
    np.testing.assert_array_equal(shard.actions, actions)
    np.testing.assert_array_equal(shard.episode_ends, ends)
    np.testing.assert_array_equal(shard.pose, pose)
    assert shard.attrs["noise"] == "pink_uniform" and len(shard) == 10
    assert not (tmp_path / "s.zarr.tmp").exists()


def test_embedding_round_trip(tmp_path):
    emb = np.eye(3, dtype=np.float32)
    path = store.write_embedding_shard(tmp_path / "e.zarr", emb, np.ones(3), {"encoder": "x"})
    shard = store.open_embedding_shard(path)
    assert shard.embeddings.dtype == np.float16 and shard.ssd.dtype == np.float32
    np.testing.assert_array_equal(shard.embeddings, emb.astype(np.float16))


def test_failed_write_keeps_the_previous_shard(tmp_path):
    frames, actions, ends, pose = _traj()
    path = store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, ends, pose, {})
    with pytest.raises(RuntimeError):
        with store.atomic_dir(path) as tmp:
            (tmp / "partial").write_text("half")
            raise RuntimeError("killed")
    assert len(store.open_trajectory_shard(path)) == 10
    assert not (tmp_path / "s.zarr.tmp").exists()


def test_bad_layout_is_rejected_before_writing(tmp_path):
    frames, actions, ends, pose = _traj()
    with pytest.raises(store.StoreError, match="episode_ends"):
        store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, np.array([3, 4]), pose, {})
    assert not (tmp_path / "s.zarr").exists()


def test_missing_and_corrupt_shards_name_the_file(tmp_path):
    with pytest.raises(store.StoreError, match="not found"):
        store.open_trajectory_shard(tmp_path / "none.zarr")
    frames, actions, ends, pose = _traj()
    path = store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, ends, pose, {}, chunk_rows=3)
    shutil.rmtree(path / "actions")
    with pytest.raises(store.StoreError) as info:
        store.open_trajectory_shard(path)
    assert str(path) in str(info.value) and "actions" in str(info.value)
    # a truncated chunk of the frames array: reading it names the array
    shard_path = tmp_path / "t.zarr"
    store.write_trajectory_shard(shard_path, frames, actions, ends, pose, {}, chunk_rows=3)
    chunk = next(p for p in (shard_path / "frames").rglob("*") if p.is_file() and p.name != "zarr.json")
    chunk.write_bytes(chunk.read_bytes()[:5])
    shard = store.open_trajectory_shard(shard_path)
    with pytest.raises(store.StoreError, match="frames"):
        store.read_frames(shard, 0, 10)


def test_streamed_shard_matches_and_appears_only_when_finished(tmp_path):
    frames, actions, ends, pose = _traj(10)
    path = tmp_path / "s.zarr"
    with store.stream_trajectory_shard(path, 10, 4, 5, chunk_rows=3) as out:
        out.frames.append(frames[:4])
        assert (tmp_path / "s.zarr.tmp").exists() and not path.exists()
        out.frames.append(frames[4:])
        out.finish(actions, ends, pose, {"k": 1})
    shard = store.open_trajectory_shard(path)
    np.testing.assert_array_equal(shard.frames[...], frames)
    with pytest.raises(store.StoreError, match="6 frames streamed, 10 announced"):
        with store.stream_trajectory_shard(tmp_path / "short.zarr", 10, 4, 5, chunk_rows=3) as out:
            out.frames.append(frames[:6])
            out.finish(actions[:6], np.array([6]), pose[:6], {})
    assert not (tmp_path / "short.zarr").exists() and not (tmp_path / "short.zarr.tmp").exists()


def _chunk(path, name):
    """One chunk file of array `name` in the store at `path` (its last, so not the first)."""
    return sorted(p for p in (path / name).rglob("*") if p.is_file() and p.name != "zarr.json")[-1]


@pytest.mark.parametrize("name", ["frames", "actions", "episode_ends", "pose"])
def test_a_deleted_trajectory_chunk_names_the_store_and_chunk(tmp_path, name):
    frames, actions, ends, pose = _traj()
    path = store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, ends, pose, {}, chunk_rows=3)
    chunk = _chunk(path, name)
    chunk.unlink()
    with pytest.raises(store.StoreError) as info:
        store.open_trajectory_shard(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and f"array '{name}' is missing chunk" in message
    assert chunk.relative_to(path / name).as_posix() in message


@pytest.mark.parametrize("name", ["embeddings", "ssd"])
def test_a_deleted_embedding_chunk_names_the_store_and_chunk(tmp_path, name):
    path = store.write_embedding_shard(tmp_path / "e.zarr", np.eye(10, 4), np.ones(10), {}, chunk_rows=3)
    _chunk(path, name).unlink()
    with pytest.raises(store.StoreError, match=f"e.zarr: array '{name}' is missing chunk"):
        store.open_embedding_shard(path)


def test_zero_chunks_are_stored_and_a_missing_optional_array_is_named(tmp_path):
    """All-zero chunks are written (else a lost one could not be told from one never written), and
    the optional pose array, once written, is required by the writer's mark."""
    n = 9
    path = store.write_trajectory_shard(tmp_path / "s.zarr", np.zeros((n, 4, 5, 3), np.uint8), np.zeros((n, 3)),
                                        np.array([n]), np.zeros((n, 3)), {"k": 1}, chunk_rows=3)
    shard = store.open_trajectory_shard(path)
    assert shard.attrs == {"k": 1} and not shard.frames[...].any()
    shutil.rmtree(path / "pose")
    with pytest.raises(store.StoreError, match="missing array 'pose'"):
        store.open_trajectory_shard(path)


def test_a_store_without_the_writers_mark_is_refused(tmp_path):
    import zarr

    frames, actions, ends, pose = _traj()
    path = store.write_trajectory_shard(tmp_path / "s.zarr", frames, actions, ends, pose, {}, chunk_rows=3)
    group = zarr.open_group(str(path), mode="r+", zarr_format=3)
    del group.attrs["minav_complete"]
    with pytest.raises(store.StoreError, match="s.zarr: no completion mark"):
        store.open_trajectory_shard(path)
