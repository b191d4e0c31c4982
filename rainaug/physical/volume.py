"""One field of drops for every camera of a rig and every frame of a clip.

`physical_rain` draws a sample's drops from its seed in the frame of a reference camera, at
time 0. A **view** moves them: at time ``t`` every drop has fallen ``v(D) t``, drifted ``wind
t`` and come ``speed t`` nearer (the rig drove on), and a camera at ``offset`` (metres: x right,
y down, z forward of the reference, e.g. KITTI's right camera at ``(0.54, 0, 0)``) sees it at
``(X - o_x, Y - o_y, Z - o_z)``. So a stereo pair sees each drop with the disparity ``f B / Z`` of
its own depth, and consecutive frames see the same drops fall, frame after frame.

The volume is periodic: a drop that falls out of its slice's frustum below comes back at the
top (at the same depth), one that the rig passes comes back at the slice's far end. The
reference camera's drops are drawn over a region wide enough for every camera of the rig
(``rig_width``, the largest |offset| across: `sample_drops`), so a right camera's streaks at its
right edge are drops the left one has too. Within the rig, cameras are translated (a rectified
rig); the rig itself may move and turn:

- without a ``pose`` it drives straight on at the draw's ``speed_kmh``;
- with ``pose`` (``(B, 4, 4)``, the rig's reference camera at the view's time in the world, the
  coordinates of that camera at time 0, `rainaug.core.poses`) the drops are world-fixed (they
  fall and drift) and seen from where the pose puts the rig, turned as it turns. The volume
  follows the rig: drops are folded into its frustum after the move, so it stays stationary in
  distribution on a drive of any length. The far grain turns with the rig (a texture at the
  grain's typical depth). Within the exposure a streak is still drawn with gravity along the
  camera's y and the draw's speed: a pose's pitch and roll (on KITTI < 2 degrees) tilt where
  the drops are between frames, not each 2 ms streak.

Examples:
    >>> from rainaug.physical.sampling import sample_physical
    >>> p = sample_physical(1, rain_rate=25.0, wind=0.0)
    >>> view = {"time": torch.zeros(1), "offset": torch.zeros(1, 3)}
    >>> check_view(view, 1)["offset"].shape
    torch.Size([1, 1, 3])
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from rainaug.core.poses import check_poses
from rainaug.physical.camera import Camera
from rainaug.physical.rainfall import fall_speed

MIN_VIEW_DEPTH = 0.05  # metres: nearer a view's camera (or behind it) a drop is not drawn
TYPICAL_SPEED = 6.5  # m/s: a 2 mm drop's fall (Atlas), the far grain's

__all__ = ["advance", "check_view"]


def check_view(view: object, batch: int) -> dict[str, Tensor]:
    """``{"time": (B,), "offset": (B, 3), "pose": (B, 4, 4)}`` checked, each key optional.

    Returns ``(B, 1)`` time, ``(B, 1, 3)`` offset and, when given, a ``(B, 1, 4, 4)`` pose.
    """
    if not isinstance(view, dict) or set(view) - {"time", "offset", "pose"}:
        raise TypeError(f"view: expected a dict of 'time', 'offset' and 'pose', got {view!r}")
    time = torch.as_tensor(view.get("time", torch.zeros(batch)), dtype=torch.float32)
    offset = torch.as_tensor(view.get("offset", torch.zeros(batch, 3)), dtype=torch.float32)
    if time.shape != (batch,):
        raise ValueError(f"view['time']: expected ({batch},) seconds, got {tuple(time.shape)}")
    if offset.shape != (batch, 3):
        raise ValueError(f"view['offset']: expected ({batch}, 3) metres, got {tuple(offset.shape)}")
    if not (bool(time.isfinite().all()) and bool(offset.isfinite().all())):
        raise ValueError("view: expected finite time and offset, got NaN or inf")
    checked = {"time": time.view(-1, 1), "offset": offset.view(-1, 1, 3)}
    if view.get("pose") is not None:
        pose = check_poses(view["pose"], "view['pose']", (batch,))
        checked["pose"] = pose.to(torch.float32).view(-1, 1, 4, 4)
    return checked


def _wrap(value: Tensor, low, high) -> Tensor:
    """``value`` folded into ``[low, high)`` (a periodic volume)."""
    span = high - low
    return low + torch.remainder(value - low, span)


def _in_rig(world: Tensor, p: dict, view: dict, time: Tensor) -> Tensor:
    """World points ``(B, M, 3)`` in the rig's reference camera at the view's time."""
    if "pose" not in view:  # straight on at the draw's speed
        return world - torch.stack((0 * time, 0 * time, p["speed"] * time), -1)
    pose = view["pose"].to(world)
    return (world - pose[..., :3, 3]) @ pose[:, 0, :3, :3]  # R^T (X - c), as rows


def advance(drops: list[dict], p: dict, view: dict, camera: Camera) -> list[dict]:
    """Each slice's drops as the view's camera sees them at the view's time (mid-exposure).

    ``p``: ``(B, 1)`` ``wind`` and ``speed`` (m/s); ``view``: `check_view`'s tensors on the
    drops' device. Presence, size and the slice's plan stay: the same drops, moved.
    """
    cx, cy = camera.center()
    f = camera.focal
    time = view["time"].to(drops[0]["z"])
    offset = view["offset"].to(drops[0]["z"])
    moved = []
    for part in drops:
        plan, z0 = part["plan"], part["z"]
        across, down = (part["x"] - cx) * z0 / f, (part["y"] - cy) * z0 / f
        # in the world the drops fall (Atlas) and drift (wind); the rig moves (and may turn)
        world = torch.stack(
            (across + p["wind"] * time, down + fall_speed(part["diameter"]) * time, z0), -1
        )
        rig = _in_rig(world, p, view, time)
        z = _wrap(rig[..., 2], plan.near, plan.far)  # the volume follows the rig
        # back to the reference camera's pixels, folded into the sampled region
        x = _wrap(cx + f * rig[..., 0] / z, *part["x_range"])
        y = _wrap(cy + f * rig[..., 1] / z, *part["y_range"])
        # then the view's camera, translated by its offset; a drop it has passed is not seen
        depth = z - offset[..., 2]
        ahead = depth > MIN_VIEW_DEPTH
        depth = depth.clamp(min=MIN_VIEW_DEPTH)
        x = cx + f * ((x - cx) * z / f - offset[..., 0]) / depth
        y = cy + f * ((y - cy) * z / f - offset[..., 1]) / depth
        presence = part["presence"] * ahead
        moved.append(part | {"x": x, "y": y, "z": depth, "presence": presence})
    return moved


def grain_shift(view: dict, p: dict, camera: Camera, far: float) -> Tensor:
    """``(B, 2)`` px the far grain moves in a view: its typical drop's disparity, fall and turn.

    The grain is a texture, not drops: it shifts as a whole, as a drop 2 ``far`` straight ahead
    would (turned with the rig's rotation, not moved by its travel: the grain follows the rig).
    """
    typical = 2 * far
    time, offset = view["time"].view(-1), view["offset"].view(-1, 3)
    drop = torch.stack(
        (p["wind"].view(-1) * time, TYPICAL_SPEED * time, torch.full_like(time, typical)), -1
    )
    if "pose" in view:
        drop = (drop[:, None] @ view["pose"][:, 0, :3, :3].to(drop))[:, 0]
    seen = drop - offset
    depth = seen[:, 2].clamp(min=MIN_VIEW_DEPTH)
    return camera.focal * seen[:, :2] / depth[:, None]


def rig_margin(rig_width: float, camera: Camera, near: float) -> float:
    """Pixels to the right of the image that the reference camera's drops reach for the rig."""
    if not (isinstance(rig_width, int | float) and 0 <= rig_width < math.inf):
        raise ValueError(f"rig_width: expected metres >= 0, got {rig_width!r}")
    return camera.focal * rig_width / near
