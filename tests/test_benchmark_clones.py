"""The benchmarks' --set parsing (benchmarks/clones.py), shared by bag_vs_native.py and odometer_table.py."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from clones import parse_sets  # noqa: E402


def test_dotted_keys_become_one_nested_overlay():
    assert parse_sets(["map.closure_sigma_start=1", "map.solver=lbfgs", "train.seed=2"]) == {
        "map": {"closure_sigma_start": 1, "solver": "lbfgs"}, "train": {"seed": 2}}


@pytest.mark.parametrize("item", ["map.closure_sigma_start", "=3"])
def test_an_item_without_key_or_value_is_refused_by_name(item):
    with pytest.raises(SystemExit, match=f"--set '{item}': expected KEY=VALUE"):
        parse_sets([item])
