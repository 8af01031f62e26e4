"""Fixtures of the simulation tests."""

import pytest

from musculo.sim import batch as batch_module


@pytest.fixture
def lane_blocks(monkeypatch):
    """Counts the lane blocks the batch runs (so a test knows its runs went side by side)."""
    seen = []
    real = batch_module._lane_block

    def counting(lanes, packed, out, b, muscles):
        seen.append(int(lanes.count[b]))
        return real(lanes, packed, out, b, muscles)

    monkeypatch.setattr(batch_module, "_lane_block", counting)
    return seen
