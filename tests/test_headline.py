"""scripts/headline.py: the README's headline block from the metrics, and nothing else of the README."""

from __future__ import annotations

import json
import sys

import pytest

from tests.pipeline_params import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import headline  # noqa: E402

EVAL = {"success_rate": 0.915, "stl": 0.659, "spl": 0.845, "mean_time_s": 13.05, "episodes": 200,
        "tuning_success_rate": 0.9, "tuning_stl": 0.6, "tuning_mean_time_s": 12.0,
        "passthrough_success_rate": 0.95, "arrival_precision": 0.97, "arrival_recall": 0.93,
        "false_stop_rate": 0.02, "missed_stop_rate": 0.05,
        "random_success_rate": 0.04, "random_stl": 0.009, "random_mean_time_s": 30.0, "bc_success_rate": 0.04}
README = ("# MINav\n\nintro, untouched: 91.5%\n\n" + headline.START + "\nold table\n" + headline.END
          + "\n\n## Set-up\n\n`make repro`\n")


def _files(tmp_path, eval_metrics: dict | None, world: str = "standard") -> None:
    (tmp_path / "metrics").mkdir()
    if eval_metrics is not None:
        (tmp_path / "metrics" / "eval.json").write_text(json.dumps(eval_metrics))
    (tmp_path / "metrics" / "fqe.json").write_text(json.dumps({"selected_step": 10000}))
    (tmp_path / "params.yaml").write_text(
        f"world:\n  name: {world}\ncollect:\n  shards:\n" + "".join(
            f"    - {{name: s{i}, seed: {i}, minutes: 30}}\n" for i in range(4)))
    (tmp_path / "README.md").write_text(README)


def _args(tmp_path, *extra: str) -> list[str]:
    return ["--readme", str(tmp_path / "README.md"), "--metrics", str(tmp_path / "metrics"),
            "--params", str(tmp_path / "params.yaml"), *extra]


def test_block_puts_our_figures_in_the_world_column_beside_the_paper():
    lines = headline.block({"eval": EVAL, "fqe": {"selected_step": 10000}}, "standard", 2.0).splitlines()
    assert lines[0] == "| SR / STL / mean time of successes | `simple` | `standard` | `complex` |"
    ours = next(line for line in lines if line.startswith("| **MINav here**"))
    assert "held-out tasks, the policy declares arrival itself, simulated wheel odometry" in ours
    assert ours.endswith("|  | **91.5% / 65.9% / 13.1 s** |  |")
    assert "| MINav here, the tuning task set |  | 90.0% / 60.0% / 12.0 s |  |" in lines
    assert "| the paper, Table I, 2 h, DINOv3 ViT-S (real robot) | 95 ± 7% / 85 ± 7% / 8 ± 1 s | " \
           "88 ± 9% / 66 ± 11% / 16 ± 3 s | 58 ± 14% / 48 ± 12% / 27 ± 3 s |" in lines
    assert any(line.startswith("| the paper, Table I, 2 h, DINOv3 ViT-L") for line in lines)
    assert "| random policy (here, same tasks) |  | 4.0% / 0.9% / 30.0 s |  |" in lines
    assert "| behaviour cloning (here, same tasks) |  | 4.0% / - / - |  |" in lines
    assert not any("pursuit" in line for line in lines)  # no pursuit keys: no pursuit row
    header = next(line for line in lines if line.startswith("| held-out tasks"))
    assert "passed through the goal (privileged diagnostic)" in header
    assert "| MINav here | 84.5% | 97.0% | 93.0% | 2.0% | 5.0% | 95.0% |" in lines
    assert any("step 10,000" in line for line in lines)


def test_missing_keys_and_files_print_a_dash():
    text = headline.block({"eval": {"success_rate": 0.5, "pursuit_success_rate": 0.3}}, "medium", None)
    lines = text.splitlines()
    assert lines[0].endswith("| `complex` | `medium` |")  # a world beyond the paper's gets a column
    assert next(line for line in lines if line.startswith("| **MINav here**")).endswith("| **50.0% / - / -** |")
    assert "| pure pursuit on the same map, no learning (here, same tasks) |  |  |  | 30.0% / - / - |" in lines
    assert "| MINav here | - | - | - | - | - | - |" in lines
    assert "FQE selected" not in text
    assert "| **MINav here**" in headline.block({}, "standard", None)  # nothing measured at all


def test_main_rewrites_only_the_block_and_check_compares(tmp_path, capsys):
    _files(tmp_path, EVAL)
    assert headline.main(_args(tmp_path, "--check")) == 1  # the old table differs from the metrics
    assert headline.main(_args(tmp_path)) == 0
    doc = (tmp_path / "README.md").read_text()
    head, rest = doc.split(headline.START)
    inside, tail = rest.split(headline.END)
    assert head == "# MINav\n\nintro, untouched: 91.5%\n\n" and tail == "\n\n## Set-up\n\n`make repro`\n"
    assert "old table" not in inside and "**91.5% / 65.9% / 13.1 s**" in inside and "two robot-hours" in inside
    assert headline.main(_args(tmp_path, "--check")) == 0
    assert headline.main(_args(tmp_path)) == 0 and (tmp_path / "README.md").read_text() == doc  # idempotent
    (tmp_path / "metrics" / "eval.json").write_text(json.dumps({**EVAL, "success_rate": 0.5}))
    assert headline.main(_args(tmp_path, "--check")) == 1
    assert "differs" in capsys.readouterr().err


def test_main_without_eval_metrics_and_a_readme_without_markers(tmp_path):
    _files(tmp_path, None)
    assert headline.main(_args(tmp_path)) == 0
    assert "**- / - / -**" in (tmp_path / "README.md").read_text()
    (tmp_path / "README.md").write_text("# no block here\n")
    with pytest.raises(SystemExit, match="markers"):
        headline.main(_args(tmp_path))
