"""eval stage: patch matching (FPR95, paper Table 1) and the AstroVision stereo benchmark (Table 2).

:mod:`.patches` and :mod:`.stereo` import torch / OpenCV lazily; see docs/evaluation.md.
"""
