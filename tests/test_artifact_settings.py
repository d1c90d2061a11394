"""benchmarks/artifact_settings.py: an artifact's copy with config.json overrides loads as the
robot would load it, and an override of a key the artifact lacks is refused by name."""

from __future__ import annotations

import json
import sys

import pytest

from tests.pipeline_params import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
from artifact_settings import apply_overrides, parse_overrides, variant  # noqa: E402

DEFAULT_POLICY = ROOT / "tests/assets/default_policy"


def test_overrides_parse_as_json_values():
    assert parse_overrides("localizer.lookahead=0.75,arrival.rule=map, unblock.enabled=false") == {
        ("localizer", "lookahead"): 0.75, ("arrival", "rule"): "map", ("unblock", "enabled"): False}
    assert parse_overrides("") == {}
    with pytest.raises(SystemExit, match="expected key.path=value"):
        parse_overrides("localizer.lookahead")


def test_a_variant_loads_with_its_settings_and_leaves_the_artifact_alone(tmp_path):
    from minav_core.deploy import PolicyRuntime

    before = (DEFAULT_POLICY / "config.json").read_text()
    copy = variant(DEFAULT_POLICY, parse_overrides("localizer.lookahead=0.5,candidate_tie=0.02"), tmp_path / "v")
    runtime = PolicyRuntime(copy)
    assert runtime.meta["localizer"]["lookahead"] == 0.5 and runtime.meta["candidate_tie"] == 0.02
    assert (DEFAULT_POLICY / "config.json").read_text() == before
    assert json.loads(before)["localizer"]["lookahead"] != 0.5


def test_an_unknown_key_is_refused_by_name():
    config = json.loads((DEFAULT_POLICY / "config.json").read_text())
    with pytest.raises(SystemExit, match=r"config.json: no key 'localizer.lookahed'"):
        apply_overrides(config, {("localizer", "lookahed"): 1.0}, DEFAULT_POLICY)
    with pytest.raises(SystemExit, match=r"no key 'step.x'"):
        apply_overrides(config, {("step", "x"): 1.0}, DEFAULT_POLICY)
