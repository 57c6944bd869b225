"""patches stage: ground-truth patch datasets from posed scenes (no torch).

Procedure (paper, "Dataset Generation"): pairs within 60° perspective change
(:mod:`.pairs`), SIFT/FAST keypoints, ground-truth correspondences through range maps
and poses with 3 px / bijective / 25 % scale checks (:mod:`.correspond`), tracks
(:mod:`.grouping`), 32×32 patches in one HDF5 file and fast training batches
(:mod:`.storage`). :func:`make_patches` runs it all (:mod:`.build`).
:func:`make_homographic_patches` (:mod:`.homographic`) writes the same layout from unposed
real images through random homographies. :mod:`.sanity`: NCC sanity numbers of a patch file.
"""

from .build import default_conf, format_stats, make_patches, resolve_conf
from .homographic import make_homographic_patches
from .correspond import REASONS, ImageKeypoints, Correspondences, View, image_keypoints, correspond_pair
from .pairs import perspective_matrix, select_pairs
from .storage import ConcatPatches, PairSampler, PatchDataset, track_pairs
from .grouping import build_tracks, scale_check_tracks, union_find

__all__ = [
    "make_patches",
    "make_homographic_patches",
    "ConcatPatches",
    "default_conf",
    "resolve_conf",
    "format_stats",
    "REASONS",
    "View",
    "ImageKeypoints",
    "Correspondences",
    "image_keypoints",
    "correspond_pair",
    "select_pairs",
    "perspective_matrix",
    "build_tracks",
    "scale_check_tracks",
    "union_find",
    "PatchDataset",
    "PairSampler",
    "track_pairs",
]
