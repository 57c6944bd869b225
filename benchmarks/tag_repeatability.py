"""How many F-RANSAC inliers could a perfect descriptor get on the held-out TAG frames with DoG keypoints?

    python benchmarks/tag_repeatability.py [--n-features 2000] [--contrast 0.04] [--out benchmarks/results/tag_repeatability.json]

For every pair of the 10 held-out frames (22, 24, …, 40; arm masked): SIFT (OpenCV, ``--n-features``)
matched mutual-NN and verified with F-RANSAC (5 px), as ``benchmarks/tag_colmap.py`` does; a
homography fitted to the same matches (RANSAC, 5 px: the surface seen from 10-30 m is close to a
plane) carries every DoG keypoint of frame A into frame B, and a keypoint with a DoG keypoint of B
within 3 px is **repeatable**. Repeatable keypoints bound what any descriptor on these keypoints can
match. Reported per frame gap: SIFT's inliers, the repeatable count and their ratio; pairs whose
homography fit keeps fewer than 30 matches are left out of the bound (no reliable homography).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402


def main(argv=None) -> int:
    import cv2
    from scipy.spatial import cKDTree

    from didymosnet.data import TAG_HELDOUT_FRAMES, tag_sequence
    from didymosnet.machine import machine_description
    from didymosnet.features.masks import tag_mask

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-features", type=int, default=2000)
    ap.add_argument("--contrast", type=float, default=0.04)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "tag_repeatability.json")
    a = ap.parse_args(argv)
    fr = tag_sequence(TAG_HELDOUT_FRAMES)
    m = tag_mask()
    sift = cv2.SIFT_create(a.n_features, contrastThreshold=a.contrast, enable_precise_upscale=True)
    kd = [sift.detectAndCompute(f, m) for f in fr]
    bf = cv2.BFMatcher(cv2.NORM_L2, crossCheck=True)
    rows = []
    for i in range(len(fr)):
        for j in range(i + 1, len(fr)):
            (ka, da), (kb, db) = kd[i], kd[j]
            mt = bf.match(da, db)
            pa = np.float32([ka[x.queryIdx].pt for x in mt])
            pb = np.float32([kb[x.trainIdx].pt for x in mt])
            _, inl = cv2.findFundamentalMat(pa, pb, cv2.FM_RANSAC, 5.0, 0.999)
            Hm, hin = cv2.findHomography(pa, pb, cv2.RANSAC, 5.0)
            A = np.float32([k.pt for k in ka])
            B = np.float32([k.pt for k in kb])
            rep = None
            if Hm is not None and int(hin.sum()) >= 30:
                d, _ = cKDTree(B).query(cv2.perspectiveTransform(A[None], Hm)[0])
                rep = int((d < 3).sum())
            rows.append(
                {
                    "a": TAG_HELDOUT_FRAMES[i],
                    "b": TAG_HELDOUT_FRAMES[j],
                    "gap": TAG_HELDOUT_FRAMES[j] - TAG_HELDOUT_FRAMES[i],
                    "sift_putative": len(mt),
                    "sift_inliers": int(inl.sum()) if inl is not None else 0,
                    "h_inliers": int(hin.sum()) if hin is not None else 0,
                    "repeatable": rep,
                }
            )
    by_gap = {}
    for r in rows:
        by_gap.setdefault(r["gap"], []).append(r)
    summary = []
    for g, rs in sorted(by_gap.items()):
        ok = [r for r in rs if r["repeatable"] is not None]
        summary.append(
            {
                "gap": g,
                "pairs": len(rs),
                "pairs_with_bound": len(ok),
                "sift_inliers": float(np.mean([r["sift_inliers"] for r in rs])),
                "repeatable": float(np.mean([r["repeatable"] for r in ok])) if ok else None,
                "bound_over_sift": float(np.sum([r["repeatable"] for r in ok]) / max(1, np.sum([r["sift_inliers"] for r in ok])))
                if ok
                else None,
            }
        )
    ok = [r for r in rows if r["repeatable"] is not None]
    total = {
        "pairs": len(rows),
        "pairs_with_bound": len(ok),
        "mean_sift_inliers_all_pairs": float(np.mean([r["sift_inliers"] for r in rows])),
        "bound_over_sift_on_bounded_pairs": float(
            np.sum([r["repeatable"] for r in ok]) / max(1, np.sum([r["sift_inliers"] for r in ok]))
        ),
    }
    md = [
        "| frame gap | pairs | with a bound | SIFT F-inliers | repeatable DoG keypoints (3 px) | bound / SIFT |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        md.append(
            f"| {s['gap']} | {s['pairs']} | {s['pairs_with_bound']} | {s['sift_inliers']:.0f} | "
            + (f"{s['repeatable']:.0f} | {s['bound_over_sift']:.2f} |" if s["repeatable"] is not None else "– | – |")
        )
    write_json(
        a.out,
        {
            "rows": rows,
            "by_gap": summary,
            "total": total,
            "n_features": a.n_features,
            "contrast": a.contrast,
            "machine": machine_description(),
            "command": "python benchmarks/tag_repeatability.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        },
    )
    a.out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    print(total)
    return 0


if __name__ == "__main__":
    sys.exit(main())
