"""How big, how blurred and how magnified a drop on the glass looks: thin-lens optics.

A drop resting on a windshield or lens cover ``d`` metres in front of the camera is a small
plano-convex water lens (Roser & Geiger, ICCV Workshops 2009; Halimeh & Roser, IV 2009):

* its **size**: a drop of contact radius ``a`` is ``a f / d`` px across its radius (f in px);
* its **blur**: the camera focuses far away, so the glass is out of focus: a point on it is a
  disc of ``c = f_m^2 / (N p d)`` px (thin lens, focus at infinity; ``f_m`` the lens' focal
  length in metres, N the f-number, p the pixel pitch): 12 px at d = 10 cm for KITTI's camera
  at f/2. The outline and the view through the drop are blurred by a Gaussian of ``c / 4``
  (a disc of diameter c has standard deviation c / 4);
* its **magnification**: a cap of contact radius ``a`` and contact angle ``theta`` has radius of
  curvature ``R = a / sin(theta)`` and focal length ``f_d = R / (n - 1)`` (n = 1.33, ~3 R); it
  shows an inverted view ``d / f_d`` times wider than the drop: 10-35x for drops of 2-5 mm on
  glass 10 cm away.

Examples:
    >>> ranges = lens_optics()
    >>> round(ranges["blur"][0], 1), [round(m) for m in ranges["magnification"]]
    (3.0, [11, 33])
"""

from __future__ import annotations

import math

from rainaug.core.camera import Camera

__all__ = ["WATER_INDEX", "glass_defocus", "lens_optics"]

WATER_INDEX = 1.33


def glass_defocus(camera: Camera, glass_distance: float) -> float:
    """px: the defocus disc of a point on the glass, ``f_m^2 / (N p d)`` (focus at infinity).

    Examples:
        >>> round(glass_defocus(Camera(), 0.1), 1)
        12.1
    """
    if not (isinstance(glass_distance, int | float) and 0 < glass_distance < math.inf):
        raise ValueError(f"glass_distance: expected metres > 0, got {glass_distance!r}")
    f = camera.focal_length_m
    return f * f / (camera.f_number * camera.pixel_pitch * glass_distance)


def lens_optics(
    camera: Camera | None = None,
    glass_distance: float | tuple[float, float] = (0.1, 0.1),
    drop_radius: tuple[float, float] = (1.0, 2.5),
    contact_angle: tuple[float, float] = (60.0, 90.0),
) -> dict[str, tuple[float, float]]:
    """The ``radius``, ``magnification`` and ``blur`` ranges of `sample_lens_drops` from optics.

    Args:
        camera: the camera (KITTI's by default), at the size its intrinsics are for.
        glass_distance: metres from the lens to the glass, a number or ``(min, max)``.
        drop_radius: the drops' contact radius on the glass in mm, ``(min, max)``.
        contact_angle: water's contact angle on the glass in degrees, ``(min, max)`` in (0, 90].

    Returns:
        ``radius`` and ``blur`` in px at the camera's image width, ``magnification``: each
        drawn on its own by `sample_lens_drops` (a drop's size and magnification are not tied).
    """
    camera = camera or Camera()
    near, far = (glass_distance, glass_distance) if isinstance(glass_distance, int | float) \
        else glass_distance  # fmt: skip
    for name, (low, high), limit in (("drop_radius", drop_radius, math.inf),
                                     ("contact_angle", contact_angle, 90.0)):  # fmt: skip
        if not 0 < low <= high <= limit:
            expected = f"0 < min <= max <= {limit:g}"
            raise ValueError(f"{name}: expected {expected}, got {(low, high)!r}")
    blur = (glass_defocus(camera, far) / 4, glass_defocus(camera, near) / 4)
    radius = tuple(
        r * 1e-3 * camera.focal / d for r, d in zip(drop_radius, (far, near), strict=True)
    )

    def magnification(distance, radius_mm, angle):  # d / f_d, f_d = a / (sin(theta) (n - 1))
        focal = radius_mm * 1e-3 / (math.sin(math.radians(angle)) * (WATER_INDEX - 1))
        return distance / focal

    least = magnification(near, drop_radius[1], contact_angle[0])
    most = magnification(far, drop_radius[0], contact_angle[1])
    return {"radius": radius, "magnification": (least, most), "blur": blur}
