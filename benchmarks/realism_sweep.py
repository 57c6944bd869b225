"""Realism sweep: one body's render preset with overrides, each variant scored by the domain classifier.

    python benchmarks/realism_sweep.py BODY N_IMAGES VARIANTS_JSON

``VARIANTS_JSON``: ``{"name": {"detail": {...}, "camera": {...}, "render": {...},
"campaign": [[name, weight, [alt_lo, alt_hi], [phase_lo, phase_hi], site?, cone_deg?], ...] or "matched"}, ...}``
(with ``"matched"``, ``"weights": [w, ...]`` sets the weight of each real frame's geometry and
``"phase_camera": [{...} or null, ...]`` its camera overrides, e.g. a ground product's ``deblur``),
each on top of the body's preset (docs/scenes.md, "Presets"). Renders ``N_IMAGES`` at 384 px, seed 0,
and prints the accuracy (50 % = indistinguishable) and the five largest standardised differences
(:func:`didymosnet.eval.realism.domain_gap`, the measure of ``benchmarks/realism.py``). Example (session 10):

    python benchmarks/realism_sweep.py bennu 12 '{"base": {}, "cap8": {"detail": {"max_per_cell": 8}}}'

``"detail": {"seed": N}`` renders another surface under the same view seed (the views' altitudes can
shift a little: their minimum follows the surface's relief), e.g. to see how much of a difference between
two variants is the draw of the surface.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from realism import matched_campaign, real_images, rendered_images  # noqa: E402


def main(argv=None) -> int:
    import didymosnet.scenes.presets as P
    from didymosnet.eval.realism import domain_gap, keypoint_patches
    from didymosnet.scenes.viewpoints import Phase

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    body, n, variants = argv[0], int(argv[1]), json.loads(argv[2])
    real, rmask, _ = real_images(body)
    pr = keypoint_patches(real, 600, rmask)
    base = P.PRESETS[body]
    for name, ov in variants.items():
        t = time.time()
        camp = base.campaign
        if ov.get("campaign") == "matched":  # the real frames' GSD and phase (realism.REAL_GEOMETRY)
            camp = matched_campaign(body, 384)
            if "weights" in ov:  # the matched phases' weights (one per real frame)
                camp = tuple(dataclasses.replace(ph, weight=w) for ph, w in zip(camp, ov["weights"], strict=True))
            if "phase_camera" in ov:  # camera overrides of each real frame's phase (None: the preset's)
                camp = tuple(dataclasses.replace(ph, camera=c) for ph, c in zip(camp, ov["phase_camera"], strict=True))
        elif "campaign" in ov:
            camp = tuple(Phase(p[0], p[1], tuple(p[2]), tuple(p[3]), *p[4:]) for p in ov["campaign"])
        P.PRESETS[name] = P.Preset(
            name,
            "sweep variant",
            detail=dict(base.detail) | ov.get("detail", {}),
            photometry=base.photometry,
            camera=dict(base.camera) | ov.get("camera", {}),
            campaign=camp,
            render=dict(base.render) | ov.get("render", {}),
        )
        with tempfile.TemporaryDirectory() as td:
            imgs, masks, _ = rendered_images(body, None, n, 384, 0, Path(td), preset=name)
            pe = keypoint_patches(imgs, 600, masks)
        g = domain_gap(pr, pe)
        top = sorted(g["smd_rendered_minus_real"].items(), key=lambda kv: -abs(kv[1]))[:5]
        print(f"{name}: acc {g['accuracy']:.1f} n={len(pe)} {time.time() - t:.0f}s top={top}", flush=True)
    return 0


if __name__ == "__main__":
    from didymosnet.errors import UserError

    try:
        sys.exit(main())
    except UserError as e:  # a bad variant: one line, not a traceback
        raise SystemExit(f"realism_sweep.py: {e}") from None
