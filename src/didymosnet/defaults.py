"""Defaults shared by the library and the CLI (stdlib only: the CLI reads them at start-up).

The library functions take these as their defaults and the commands derive theirs from them
(dataclass options such as :class:`didymosnet.eval.conf.StereoConf` likewise), so the two
cannot drift apart.
"""

from pathlib import Path

N_FEATURES = 2000  # keypoints per image: every extractor, extract, match-images, track
MAX_SIDE = 2048  # px; larger images are downscaled (INTER_AREA) before detection (bounded memory)
DEMO_N_FEATURES = 1000  # keypoints per image of `didymosnet demo` (its documented protocol)
RANSAC_PX = 5.0  # px: the RANSAC threshold of match, match-images and track (features.geometry.verify)
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"  # the shipped <model>.pt files


def resolve_shipped(ref) -> Path:
    """``"pretrained:NAME"`` → ``WEIGHTS_DIR/NAME.pt`` (the shipped file, which may not exist: the
    caller reports that); anything else → ``Path(ref)``. Stdlib only, for the torch-free engine path."""
    ref = str(ref)
    if ref.startswith("pretrained:"):
        return WEIGHTS_DIR / f"{Path(ref.split(':', 1)[1]).name}.pt"
    return Path(ref)
