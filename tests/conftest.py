"""Shared test fixtures: paths, random rigs, and the real assets from ../shared (skipped when absent)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parent.parent
FIXTURES = REPO / "fixtures"
#: ``../shared/real-assets``, or the folder ``TOOLKIT_SHARED_ASSETS`` names (a worktree elsewhere).
SHARED_ASSETS = Path(os.environ.get("TOOLKIT_SHARED_ASSETS", REPO.parent / "shared" / "real-assets"))

def pytest_configure(config):
    """Render off screen everywhere, with a fixed theme (pyvista's habit)."""
    try:
        import pyvista
    except ImportError:  # pragma: no cover
        return
    pyvista.OFF_SCREEN = True
    pyvista.set_plot_theme("document")


settings.register_profile("default", deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


@pytest.fixture
def shared_assets() -> Path:
    """``../shared/real-assets``; the test is skipped when the folder is not there."""
    if not SHARED_ASSETS.is_dir():
        pytest.skip(f"real third-party assets not found at {SHARED_ASSETS} (the team's shared/ folder)")
    return SHARED_ASSETS


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def figure():
    """The procedural humanoid with a 1 s wave clip (26 frames at 25 fps)."""
    from toolkit.creation import humanoid, wave_motion
    from toolkit.model import Asset

    body = humanoid()
    return Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins,
                 animations=(wave_motion(seconds=1.0),), metadata={"name": "figure"})
