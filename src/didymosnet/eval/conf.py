"""Options of the benchmarks as dataclasses; the CLI derives its defaults from them (cheap to import)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class StereoConf:
    """Benchmark options (written to the JSON ``config``)."""

    max_perspective: float = 60.0  # deg
    min_overlap: float = 0.1  # covisible fraction of A's valid pixels
    max_pairs: int | None = 100
    seed: int = 0
    max_px: float = 3.0  # GT distance, px
    occlusion_tol: float = 0.01  # relative range difference
    ransac_px: float = 1.0  # RANSAC threshold, px
    ransac_conf: float = 0.99999
    ransac_iters: int = 1000  # OpenCV's default maxIters (SuperGlue / AstroVision protocol)
