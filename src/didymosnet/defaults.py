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
#: Shipped file (a ``WEIGHTS_DIR`` stem) that the user tools (extract, match-images, track, demo,
#: ``load_describer`` and ``make_extractor``) load for a zoo model when no weights are given: the
#: universal DidymosNet (every body + real frames; issue #16, docs/evaluation.md "Session 16"; since
#: session 17 its continuation v5, since session 21 v6, ``didymosnet_universal_v6``: v5 with three times the
#: real homographic share, chosen on validation and the TAG training frames, docs/evaluation.md "Session 21")
#: and, since session 20, the universal
#: DidymosNet±′ (``didymosnet_pmp_universal``: better than the Bennu-only ±′ on 8 of 8 held-out files, on the
#: real TAG frames and in 6 of 8 rendered-stereo cells; docs/evaluation.md "Session 20").
#: Models not named here load ``<model>.pt``. The paper-protocol evaluations (``eval patches``
#: = Table 1, ``eval stereo`` = Table 2) load ``<model>.pt``, the Bennu-only files.
TOOL_WEIGHTS = {"didymosnet": "didymosnet_universal_v6", "didymosnet_pmp": "didymosnet_pmp_universal"}


def tool_weights(model: str) -> Path:
    """The shipped weights file the user tools load for zoo ``model`` (:data:`TOOL_WEIGHTS`; may not exist)."""
    return WEIGHTS_DIR / f"{TOOL_WEIGHTS.get(model, model)}.pt"


def resolve_shipped(ref) -> Path:
    """``"pretrained:NAME"`` → ``WEIGHTS_DIR/NAME.pt`` (the shipped file, which may not exist: the
    caller reports that); anything else → ``Path(ref)``. Stdlib only, for the torch-free engine path."""
    ref = str(ref)
    if ref.startswith("pretrained:"):
        return WEIGHTS_DIR / f"{Path(ref.split(':', 1)[1]).name}.pt"
    return Path(ref)
