"""Bundled real data (provenance in each folder's SOURCES.md), reachable after ``pip install``.

* :data:`TAG_DIR` — 9 OSIRIS-REx SamCam TAG descent frames of Bennu (PNG, 400×400), for the demo.
* :data:`NEAR_MSI_DIR` — 2 NEAR Shoemaker MSI I/F frames of Eros (FITS float32 + PDS3 labels).
* :data:`TAG_GIF` — the whole 42-frame TAG sequence (GIF), with its time split into training
  frames (:data:`TAG_TRAIN_FRAMES`) and held-out frames (:data:`TAG_HELDOUT_FRAMES`); see its SOURCES.md.

``didymosnet data`` prints these paths, e.g. ``didymosnet extract "$(didymosnet data near_msi)"``.
"""

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent
TAG_DIR = DATA_DIR / "orex_tag"
NEAR_MSI_DIR = DATA_DIR / "near_msi_eros"
#: The 537×412 close-range (≈3.5–5.9 m/px) frame: `didymosnet bench`'s default image.
NEAR_MSI_CLOSE = NEAR_MSI_DIR / "m0157063318f4_2p_iof_gbl.fit"
#: The 537×244 far-range (≈35–58 m/px) frame.
NEAR_MSI_FAR = NEAR_MSI_DIR / "m0126865998f4_2p_iof.fit"
TAG_GIF = DATA_DIR / "orex_tag_sequence" / "ocams_tag.gif"
TAG_GIF_SHA256 = "10fb5317e88bc23ea3b676c9e756dbadd54120a3f2369744596bd922afc1e405"
#: Frames (0-based) of :data:`TAG_GIF` that training may use (real-image self-supervision).
TAG_TRAIN_FRAMES = tuple(range(0, 18))
#: Held-out frames for evaluation: every second frame of 22–41 (18–21 are an unused gap).
TAG_HELDOUT_FRAMES = tuple(range(22, 42, 2))
#: A second held-out set: the other half of 22–41 (23, 25, …, 41); first used in session 16.
TAG_HELDOUT_ODD_FRAMES = tuple(range(23, 42, 2))
DATASETS = {"tag": TAG_DIR, "near_msi": NEAR_MSI_DIR, "tag_gif": TAG_GIF}


def tag_frames() -> list[Path]:
    """Paths of the bundled OSIRIS-REx SamCam TAG frames, in time order."""
    return sorted(TAG_DIR.glob("tag_*.png"))


def near_msi_frames() -> list[Path]:
    """Paths of the bundled NEAR MSI FITS frames (far, close)."""
    return [NEAR_MSI_FAR, NEAR_MSI_CLOSE]


def tag_sequence(frames=None) -> list:
    """Frames of :data:`TAG_GIF` as 400×400 uint8 arrays (all, or the given 0-based indices)."""
    from ..features.io import read_frames

    fr = read_frames(TAG_GIF)
    return fr if frames is None else [fr[k] for k in frames]
