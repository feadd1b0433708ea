"""Test set-up: a private material cache, and the GL backend chosen before mujoco loads
(``mujoco.Renderer``, used as a reference in render tests, fixes its backend at import)."""

import os
import tempfile

os.environ.setdefault("MEMNAV_CACHE", tempfile.mkdtemp(prefix="memnav-cache-"))

from memnav.envs import gl  # noqa: E402

gl.select_backend()

import pytest  # noqa: E402

from memnav.envs.builder import build_model  # noqa: E402
from memnav.envs.layout import generate_house  # noqa: E402


@pytest.fixture(scope="session")
def house3():
    return generate_house(3)


@pytest.fixture(scope="session")
def model3(house3):
    return build_model(house3)
