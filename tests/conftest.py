"""Test-session settings shared by every test module."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_library_cache(tmp_path_factory):
    """Compiled trajectory libraries go to a folder of this session, never the user's cache folder."""
    previous = os.environ.get("PIDSYNTH_CACHE_DIR")
    os.environ["PIDSYNTH_CACHE_DIR"] = str(tmp_path_factory.mktemp("library-cache"))
    yield
    if previous is None:
        os.environ.pop("PIDSYNTH_CACHE_DIR", None)
    else:
        os.environ["PIDSYNTH_CACHE_DIR"] = previous
