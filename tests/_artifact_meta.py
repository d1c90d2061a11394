"""A complete config.json meta for the tests' tiny policies (artifact_config.PolicyConfig)."""

from __future__ import annotations

from functools import cache

from minav_core.artifact_config import params_meta
from minav_core.config import EncodeConfig, Params
from tests.pipeline_params import tiny_params



@cache
def thumbnail_info() -> dict:
    """The record of the built-in thumbnail encoder at 32 x 32 (grid 4: 48-d features)."""
    from minav_core.encoders import load_encoder

    return load_encoder(EncodeConfig(model="thumbnail", feature="grid", grid=4, input_height=32, input_width=32,
                                     device="cpu")).info


def checkpoint_meta(mode: str = "image", encoder: dict | None = None, *, success: float = 0.9, **extra) -> dict:
    """What train's policy_meta gives save_policy, for tiny_params' robot, camera and world: the
    encoder (default: the thumbnail encoder's; none in state mode) and a pose normalization; no
    run-time settings (ship's: arrival, localizer); `extra` replaces or adds keys."""
    reward = {"image": "similarity", "map": "map", "state": "ground_truth"}[mode]
    params = Params.model_validate(tiny_params(train={"mode": mode, "reward": reward}))
    meta = {**params_meta(params, success, success), "step": 0, "mode": mode,
            "encoder": None if mode == "state" else (encoder or thumbnail_info()),
            "state_norm": None if mode == "image" else {"center": [0.0, 0.0], "scale": 1.0}}
    return meta | extra
