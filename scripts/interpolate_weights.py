"""Interpolate two weights files of one model in weight space (WiSE-FT; ``models.interpolate_weights``).

    python scripts/interpolate_weights.py A B --alpha 0.5 --out OUT.pt

OUT = (1 − alpha)·A + alpha·B, tensor by tensor; A and B may be ``pretrained:NAME``. Used for the
universal DidymosNet (docs/evaluation.md, "Session 11"): A the shipped Bennu-only net, B its
fine-tuned universal copy.
"""

from __future__ import annotations

import argparse
import sys

from didymosnet.errors import UserError
from didymosnet.models import interpolate_weights


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="weights file at alpha = 0 (or pretrained:NAME)")
    ap.add_argument("b", help="weights file at alpha = 1")
    ap.add_argument("--alpha", type=float, default=0.5, help="share of B (default 0.5)")
    ap.add_argument("--out", required=True, help="output weights file")
    a = ap.parse_args(argv)
    try:
        p = interpolate_weights(a.a, a.b, a.alpha, a.out)
    except UserError as e:
        print(f"interpolate_weights: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {p} (alpha {a.alpha})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
