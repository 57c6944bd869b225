"""Test-wide settings: the engine cache of the extractors (extractors.PatchNet) goes to a
temporary folder, not the user's ~/.cache."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _engine_cache(tmp_path_factory):
    import os

    old = os.environ.get("DIDYMOSNET_CACHE")
    os.environ["DIDYMOSNET_CACHE"] = str(tmp_path_factory.mktemp("engine_cache"))
    yield
    if old is None:
        os.environ.pop("DIDYMOSNET_CACHE", None)
    else:
        os.environ["DIDYMOSNET_CACHE"] = old
