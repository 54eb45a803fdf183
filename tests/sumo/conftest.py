"""SUMO tests use real SUMO through libsumo: one simulation at a time per process."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _no_simulation_left_open():
    """Every test must leave libsumo closed: the next one starts its own simulation."""
    yield
    import libsumo

    if libsumo.simulation.isLoaded():
        libsumo.close()
        pytest.fail("a test left a SUMO simulation open")
