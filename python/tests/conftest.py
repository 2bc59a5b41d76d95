"""Shared helpers for the pytest suite."""

import numpy as np
import pytest


def assert_torch_close(ours, theirs, what: str = "") -> None:
    """max |ours - theirs| <= 1e-9 * max(1, max |theirs|): the agreement the issue asks for."""
    theirs = theirs.detach().cpu().numpy() if hasattr(theirs, "detach") else np.asarray(theirs)
    ours = np.asarray(ours)
    assert ours.shape == theirs.shape, f"{what}: shape {ours.shape} vs {theirs.shape}"
    scale = max(1.0, float(np.max(np.abs(theirs))) if theirs.size else 1.0)
    err = float(np.max(np.abs(ours - theirs))) if theirs.size else 0.0
    assert err <= 1e-9 * scale, f"{what}: max abs difference {err:.3e} exceeds 1e-9 x {scale:.3g}"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
