"""A tiny but complete params set for pipeline tests (seconds, not minutes)."""

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def tiny_params(**overrides) -> dict:
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    raw["camera"].update(width=32, height=32)
    raw["collect"].update(shards={"s0": {"seed": 0, "minutes": 0.5}}, episode_steps=20, frame_chunk=16)
    raw["encode"].update(model="random-cnn", feature="grid", input_height=32, input_width=32, batch_size=32)
    raw["distance"].update(dim=4, steps=20, width=16, batch_size=32)
    raw["train"].update(steps=40, batch_size=32, save_every=20, hidden=32, layers=2)
    raw["fqe"].update(steps=10, anchor_steps=20, batch_size=32, hidden=32, start_states=8, eval_goals=4)
    raw["evaluate"].update(goals=2, starts=1, max_steps=4, batch=2)
    for section, values in overrides.items():
        raw[section].update(values)
    return raw
