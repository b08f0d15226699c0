"""One torch thread per test: these models are tiny, and on the shared 2-core machine two threads
contend with the other processes (measured 7-10x slower under load)."""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
