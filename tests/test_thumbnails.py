"""Thumbnails: the colour layout of a frame at a few pixels, blind to its overall tint."""

import numpy as np
import pytest
import torch

from minav_core.thumbnails import thumbnails


def test_a_thumbnail_keeps_the_layout_and_drops_the_tint():
    rng = np.random.default_rng(0)
    frames = rng.integers(40, 200, (3, 32, 48, 3), dtype=np.uint8)
    t = thumbnails(frames, 4)
    assert t.shape == (3, 48) and torch.allclose(t.norm(dim=1), torch.ones(3))
    tinted = thumbnails(frames + np.array([30, 10, 0], np.uint8), 4)  # a warmer light: the same thumbnail
    assert torch.allclose(tinted, t, atol=1e-5)
    mirrored = thumbnails(frames[:, :, ::-1], 4)  # the same colours elsewhere: another thumbnail
    assert float((mirrored * t).sum(1).max()) < 0.9
    assert torch.equal(thumbnails(frames, 4, batch=2), t)  # batched alike


def test_frames_that_are_not_uint8_images_are_named():
    with pytest.raises(ValueError, match=r"thumbnails: frames must be uint8 \[B, H, W, 3\], got float32 \[2, 8, 8\]"):
        thumbnails(np.zeros((2, 8, 8), np.float32), 4)
