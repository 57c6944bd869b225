"""eval stage: patch matching (FPR95, paper Table 1) and the AstroVision stereo benchmark (Table 2).

:mod:`.patches` (Table 1), :mod:`.stereo` (Table 2; figure data for :func:`didymosnet.tools.plots.plot_stereo`),
:mod:`.runtime` (the runtime table, paper Table 3), :mod:`.realism` (render vs real), :mod:`.conf` (options,
from which the CLI takes its defaults). They import torch / OpenCV lazily; see docs/evaluation.md.
"""
