"""Validation FPR95 of a training config's start weights on that run's own validation pairs, before any step.

    python benchmarks/init_validation.py CONFIG.yaml

Builds the trainer of ``CONFIG.yaml`` (its data, split and validation pairs; no compilation, no teacher)
and scores its ``init.weights`` as they are, so that a continuation's validation numbers can be compared
with its start on the same pairs (the split is per track and the pairs do not depend on ``data.weights``).
Prints one JSON line: fpr95 (%), distinct (share of distinct descriptors), bit_balance, collapsed.
"""

from __future__ import annotations

import json
import sys
import tempfile


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        raise SystemExit(__doc__.split("\n\n")[1].strip())
    from didymosnet.train.config import load_config
    from didymosnet.train.trainer import Trainer

    conf = load_config(argv[0])
    conf["train"]["compile"] = False
    conf["distill"]["weight"] = 0.0  # the teacher is not needed to score the start
    with tempfile.TemporaryDirectory() as d:
        t = Trainer(conf, d, progress=False)
        print(json.dumps({k: float(v) for k, v in t.validate().items()}))
    return 0


if __name__ == "__main__":
    from didymosnet.errors import UserError

    try:
        sys.exit(main())
    except UserError as e:  # a bad config or data path: one line, not a traceback
        raise SystemExit(f"init_validation.py: {e}") from None
