"""params.yaml validation: errors are one line naming the key."""

from pathlib import Path

import pytest
import yaml

from minav_core.config import ParamsError, load_params

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path: Path, mutate) -> Path:
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    mutate(raw)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_shipped_params_validate():
    params = load_params(ROOT / "params.yaml")
    assert params.collect.shards and params.world.name == "standard"


@pytest.mark.parametrize(
    "mutate, key",
    [
        (lambda r: r["train"].update(stpes=10), "train.stpes"),
        (lambda r: r["robot"].update(vx_max=-1), "robot.vx_max"),
        (lambda r: r["collect"].update(noise="purple"), "collect.noise"),
        (lambda r: r["collect"]["shards"][0].update(minutes=0), "collect.shards.0.minutes"),
        (lambda r: r["world"].update(name="custom", custom_map=[]), "world"),
        (lambda r: r["filter_goals"].update(ssd_threshold=0.02), "filter_goals"),
        (lambda r: r.update(evalute={}), "evalute"),
        (lambda r: r["collect"].update(shards=[]), "collect.shards"),
        (lambda r: r["ingest"].update(shards=[{"name": "s0", "source": "bags/x"}]), "unique"),
        (lambda r: r["train"].update(mode="map", reward="similarity"), "train.mode=map and train.reward=map go together"),
        (lambda r: r["train"].update(mode="image", reward="map"), "train.mode=map and train.reward=map go together"),
        (lambda r: r["map"].update(gain=0), "map.gain"),
    ],
)
def test_bad_value_names_the_key(tmp_path, mutate, key):
    path = _write(tmp_path, mutate)
    with pytest.raises(ParamsError) as info:
        load_params(path)
    message = str(info.value)
    assert "\n" not in message and "Value error" not in message  # pydantic's prefix is dropped
    assert str(path) in message and key in message


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ParamsError, match="not found"):
        load_params(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: [unclosed\n")
    with pytest.raises(ParamsError, match="not valid YAML at line 2, column 1: expected ',' or ']'") as info:
        load_params(bad)
    assert "from line 1, column 8" in str(info.value) and "\n" not in str(info.value)
