from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


@pytest.fixture
def paper_dir() -> Path:
    return PAPER


@pytest.fixture(scope="session")
def sac_model():
    from tests.sac_fixtures import make_model

    return make_model(seed=0)


@pytest.fixture(scope="session")
def sac_weights_dir(sac_model, tmp_path_factory) -> Path:
    """Actors exported from seeded SB3 models (seeds 0 and 1) in a temporary weights folder."""
    from tests.sac_fixtures import export, make_model

    d = tmp_path_factory.mktemp("weights")
    export(sac_model, d, 0)
    export(make_model(seed=1), d, 1)
    return d
