"""Where the workspace's shared real data lives: ``../shared`` beside the repository (as in CI),
overridable with ``DIDYMOSNET_SHARED``."""

import os
from pathlib import Path

SHARED = Path(os.environ.get("DIDYMOSNET_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
