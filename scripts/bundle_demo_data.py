"""Extract the bundled demo frames from the OSIRIS-REx SamCam TAG GIF.

Writes every 5th frame of ``shared/data/orex_samcam_tag_sequence/ocams_tag.gif``
(42 frames, 400×400, 8-bit gray palette) as lossless PNG to
``src/didymosnet/data/orex_tag/``. The pixels are unchanged (palette → gray).

    python scripts/bundle_demo_data.py [--gif PATH]
"""

import argparse
from pathlib import Path

from PIL import Image, ImageSequence

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gif", default=str(ROOT.parent / "shared/data/orex_samcam_tag_sequence/ocams_tag.gif"))
    ap.add_argument("--step", type=int, default=5)
    args = ap.parse_args()
    out = ROOT / "src/didymosnet/data/orex_tag"
    out.mkdir(parents=True, exist_ok=True)
    frames = [f.convert("L") for f in ImageSequence.Iterator(Image.open(args.gif))]
    for i in range(0, len(frames), args.step):
        frames[i].save(out / f"tag_{i:02d}.png", optimize=True)
    print(f"wrote {len(range(0, len(frames), args.step))} frames to {out}")


if __name__ == "__main__":
    main()
