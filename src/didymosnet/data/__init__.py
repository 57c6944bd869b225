"""Bundled data: real OSIRIS-REx TAG frames for the demo and tests (see orex_tag/SOURCES.md)."""

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent
TAG_DIR = DATA_DIR / "orex_tag"


def tag_frames() -> list[Path]:
    """Paths of the bundled OSIRIS-REx SamCam TAG frames, in time order."""
    return sorted(TAG_DIR.glob("tag_*.png"))
