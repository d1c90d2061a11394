"""A device the machine lacks is one line naming its params key, in every stage that asks for one."""

from __future__ import annotations

import pytest
import torch

from minav_core.device import resolve_device
from tests._corridor import write_corridor


@pytest.fixture
def no_cuda(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


def test_cuda_without_cuda_names_the_key(no_cuda):
    assert resolve_device("auto", "train.device").type == "cpu"
    with pytest.raises(ValueError, match=r"^train.device: 'cuda' was asked for but torch sees no CUDA device"):
        resolve_device("cuda", "train.device")


@pytest.mark.parametrize("stage_name", ["train", "distance"])
def test_train_and_distance_stages_give_one_line(tmp_path, monkeypatch, capsys, no_cuda, stage_name):
    import importlib

    stage = importlib.import_module(f"stages.{stage_name}")
    params = write_corridor(tmp_path, {"a": 2}, length=20, train={"device": "cuda", "steps": 2, "batch_size": 8},
                            distance={"dim": 4, "steps": 2, "width": 8, "batch_size": 8})
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        stage.main(params)
    assert info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: train.device: 'cuda' was asked for but torch sees no CUDA device (use 'auto' or 'cpu')"]


def test_fqe_gives_one_line(tmp_path, no_cuda):
    from minav_core.config import load_params
    from minav_core.fqe import score_checkpoints

    params = load_params(write_corridor(tmp_path, {"a": 2}, length=20, train={"device": "cuda"}))
    with pytest.raises(ValueError, match="^train.device: 'cuda'"):
        score_checkpoints([], None, params)
