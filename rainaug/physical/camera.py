"""The camera physical rain is seen through: `rainaug.core.camera.Camera` (shared plumbing).

It lives in ``rainaug.core`` because water on the lens (`rainaug.lens`) needs its optics too.
"""

from rainaug.core.camera import Camera, check_size

__all__ = ["Camera", "check_size"]
