"""Pack the real shape models in /work/shared/data/shape_models into src/didymosnet/scenes/data/*.npz.

Each .npz holds ``vertices`` (V, 3) float32 in km, body-fixed frame as published, and ``faces`` (F, 3)
int32 (0-based), compressed. 67P's SBGAT mesh has an unknown scale (volume 0.938); it is rescaled
linearly by (18.7 / V)^(1/3) so that its volume is the published 18.7 km^3 (see data/SOURCES.md).

Usage: python scripts/pack_shape_models.py [SRC_DIR] [OUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np
import trimesh

SOURCES = {
    "bennu": "bennu_radar_nolan2013_sbgat.obj",
    "eros": "eros_gaskell_q64_sbgat.obj",
    "itokawa": "itokawa_q32_sbgat.obj",
    "67p": "67P_lowres_sbgat.obj",
    "phobos": "phobos_thomas_cosmographia.obj",
}
TARGET_VOLUME_KM3 = {"67p": 18.7}


def main(src="/work/shared/data/shape_models", out=Path(__file__).resolve().parents[1] / "src/didymosnet/scenes/data"):
    src, out = Path(src), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for body, fname in SOURCES.items():
        mesh = trimesh.load(src / fname, process=False, force="mesh")
        v = np.asarray(mesh.vertices, np.float64)
        scale = 1.0
        if body in TARGET_VOLUME_KM3:
            scale = (TARGET_VOLUME_KM3[body] / abs(mesh.volume)) ** (1.0 / 3.0)
            v = v * scale
        np.savez_compressed(
            out / f"{body}.npz",
            vertices=v.astype(np.float32),
            faces=np.asarray(mesh.faces, np.int32),
            scale=np.float64(scale),
            source=np.str_(fname),
        )
        print(
            f"{body}: {len(v)} vertices, {len(mesh.faces)} faces, scale {scale:.4f}, {(out / f'{body}.npz').stat().st_size} bytes"
        )


if __name__ == "__main__":
    main(*sys.argv[1:])
