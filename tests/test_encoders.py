"""Encoders: the real transformers loading path, token layouts, SSD, unit norm, errors, the encode stage."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

from minav_core import store
from minav_core.config import EncodeConfig
from minav_core.encoders import EncoderError, load_encoder
from minav_core.encoders.features import spatial_std
from minav_core.encoders.hf import TransformersBackbone, token_layout
from minav_core.encoders.runtime import cpu_supports_bf16, resolve_precision

TINY_VIT = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2)


def _frames(n: int, h: int = 40, w: int = 56, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, h, w, 3), dtype=np.uint8)


def _wall_and_scene(h: int = 64, w: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A flat-coloured wall filling the view, and a textured scene (checkerboard, ramps, noise)."""
    wall = np.full((2, h, w, 3), (150, 120, 90), np.uint8)
    yy, xx = np.mgrid[:h, :w]
    tex = np.stack([(xx // 8 + yy // 8) % 2 * 200 + 25, (xx * 4) % 256, (yy * 4) % 256], -1).astype(np.uint8)
    noise = np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)
    return wall, np.stack([tex, noise])


@pytest.fixture(scope="module")
def tiny_dinov3_dir(tmp_path_factory):
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    path = tmp_path_factory.mktemp("tiny-dinov3")
    torch.manual_seed(0)
    DINOv3ViTModel(DINOv3ViTConfig(**TINY_VIT, patch_size=8, num_register_tokens=4)).save_pretrained(path)
    return path


@pytest.mark.parametrize("feature, dim", [("cls", 32), ("mean", 32), ("grid", 32 * 4)])
def test_tiny_dinov3_loads_from_disk_and_encodes(tiny_dinov3_dir, feature, dim):
    enc = load_encoder(EncodeConfig(model=str(tiny_dinov3_dir), feature=feature, grid=2, input_height=32,
                                    input_width=48, precision="fp32", device="cpu", batch_size=3))
    emb, ssd = enc.encode(_frames(7))
    assert emb.shape == (7, dim) and emb.dtype == np.float32
    assert ssd.shape == (7,) and ssd.dtype == np.float32 and np.all(ssd > 0)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    assert enc.info["dim"] == dim and enc.info["model_type"] == "dinov3_vit"
    assert enc.info["patch_size"] == [8, 8] and enc.info["patch_grid"] == [4, 6]
    # batching (3 per forward) must not change the result
    np.testing.assert_allclose(enc.encode(_frames(7)[4:5])[0], emb[4:5], atol=1e-5)


def _layout_models():
    from transformers import (DINOv3ViTConfig, DINOv3ViTModel, Dinov2Config, Dinov2Model,
                              Dinov2WithRegistersConfig, Dinov2WithRegistersModel)

    return [
        (DINOv3ViTModel(DINOv3ViTConfig(**TINY_VIT, patch_size=8, num_register_tokens=4)), (8, 8), 5),
        (Dinov2Model(Dinov2Config(**TINY_VIT, patch_size=14, image_size=28)), (14, 14), 1),
        (Dinov2WithRegistersModel(Dinov2WithRegistersConfig(**TINY_VIT, patch_size=14, image_size=28,
                                                             num_register_tokens=3)), (14, 14), 4),
    ]


@pytest.mark.parametrize("index", range(3), ids=["dinov3-registers", "dinov2", "dinov2-registers"])
def test_token_layout_gives_the_patch_grid(index):
    torch.manual_seed(0)
    model, patch, prefix = _layout_models()[index]
    assert token_layout(model.config) == (patch, prefix)
    backbone = TransformersBackbone(model.eval())
    x = torch.randn(2, 3, patch[0] * 2, patch[1] * 3)
    with torch.no_grad():
        out = backbone(x)
        tokens = model(pixel_values=x).last_hidden_state
    assert out.patches.shape == (2, 32, 2, 3)
    torch.testing.assert_close(out.cls, tokens[:, 0])
    # row-major: grid cell (r, c) is token prefix + r * w + c
    torch.testing.assert_close(out.patches[:, :, 1, 2], tokens[:, prefix + 1 * 3 + 2])
    torch.testing.assert_close(out.patches[:, :, 0, 1], tokens[:, prefix + 1])


@pytest.mark.parametrize("model", ["random-cnn", "thumbnail", "tiny-dinov3"])
def test_ssd_low_for_a_wall_high_for_a_textured_scene(model, tiny_dinov3_dir):
    name = str(tiny_dinov3_dir) if model == "tiny-dinov3" else model
    feature = "cls" if model == "tiny-dinov3" else "grid"
    enc = load_encoder(EncodeConfig(model=name, feature=feature, grid=4, input_height=64, input_width=64,
                                    precision="fp32", device="cpu"))
    wall, scene = _wall_and_scene()
    wall_ssd, scene_ssd = enc.encode(wall)[1], enc.encode(scene)[1]
    assert wall_ssd.max() < 1e-3 < 0.01 < scene_ssd.min()


def test_spatial_std_uses_only_the_centre_crop():
    patches = torch.ones(1, 4, 8, 8)
    patches[..., 0, :] = torch.tensor([1.0, -1, 0, 0]).view(4, 1)  # a different border row
    assert spatial_std(patches, 0.5).item() == pytest.approx(0.0, abs=1e-7)
    assert spatial_std(patches, 1.0).item() > 0.05


@pytest.mark.parametrize("model, feature", [("random-cnn", "grid"), ("random-cnn", "mean"), ("thumbnail", "grid")])
@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_builtin_embeddings_are_unit_norm_and_seeded(model, feature, precision):
    cfg = EncodeConfig(model=model, feature=feature, grid=4, input_height=32, input_width=48, precision=precision,
                       device="cpu", seed=3)
    frames = _frames(5)
    emb, _ = load_encoder(cfg).encode(frames)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(load_encoder(cfg).encode(frames)[0], emb)
    if model == "random-cnn":
        other = load_encoder(cfg.model_copy(update={"seed": 4})).encode(frames)[0]
        assert np.abs(other - emb).max() > 1e-3


def test_missing_model_path_says_how_to_get_it(tmp_path):
    with pytest.raises(EncoderError) as err:
        load_encoder(EncodeConfig(model=str(tmp_path / "no-such-model"), device="cpu"))
    message = str(err.value)
    assert "\n" not in message and "encode.model" in message and "random-cnn" in message
    assert "DINOv3" in message


def test_unreadable_model_dir_and_offline_hub_id_give_the_promised_error(tmp_path, monkeypatch):
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("{not json")
    with pytest.raises(EncoderError, match="encode.model: cannot load"):
        load_encoder(EncodeConfig(model=str(tmp_path / "broken"), device="cpu"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    with pytest.raises(EncoderError, match="random-cnn"):
        load_encoder(EncodeConfig(model="facebook/dinov3-vits16-pretrain-lvd1689m", device="cpu"))


def test_a_hub_id_with_the_hub_unreachable_fails_at_once_in_one_line(tmp_path):
    """Not cached and no answer from the hub: one line at once, not the hub client's retry warnings."""
    import os
    import subprocess
    import sys
    import time

    code = ("from minav_core.config import EncodeConfig\nfrom minav_core.encoders import load_encoder\n"
            "load_encoder(EncodeConfig(model='facebook/dinov2-small', device='cpu'))\n")
    env = {k: v for k, v in os.environ.items() if k != "HF_HUB_OFFLINE"}
    env |= {"HF_HOME": str(tmp_path / "hf-home"), "HF_ENDPOINT": "http://127.0.0.1:9"}  # port 9: nobody answers
    start = time.time()
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "Retrying" not in out.stderr, out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert "not in the local Hugging Face cache, and http://127.0.0.1:9 is unreachable" in last, out.stderr
    assert time.time() - start < 60  # the import of transformers, not 27 s of retries on top


def test_bad_input_size_and_feature_are_clear_errors(tiny_dinov3_dir):
    with pytest.raises(EncoderError, match="encode.input_height: 36 is not a multiple of the patch size 8"):
        load_encoder(EncodeConfig(model=str(tiny_dinov3_dir), input_height=36, input_width=32, device="cpu"))
    with pytest.raises(EncoderError, match="encode.feature"):
        load_encoder(EncodeConfig(model="random-cnn", feature="cls", device="cpu"))
    enc = load_encoder(EncodeConfig(model="thumbnail", feature="grid", grid=4, input_height=32, input_width=32, device="cpu"))
    with pytest.raises(ValueError, match=r"uint8 frames \[B,H,W,3\]"):
        enc.encode(np.zeros((2, 32, 32, 3), np.float32))


def test_auto_precision_follows_the_cpu():
    assert resolve_precision("auto", torch.device("cpu")) == ("bf16" if cpu_supports_bf16() else "fp32")
    assert resolve_precision("fp32", torch.device("cpu")) == "fp32"


# ---------------------------------------------------------------- the encode stage
def _write_params(root, shards, **encode):
    params = {"collect": {"shards": [{"name": s, "seed": i, "minutes": 1} for i, s in enumerate(shards)]},
              "encode": {"model": "random-cnn", "feature": "grid", "grid": 4, "input_height": 32, "input_width": 32,
                         "batch_size": 24, "device": "cpu", **encode}}  # batches straddle the 16-frame chunks
    (root / "params.yaml").write_text(yaml.safe_dump(params))


def _write_traj(root, name, frames):
    n = frames.shape[0]
    store.write_trajectory_shard(root / "data/traj" / f"{name}.zarr", frames, np.zeros((n, 3), np.float32),
                                 np.array([n // 2, n]), np.zeros((n, 3), np.float32), {"world": "test"}, chunk_rows=16)


def test_encode_stage_writes_the_shard_and_adding_a_shard_encodes_only_it(tmp_path, monkeypatch, capsys):
    from stages import encode

    monkeypatch.chdir(tmp_path)
    frames = _frames(40, 32, 32)
    _write_traj(tmp_path, "a", frames)
    _write_params(tmp_path, ["a"])
    encode.main("a", tmp_path / "params.yaml")
    assert "images/s" in capsys.readouterr().out
    a = store.open_embedding_shard("data/emb/a.zarr")
    assert a.embeddings.shape == (40, 2048) and a.attrs["id"] == "random-cnn" and a.attrs["n_frames"] == 40
    assert a.attrs["shard"] == "a" and a.attrs["encoder"]["input_height"] == 32
    np.testing.assert_allclose(np.linalg.norm(a.embeddings.astype(np.float32), axis=1), 1.0, atol=2e-3)
    direct, ssd = load_encoder(EncodeConfig(model="random-cnn", feature="grid", grid=4, input_height=32, input_width=32,
                                            device="cpu")).encode(frames)
    np.testing.assert_allclose(a.embeddings, direct.astype(np.float16))
    np.testing.assert_allclose(a.ssd, ssd)

    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "data/emb/a.zarr").rglob("*") if p.is_file()}
    _write_traj(tmp_path, "b", frames[::-1].copy())
    _write_params(tmp_path, ["a", "b"])
    encode.main("b", tmp_path / "params.yaml")
    after = {p: p.stat().st_mtime_ns for p in (tmp_path / "data/emb/a.zarr").rglob("*") if p.is_file()}
    assert after == before
    b = store.open_embedding_shard("data/emb/b.zarr")
    np.testing.assert_array_equal(b.embeddings, a.embeddings[::-1])  # independent of the other shards


def test_encode_stage_rejects_an_unknown_shard(tmp_path, monkeypatch, capsys):
    from stages import encode

    monkeypatch.chdir(tmp_path)
    _write_params(tmp_path, ["a"])
    with pytest.raises(SystemExit):
        encode.main("zz", tmp_path / "params.yaml")
    assert "shard 'zz' is not listed in collect.shards" in capsys.readouterr().err


def test_encode_stage_refuses_a_shard_with_a_deleted_frames_chunk(tmp_path, monkeypatch, capsys):
    """A lost chunk of frames is named in one line and nothing is encoded (it read as black frames)."""
    from stages import encode

    monkeypatch.chdir(tmp_path)
    _write_traj(tmp_path, "a", _frames(40, 32, 32))
    _write_params(tmp_path, ["a"])
    (tmp_path / "data/traj/a.zarr/frames/c/1/0/0/0").unlink()
    with pytest.raises(SystemExit) as info:
        encode.main("a", tmp_path / "params.yaml")
    assert info.value.code == 1
    assert capsys.readouterr().err == ("error: data/traj/a.zarr: array 'frames' is missing chunk c/1/0/0/0 "
                                       "(1 of 3 chunks missing)\n")
    assert not (tmp_path / "data/emb/a.zarr").exists()
