"""scenes stage: posed images, range maps and masks (AstroVision layout); rendering of real shape models.

``from didymosnet.scenes import Scene, load_scene, Camera, geometry``. Pixel convention of every public
geometry function: OpenCV, centre of the top-left pixel = (0, 0) (COLMAP's is (0.5, 0.5)); depth maps are
ranges along the ray, not z-depth. See docs/scenes.md.
"""

from . import geometry
from .scene import Camera, Scene, load_scene, scene_inputs
from .writer import SceneWriter, make_tracks

__all__ = ["Scene", "load_scene", "scene_inputs", "Camera", "geometry", "SceneWriter", "make_tracks"]
