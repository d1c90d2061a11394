"""Frames from recorded or live camera data: decode to RGB, then fit to the camera size.

The same `fit_frame` runs on imported logs and on live frames at deployment, so a policy
sees images prepared the same way it was trained on. Pure numpy + Pillow (no ROS).
"""

from __future__ import annotations

import io
from typing import Literal

import numpy as np
from PIL import Image

from minav_core.importers.errors import UnreadableImageError

FitMode = Literal["center_crop", "stretch"]

# sensor_msgs/Image encodings with 8-bit channels: (channels, channel order giving R, G, B)
RAW_ENCODINGS: dict[str, tuple[int, tuple[int, int, int]]] = {
    "rgb8": (3, (0, 1, 2)),
    "bgr8": (3, (2, 1, 0)),
    "rgba8": (4, (0, 1, 2)),
    "bgra8": (4, (2, 1, 0)),
    "mono8": (1, (0, 0, 0)),
    "8UC1": (1, (0, 0, 0)),
}


def raw_image_to_rgb(height: int, width: int, encoding: str, step: int, data) -> np.ndarray:
    """sensor_msgs/Image fields -> uint8 [height, width, 3] RGB (rows may be padded to `step`)."""
    if encoding not in RAW_ENCODINGS:
        raise UnreadableImageError(f"unsupported image encoding '{encoding}' (expected one of {', '.join(RAW_ENCODINGS)})")
    channels, order = RAW_ENCODINGS[encoding]
    buf = np.frombuffer(data, dtype=np.uint8)
    if height <= 0 or width <= 0 or step < width * channels or buf.size < step * height:
        raise UnreadableImageError(f"{encoding} image of {width}x{height} (step {step}) holds {buf.size} bytes")
    rows = buf[: step * height].reshape(height, step)[:, : width * channels]
    return np.ascontiguousarray(rows.reshape(height, width, channels)[..., list(order)])


def encoded_image_to_rgb(data) -> np.ndarray:
    """PNG/JPEG bytes (sensor_msgs/CompressedImage data, or a file's content) -> uint8 [H, W, 3] RGB."""
    try:
        with Image.open(io.BytesIO(bytes(data))) as img:
            return np.array(img.convert("RGB"))  # a writable copy (asarray's view of Pillow's buffer is read-only)
    except Exception as exc:  # Pillow raises several types for corrupt data
        raise UnreadableImageError(f"not a decodable PNG/JPEG image ({type(exc).__name__}: {exc})") from None


def image_message_to_rgb(msg) -> np.ndarray:
    """A sensor_msgs/Image or sensor_msgs/CompressedImage (rosbags or rclpy object) -> RGB."""
    if hasattr(msg, "encoding"):
        return raw_image_to_rgb(int(msg.height), int(msg.width), str(msg.encoding), int(msg.step), msg.data)
    if hasattr(msg, "format"):
        return encoded_image_to_rgb(msg.data)
    raise UnreadableImageError(f"{type(msg).__name__} is neither sensor_msgs/Image nor sensor_msgs/CompressedImage")


def fit_box(h: int, w: int, width: int, height: int, fit: FitMode = "center_crop") -> tuple[int, int, int, int]:
    """The part (left, top, crop width, crop height) of an h x w frame that `fit_frame` resizes to
    width x height: center_crop keeps the largest centred box of the target aspect ratio, stretch all."""
    if fit != "center_crop":
        return 0, 0, w, h
    crop_w, crop_h = min(w, round(h * width / height)), min(h, round(w * height / width))
    return (w - crop_w) // 2, (h - crop_h) // 2, crop_w, crop_h


def fit_upscales(h: int, w: int, width: int, height: int, fit: FitMode = "center_crop") -> str | None:
    """Why `fit_frame` would enlarge an h x w frame to width x height (its kept part is smaller:
    the frame, or an aspect ratio whose centre crop is), else None."""
    _, _, crop_w, crop_h = fit_box(h, w, width, height, fit)
    if crop_w >= width and crop_h >= height:
        return None
    kept = f", centre-cropped to {crop_w}x{crop_h}," if (crop_w, crop_h) != (w, h) else ""
    return f"{w}x{h} frames{kept} smaller than the {width}x{height} input"


def fit_frame(rgb: np.ndarray, width: int, height: int, fit: FitMode = "center_crop") -> np.ndarray:
    """Resize an RGB frame to width x height; center_crop first crops to the target aspect ratio."""
    h, w = rgb.shape[:2]
    if (h, w) == (height, width):
        return np.ascontiguousarray(rgb, dtype=np.uint8)
    img = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8))
    left, top, crop_w, crop_h = fit_box(h, w, width, height, fit)
    if (crop_w, crop_h) != (w, h):
        img = img.crop((left, top, left + crop_w, top + crop_h))
    return np.array(img.resize((width, height), Image.Resampling.BILINEAR))  # writable, as torch wants
