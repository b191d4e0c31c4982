"""The pinhole camera that physical rain is seen through (`rainaug.physics`).

The defaults are KITTI's colour camera 2 as its calibration gives it (``calib_cam_to_cam.txt`` of
the 2011_09_26 drives: ``P_rect_02``, ``S_rect_02``) and its sensor's data sheet:

* focal length 721.5377 px, principal point (609.5593, 172.8540) px, for 1242x375 images;
* pixel pitch 4.65 um: the Sony ICX267 CCD of the Point Grey Flea2 FL2-14S3C cameras KITTI's
  set-up page names;
* the lens's physical focal length: ``focal x pixel_pitch`` = 3.36 mm, the rectified focal
  length on the sensor's pitch (KITTI's set-up page names 4 mm Edmund Optics lenses; the
  rectification shrinks it); `from_kitti_calib` reads ``focal`` from ``P_rect`` and keeps this
  pitch, so the defocus of near drops follows the image it renders on;
* f-number 2.0 and focus at infinity: KITTI publishes neither, so these are assumptions,
  typical of a fixed-focus automotive lens;
* exposure 2 ms: the maximum shutter time on KITTI's set-up page (its cameras ran auto
  exposure at 10 fps, capped there; Tremblay et al.'s KITTI configuration uses 2 ms too);
* mounted 1.65 m above the road (KITTI's set-up page), which finds the road in a depth map.

Rain streaks depend on all of them: the streak length on the exposure, the blur of near drops on
the f-number and focus, every size in pixels on the focal length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from numbers import Integral
from pathlib import Path

from rainaug.core.kitti import KITTI_FOCAL, KITTI_IMAGE_SIZE, KITTI_PRINCIPAL_POINT

__all__ = ["Camera", "check_size"]


def check_size(size: object, name: str) -> tuple[int, int]:
    """``(H, W)`` as two ints >= 1, or a ValueError naming ``name``."""
    if not (
        isinstance(size, tuple | list)
        and len(size) == 2
        and all(isinstance(v, Integral) and not isinstance(v, bool) and v >= 1 for v in size)
    ):
        raise ValueError(f"{name}: expected (H, W), two ints >= 1, got {size!r}")
    return int(size[0]), int(size[1])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: intrinsics in pixels, the lens and the exposure.

    Args:
        focal: focal length in pixels (> 0).
        principal_point: ``(cx, cy)`` in pixels; None: the image centre.
        image_size: ``(H, W)`` the intrinsics are for; other sizes scale them by width.
        pixel_pitch: size of a pixel on the sensor in metres (> 0).
        f_number: the lens's f-number N (> 0).
        focus_distance: distance in focus in metres (> focal length in metres; ``inf`` allowed).
        exposure: exposure time in seconds (> 0).
        height: height of the optical centre above the road in metres (> 0).

    Examples:
        >>> cam = Camera()
        >>> cam.focal
        721.5377
        >>> round(cam.scaled_to(187, 621).focal, 3)  # half the width: half the focal length
        360.769
    """

    focal: float = KITTI_FOCAL
    principal_point: tuple[float, float] | None = KITTI_PRINCIPAL_POINT
    image_size: tuple[int, int] = KITTI_IMAGE_SIZE
    pixel_pitch: float = 4.65e-6
    f_number: float = 2.0
    focus_distance: float = math.inf
    exposure: float = 0.002
    height: float = 1.65

    def __post_init__(self) -> None:
        for name in ("focal", "pixel_pitch", "f_number", "exposure", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"{name}: expected a number > 0, got {type(value).__name__}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        if not self.focus_distance > self.focal_length_m:  # False for NaN too
            raise ValueError(
                f"focus_distance: expected metres beyond the focal length "
                f"({self.focal_length_m:.4g} m), got {self.focus_distance!r}"
            )
        check_size(self.image_size, "image_size")
        point = self.principal_point
        if point is not None and not (
            isinstance(point, tuple | list)
            and len(point) == 2
            and all(isinstance(v, int | float) and math.isfinite(v) for v in point)
        ):
            raise ValueError(f"principal_point: expected (cx, cy) finite pixels, got {point!r}")

    @property
    def focal_length_m(self) -> float:
        """The focal length in metres: ``focal * pixel_pitch``."""
        return self.focal * self.pixel_pitch

    def center(self) -> tuple[float, float]:
        """``(cx, cy)`` in pixels (the image centre when no principal point is set)."""
        if self.principal_point is None:
            height, width = self.image_size
            return (width - 1) / 2, (height - 1) / 2
        return self.principal_point

    def scaled_to(self, height: int, width: int) -> Camera:
        """The same camera for ``(height, width)`` images: intrinsics scaled by the width.

        A resized image keeps the field of view; the sensor's pixels grow by the same factor, so
        the focal length in metres, and with it the defocus, stays.
        """
        check_size((height, width), "height, width")
        if (height, width) == tuple(self.image_size):
            return self
        scale = width / self.image_size[1]
        cx, cy = self.center()
        return replace(
            self,
            focal=self.focal * scale,
            principal_point=((cx + 0.5) * scale - 0.5, (cy + 0.5) * scale - 0.5),
            image_size=(height, width),
            pixel_pitch=self.pixel_pitch / scale,
        )

    @classmethod
    def from_kitti_calib(cls, path: str | Path, camera: int = 2, **kwargs: float) -> Camera:
        r"""Read a KITTI ``calib_cam_to_cam.txt``: ``P_rect_0N`` and ``S_rect_0N`` of camera N.

        Keyword arguments set the rest (``exposure``, ``f_number``, ...).

        Examples:
            >>> import os, tempfile
            >>> text = "S_rect_02: 1.242e+03 3.75e+02\n"
            >>> text += "P_rect_02: 721.5 0 609.6 44.9 0 721.5 172.9 0.2 0 0 1 0\n"
            >>> with tempfile.TemporaryDirectory() as folder:
            ...     path = os.path.join(folder, "calib_cam_to_cam.txt")
            ...     _ = open(path, "w").write(text)
            ...     Camera.from_kitti_calib(path).principal_point
            (609.6, 172.9)
        """
        entries = read_calib(path)
        projection = calib_entry(entries, f"P_rect_0{camera}", 12, path)
        size = calib_entry(entries, f"S_rect_0{camera}", 2, path)
        return cls(
            focal=projection[0],
            principal_point=(projection[2], projection[6]),
            image_size=(round(size[1]), round(size[0])),
            **kwargs,
        )

    @staticmethod
    def kitti_baseline(path: str | Path, left: int = 2, right: int = 3) -> float:
        r"""Metres between two rectified KITTI cameras: ``(P_left[0,3] - P_right[0,3]) / f``.

        A rectified projection's ``P[0, 3]`` is ``-f b_x`` for a camera ``b_x`` metres along the
        rig; the colour pair 2 and 3 is ~0.54 m apart (the baseline of
        `rainaug.PhysicalRainAug.stereo`).

        Examples:
            >>> import os, tempfile
            >>> text = "P_rect_02: 721.5 0 609.6 44.86 0 721.5 172.9 0.2 0 0 1 0\n"
            >>> text += "P_rect_03: 721.5 0 609.6 -339.5 0 721.5 172.9 2.2 0 0 1 0\n"
            >>> with tempfile.TemporaryDirectory() as folder:
            ...     path = os.path.join(folder, "calib_cam_to_cam.txt")
            ...     _ = open(path, "w").write(text)
            ...     round(Camera.kitti_baseline(path), 3)
            0.533
        """
        entries = read_calib(path)
        first, second = (calib_entry(entries, f"P_rect_0{n}", 12, path) for n in (left, right))
        if first[0] <= 0:
            raise ValueError(f"path: {path}: P_rect_0{left} has a focal length <= 0")
        return (first[3] - second[3]) / first[0]


def calib_entry(entries: dict[str, list[str]], key: str, count: int, path) -> list[float]:
    """The ``count`` numbers of a calibration entry, or a ValueError naming ``path`` and ``key``.

    Shared by every reader of KITTI's ``calib_*.txt`` (the camera here, the poses'
    IMU-to-camera chain in `rainaug.core.poses`).
    """
    if key not in entries:
        raise ValueError(f"path: {path} has no {key} (a KITTI calibration file?)")
    try:
        values = [float(v) for v in entries[key]]
    except ValueError as error:
        raise ValueError(f"path: {path}: unreadable {key} ({error})") from None
    if len(values) != count:
        raise ValueError(f"path: expected {count} values in {key}, got {len(values)}")
    return values


def read_calib(path: str | Path) -> dict[str, list[str]]:
    """A KITTI calibration file's ``key: values`` lines, or a ValueError naming ``path``."""
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:
        raise ValueError(f"path: {path} is not text (a KITTI calibration file?)") from None
    except OSError as error:
        raise ValueError(f"path: cannot read {path} ({error.strerror or error})") from None
    entries = {}
    for line in text.splitlines():
        key, sep, values = line.partition(":")
        if sep:
            entries[key.strip()] = values.split()
    return entries
