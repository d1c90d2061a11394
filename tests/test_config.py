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
        (lambda r: r["collect"]["shards"]["s0"].update(minutes=0), "collect.shards: s0.minutes: Input should be greater than 0"),
        (lambda r: r["collect"]["shards"].update(s9=30), "collect.shards: s9: expected a mapping of the shard's keys, got 30"),
        (lambda r: r["ingest"].update(shards={"lab 0": {"source": "x"}}), "ingest.shards: lab 0.name: String should match"),
        (lambda r: r["world"].update(name="custom", custom_map=[]), "world"),
        (lambda r: r["filter_goals"].update(ssd_threshold=0.02), "filter_goals"),
        (lambda r: r.update(evalute={}), "evalute"),
        (lambda r: r["collect"].update(shards={}), "collect.shards"),
        (lambda r: r["ingest"].update(shards={"s0": {"source": "bags/x"}}), "unique"),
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


# ---------------------------------------------------------------- one source for defaults
# What a model's default may differ in from the shipped params file, and why. Nothing else may:
# `TrainConfig()` in a test is the trainer that ships.
NOT_A_DEFAULT = {
    ("collect", "shards"): "the data to collect, not a setting: a CollectConfig built in code names its own shards",
}
PARAMS_FILES = [("params.yaml", "minav_core.config", "Params"),
                ("pretrain/params.yaml", "minav_core.pretrain.config", "PretrainParams")]


def _sections(model) -> dict[str, type]:
    """The model's fields that are sections themselves (nested models), by name."""
    from minav_core.config import Section

    return {name: f.annotation for name, f in model.model_fields.items()
            if isinstance(f.annotation, type) and issubclass(f.annotation, Section)}


def _default_differences(model, raw: dict, shipped, where: str) -> list[str]:
    """'key: default X, params Y' for every key of `raw` whose model default differs from the
    shipped (validated) value; nested sections recursively."""
    found = []
    for key in raw:
        path = f"{where}.{key}".lstrip(".")
        if key in _sections(model):
            found += _default_differences(_sections(model)[key], raw[key] or {}, getattr(shipped, key), path)
        elif tuple(path.split(".")) not in NOT_A_DEFAULT and getattr(model(), key) != getattr(shipped, key):
            found.append(f"{path}: {model.__name__} default {getattr(model(), key)!r}, params file {getattr(shipped, key)!r}")
    return found


def _missing_keys(model, raw: dict, where: str) -> list[str]:
    """Every field of the model (sections recursively) that the params file does not set."""
    found = [f"{where}.{name}".lstrip(".") for name in model.model_fields if name not in raw]
    for name, section in _sections(model).items():
        if name in raw:
            found += _missing_keys(section, raw[name] or {}, f"{where}.{name}")
    return found


@pytest.mark.parametrize("params_file, module, model", PARAMS_FILES)
def test_model_defaults_are_the_shipped_params(params_file, module, model):
    """Every config model's default equals the shipped params file's value (change both together:
    the file is what the pipeline runs, the default what code and tests build without it)."""
    import importlib

    from minav_core.config import load_model

    cls = getattr(importlib.import_module(module), model)
    raw = yaml.safe_load((ROOT / params_file).read_text())
    shipped = load_model(ROOT / params_file, cls, params_file)
    for section in _sections(cls):
        assert section in raw, f"{params_file} has no {section} section"
    assert _default_differences(cls, raw, shipped, "") == []


@pytest.mark.parametrize("params_file, module, model", PARAMS_FILES)
def test_the_shipped_params_set_every_field(params_file, module, model):
    """A newcomer reads every setting, with its value, in the params file."""
    import importlib

    cls = getattr(importlib.import_module(module), model)
    assert _missing_keys(cls, yaml.safe_load((ROOT / params_file).read_text()), "") == []


def test_the_checks_see_a_changed_default_and_a_missing_key():
    from minav_core import config

    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    shipped = load_params(ROOT / "params.yaml")
    changed = raw | {"train": raw["train"] | {"history": 3}, "pursuit": raw["pursuit"] | {"speed": 0.5}}
    found = _default_differences(config.Params, changed, config.Params.model_validate(changed), "")
    assert found == ["train.history: TrainConfig default 8, params file 3",
                     "pursuit.speed: PursuitConfig default 1.0, params file 0.5"]
    del raw["arrival"]["heading_deg"]
    assert _missing_keys(config.Params, raw, "") == ["arrival.heading_deg"]
    assert _default_differences(config.Params, yaml.safe_load((ROOT / "params.yaml").read_text()), shipped, "") == []


@pytest.mark.parametrize("source", ["minav_core/config.py", "minav_core/pretrain/config.py"])
def test_every_field_has_a_one_line_description(source):
    """Each setting (a field that is not a section) carries its description, unit and meaning in a
    trailing comment on its line; each section class has a docstring."""
    import ast
    import io
    import tokenize

    text = (ROOT / source).read_text()
    commented = {t.start[0] for t in tokenize.generate_tokens(io.StringIO(text).readline) if t.type == tokenize.COMMENT}
    bare, undocumented = [], []
    for cls in ast.parse(text).body:
        if not (isinstance(cls, ast.ClassDef) and any(getattr(b, "id", "") == "Section" for b in cls.bases)):
            continue
        if ast.get_docstring(cls) is None:
            undocumented.append(cls.name)
        for st in cls.body:
            is_section = isinstance(st, ast.AnnAssign) and getattr(st.annotation, "id", "").endswith(("Config", "Params"))
            if isinstance(st, ast.AnnAssign) and not is_section and st.end_lineno not in commented:
                bare.append(f"{cls.name}.{st.target.id} (line {st.lineno})")
    assert bare == [] and undocumented == []
