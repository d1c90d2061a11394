"""Shared test fixtures."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """Tests use tiny networks: one thread is as fast, and on a shared CPU several threads thrash
    (a module fixture fitting the distance embedding at two threads, beside one other job, ran past
    the 600 s timeout). Session scope, so that module fixtures are set up under it too."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a dependency
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
