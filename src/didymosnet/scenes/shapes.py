"""Shape models: the bundled real small-body meshes (see ``data/SOURCES.md``) or any OBJ/PLY file.

Vertices are in the body-fixed frame, km for the bundled bodies (the unit of a user mesh is whatever
the file uses; pass ``unit=`` to record it).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import UserError, optional_import

BODIES = ("bennu", "eros", "itokawa", "67p", "phobos")
#: rubble piles get boulders in the procedural surface detail
RUBBLE_PILES = ("bennu", "itokawa")


@dataclass
class ShapeModel:
    name: str
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    unit: str = "km"

    @cached_property
    def trimesh(self):
        trimesh = optional_import("trimesh", "rendering a shape model")

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) outward unit normals (from the winding; flipped if the mesh is inside-out)."""
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        c = v.mean(1)
        if np.sum(np.einsum("ij,ij->i", n, c - self.vertices.mean(0))) < 0:
            n = -n
        return n

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) area-weighted unit vertex normals, for smooth shading."""
        v = self.vertices[self.faces]
        area_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]) * 0.5
        area_n *= np.sign(np.einsum("ij,ij->i", area_n, self.face_normals))[:, None]
        vn = np.zeros_like(self.vertices)
        for k in range(3):
            np.add.at(vn, self.faces[:, k], area_n)
        return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)

    @cached_property
    def facet_size(self) -> float:
        """Median edge length (scene units): the scale below which the mesh has no relief."""
        v = self.vertices[self.faces]
        return float(np.median(np.linalg.norm(v[:, 1] - v[:, 0], axis=1)))

    @cached_property
    def radius(self) -> float:
        """Bounding radius about the body-frame origin."""
        return float(np.linalg.norm(self.vertices, axis=1).max())


def load_shape(body, unit: str | None = None) -> ShapeModel:
    """A bundled body by name (``bennu, eros, itokawa, 67p, phobos``) or a mesh file path (OBJ/PLY/...)."""
    key = str(body).lower()
    if key in BODIES:
        with resources.files(__package__).joinpath("data", f"{key}.npz").open("rb") as f:
            z = np.load(f)
            return ShapeModel(key, z["vertices"].astype(np.float64), z["faces"].astype(np.int64), unit or "km")
    p = Path(body)
    if not p.suffix:
        raise UserError(f"unknown body {body!r}; valid names: {', '.join(BODIES)} (or a mesh file path)")
    if not p.is_file():
        raise UserError(f"{p}: mesh file not found")
    trimesh = optional_import("trimesh", "loading a mesh file")

    try:
        m = trimesh.load(p, process=False, force="mesh")
    except Exception as e:  # trimesh raises many types for bad files
        raise UserError(f"{p}: cannot read mesh ({type(e).__name__}: {e})") from None
    faces = np.asarray(getattr(m, "faces", np.zeros((0, 3))), np.int64).reshape(-1, 3)
    verts = np.asarray(getattr(m, "vertices", np.zeros((0, 3))), np.float64).reshape(-1, 3)
    if len(faces) == 0:
        raise UserError(f"{p}: mesh has no faces")
    if faces.max() >= len(verts) or not np.all(np.isfinite(verts)):
        raise UserError(f"{p}: mesh has invalid faces or non-finite vertices")
    return ShapeModel(p.stem, verts, faces, unit or "unknown")
