"""LaneScenes: procedural driving scenes with exact metric depth, rendered in batch with torch.

A KITTI-like pinhole camera (1.65 m above a flat road, focal 721.5 px at 1242 px wide, scaled
with the image) looks down a straight road with dashed lane markings, kerbs and pavements,
buildings and walls, parked and moving vehicles, poles, and sky. Depth is the camera z of the
first hit, computed exactly: ray-plane for the road, ray-box (slab test) for everything else.
Sky, and ground farther than ``max_depth``, have depth 0 (invalid, like missing LiDAR).

Every scene is drawn from its own generator, seeded by ``(seed, index)``, so a scene never
depends on the batch it is rendered in, and the whole batch is rendered at once on any device.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor
from torch.utils.data import Dataset

from depth.data.layout import (
    CAMERA_HEIGHT,
    DASH_LENGTH,
    DASH_PERIOD,
    EXPOSURE_RANGE,
    FACADE_STYLES,
    KIND_BUILDING,
    KIND_VEHICLE,
    LANE_WIDTH,
    MARK_WIDTH,
    SKY_STRIDE,
    sample_scene,
    stack_scenes,
)
from kpn.data.textures import brick_mortar, fractal_noise
from rainaug.core.kitti import KITTI_FOCAL, KITTI_IMAGE_SIZE, KITTI_PRINCIPAL_POINT
from rainaug.physical.camera import Camera


def camera_intrinsics(
    height: int, width: int, camera: Camera | None = None
) -> tuple[float, float, float]:
    """``(focal, cy, cx)`` of the scenes' camera for ``height x width`` images.

    ``camera`` (a `rainaug.Camera`) is scaled as `Camera.scaled_to` scales it. None: KITTI's
    camera (`rainaug.core.kitti`) with each axis of the principal point scaled by its own side,
    as every scene of this library has been rendered (the shipped depth weights saw these).
    """
    if camera is not None:
        scaled = camera.scaled_to(height, width)
        cx, cy = scaled.center()
        return scaled.focal, cy, cx
    (kitti_height, kitti_width), (cx, cy) = KITTI_IMAGE_SIZE, KITTI_PRINCIPAL_POINT
    return KITTI_FOCAL * width / kitti_width, cy * height / kitti_height, cx * width / kitti_width


def _safe(d: Tensor) -> Tensor:
    """Direction components away from zero, so slab divisions give +-inf-like values, not NaN."""
    tiny = 1e-9
    return torch.where(d.abs() < tiny, torch.full_like(d, tiny), d)


def _slab_near(box: Tensor, inverse: list[Tensor]) -> tuple[list[Tensor], Tensor]:
    """Per-axis entry distances and the exit distance of rays from the origin into ``box``."""
    near, far = [], None
    for a in range(3):
        t1, t2 = box[:, a] * inverse[a], box[:, a + 3] * inverse[a]
        near.append(torch.minimum(t1, t2))
        exit_ = torch.maximum(t1, t2)
        far = exit_ if far is None else torch.minimum(far, exit_)
    return near, far


def _ray_boxes(directions: tuple[Tensor, Tensor, Tensor], boxes: Tensor, t_road: Tensor):
    """First hit among the boxes (slab test, camera at the origin) or the road.

    Returns ``t`` (camera z of the hit, inf for none), ``slot`` (box index + 1, 0 for road/sky)
    and ``axis`` (0/1/2: the axis of the hit face's normal).
    """
    inverse = [1 / _safe(d) for d in directions]
    t, slot = t_road.clone(), torch.zeros_like(t_road, dtype=torch.long)
    in_use = (boxes[..., 5] > 0).any(0).tolist()  # slots empty in every scene are skipped
    for n in range(boxes.shape[1]):  # over the box slots of a scene, never over the batch
        if not in_use[n]:
            continue
        near_axes, far = _slab_near(boxes[:, n].view(-1, 6, 1, 1), inverse)
        near = torch.maximum(torch.maximum(near_axes[0], near_axes[1]), near_axes[2])
        hit = (near <= far) & (near > 0) & (near < t)
        t = torch.where(hit, near, t)
        slot = torch.where(hit, n + 1, slot)
    # The face hit is the axis whose slab the ray entered last; recomputed for the winning box only.
    index = (slot - 1).clamp_min(0).flatten(1)
    winner = torch.gather(boxes, 1, index[..., None].expand(-1, -1, 6)).transpose(1, 2)
    near_axes, _ = _slab_near(winner.reshape(-1, 6, *slot.shape[1:]), inverse)
    axis = torch.stack(near_axes).argmax(0)
    return t, slot, axis


def _frac(x: Tensor) -> Tensor:
    return x - torch.floor(x)


def render_scenes(
    scenes: dict[str, Tensor],
    height: int,
    width: int,
    max_depth: float = 80.0,
    camera: Camera | None = None,
    vehicles: bool = False,
):
    """Render a batch of scenes: images ``(B, 3, H, W)`` in [0, 1], depth ``(B, 1, H, W)`` in m.

    ``camera``: the intrinsics (`camera_intrinsics`; None: KITTI's); ``vehicles``: also return
    the ``(B, 1, H, W)`` mask of the vehicles' pixels (where spray comes from).
    """
    device = scenes["boxes"].device
    focal, cy, cx = camera_intrinsics(height, width, camera)
    rows = ((torch.arange(height, device=device, dtype=torch.float32) - cy) / focal).view(1, -1, 1)
    cols = ((torch.arange(width, device=device, dtype=torch.float32) - cx) / focal).view(1, 1, -1)
    cos, sin = torch.cos(scenes["yaw"]).view(-1, 1, 1), torch.sin(scenes["yaw"]).view(-1, 1, 1)
    # Camera ray (cols, rows, 1) turned into the road's frame by the yaw; t stays the camera z.
    shape = (cos.shape[0], height, width)
    dx = (cos * cols + sin).expand(shape)
    dy = rows.expand(shape)
    dz = (cos - sin * cols).expand(shape)
    t_road = torch.where(rows > 0, CAMERA_HEIGHT / rows.clamp_min(1e-9), math.inf).expand_as(dx)
    origin = _camera_origin(scenes)  # None, or (B, 3) metres in the road frame
    boxes = scenes["boxes"]
    if origin is not None:  # the world stays, the camera moves: boxes seen from where it is
        boxes = boxes - torch.cat((origin, origin), -1)[:, None]
    t, slot, axis = _ray_boxes((dx, dy, dz), boxes, t_road)
    px, py, pz = t * dx, t * dy, t * dz  # hit points in the road frame (garbage where t = inf)
    px, py, pz = (torch.where(torch.isfinite(t), p, 0.0) for p in (px, py, pz))
    if origin is not None:  # textures are the world's: shade at world coordinates
        px, pz = px + origin[:, 0].view(-1, 1, 1), pz + origin[:, 2].view(-1, 1, 1)

    footprint = torch.where(torch.isfinite(t), t, 1e4) / focal  # metres per pixel at the hit
    noise = _surface_noise(scenes, slot, axis, (px, py, pz), footprint)
    ground = _shade_ground(scenes, px, pz, noise)
    objects = _shade_objects(scenes, slot, axis, (px, py, pz), (dx, dy, dz), noise)
    colour = torch.where((slot > 0).unsqueeze(1), objects, ground)
    sky = _sky(scenes, rows, cols, dx.shape, 1 / focal)
    haze = (1 - torch.exp(-t.clamp_max(1e4) / 250)).unsqueeze(1)
    horizon = scenes["sky_horizon"].view(-1, 3, 1, 1)
    colour = torch.lerp(colour, horizon, haze)
    image = torch.where(torch.isfinite(t).unsqueeze(1), colour, sky)
    image = (
        image * (scenes["exposure"].view(-1, 1, 1, 1) * scenes["tint"].view(-1, 3, 1, 1))
    ).clamp(0, 1)
    depth = torch.where(torch.isfinite(t) & (t < max_depth), t, 0.0).unsqueeze(1)
    if not vehicles:
        return image, depth
    kinds = torch.cat((torch.zeros_like(scenes["kinds"][:, :1]), scenes["kinds"]), dim=1)
    hit = kinds.gather(1, slot.flatten(1)).view_as(slot) == KIND_VEHICLE
    return image, depth, hit.unsqueeze(1).to(image.dtype)


def _camera_origin(scenes: dict[str, Tensor]) -> Tensor | None:
    """The camera's place in the road frame, ``(B, 3)``; None when it has not moved.

    ``travel`` m along the road, then ``baseline`` m to its own right (a rig's right camera).
    """
    travel, baseline = scenes.get("travel"), scenes.get("baseline")
    if travel is None and baseline is None:
        return None
    yaw = scenes["yaw"]
    travel = torch.zeros_like(yaw) if travel is None else travel
    baseline = torch.zeros_like(yaw) if baseline is None else baseline
    # the camera's x axis in the road frame is (cos yaw, 0, -sin yaw)
    return torch.stack((baseline * torch.cos(yaw), torch.zeros_like(yaw),
                        travel - baseline * torch.sin(yaw)), -1)  # fmt: skip


def _surface_coordinates(slot, axis, points) -> tuple[Tensor, Tensor]:
    """2-D texture coordinates (m) of every hit: (x, z) on the road and box tops, facade axes."""
    px, py, pz = points
    along = torch.where(axis == 0, pz, px)  # side faces run along z, front faces along x
    on_box = slot > 0
    u = torch.where(on_box & (axis != 1), along, px)
    v = torch.where(on_box & (axis != 1), CAMERA_HEIGHT - py, pz)
    return u, v


def _surface_noise(scenes, slot, axis, points, footprint) -> dict[str, Tensor]:
    """One fine and one coarse noise field for every surface, each with its own seed.

    Evaluated once for the whole image (ground and boxes together), which keeps the texturing
    cheap next to a training step.
    """
    u, v = _surface_coordinates(slot, axis, points)
    ground_slot = scenes["surface_seed"].shape[1] - 1
    seed = torch.gather(
        scenes["surface_seed"], 1, torch.where(slot > 0, slot - 1, ground_slot).flatten(1)
    ).view_as(slot)
    return {
        "grain": fractal_noise(u, v, seed, 4.0, 3, footprint),  # aggregate, stone, ~25 cm down
        "patches": fractal_noise(u, v, seed + 7, 0.3, 1, footprint),  # repairs, stains, reflections
        "u": u,
        "v": v,
        "footprint": footprint,
    }


def _shade_ground(scenes: dict[str, Tensor], px: Tensor, pz: Tensor, noise) -> Tensor:
    """Grainy, patched asphalt with lane markings on the road; foliage beyond the pavements."""
    half = scenes["half_road"].view(-1, 1, 1)
    grain, patches = noise["grain"], noise["patches"]
    asphalt = scenes["asphalt"].view(-1, 3, 1, 1) * (
        1 + (0.3 * grain + 0.25 * patches).unsqueeze(1)
    )
    to_line = (px - LANE_WIDTH * torch.round(px / LANE_WIDTH)).abs()
    on_road = px.abs() <= half + MARK_WIDTH
    edge = (px.abs() - half).abs() < MARK_WIDTH / 2
    dashed = (to_line < MARK_WIDTH / 2) & (_frac(pz / DASH_PERIOD) < DASH_LENGTH / DASH_PERIOD)
    mark = (on_road & (edge | dashed)).unsqueeze(1)
    centre = (px.abs() < MARK_WIDTH).unsqueeze(1) & scenes["yellow_centre"].view(-1, 1, 1, 1)
    paint = torch.where(
        centre, torch.tensor([0.85, 0.7, 0.2], device=px.device).view(1, 3, 1, 1), 0.9
    ) * (1 + 0.15 * grain.unsqueeze(1))
    road = torch.where(mark, paint, asphalt)
    leaves = grain.unsqueeze(1)
    green = torch.tensor([0.3, 0.36, 0.2], device=px.device).view(1, 3, 1, 1)
    brown = torch.tensor([0.36, 0.3, 0.2], device=px.device).view(1, 3, 1, 1)
    foliage = torch.lerp(green, brown, (0.5 + patches.unsqueeze(1)).clamp(0, 1)) * (
        1 + 0.6 * leaves
    )
    return torch.where(on_road.unsqueeze(1) | (px.abs() < half + 4).unsqueeze(1), road, foliage)


def _shade_objects(scenes, slot, axis, points, directions, noise) -> Tensor:
    """Box colours with Lambert shading, brick/panel/plaster facades, windows, textured stone."""
    px, py, pz = points
    index = (slot - 1).clamp_min(0)
    base = torch.gather(scenes["colours"], 1, index.flatten(1)[..., None].expand(-1, -1, 3))
    base = base.transpose(1, 2).reshape(-1, 3, *slot.shape[1:])
    kind = torch.gather(scenes["kinds"], 1, index.flatten(1)).view_as(slot)
    # Face normal: along the hit axis, facing back toward the camera.
    normal = torch.stack(
        [(axis == a).float() * -torch.sign(d) for a, d in enumerate(directions)], dim=1
    )
    light = (normal * scenes["sun"].view(-1, 3, 1, 1)).sum(1, keepdim=True).clamp_min(0)
    shaded = base * (0.45 + 0.55 * light)
    height_above_road = CAMERA_HEIGHT - py
    along = torch.where(axis == 0, pz, px)  # facade coordinate of side faces
    windows = (
        (kind == KIND_BUILDING)
        & (axis != 1)
        & (_frac(along / 3.0) > 0.2)
        & (_frac(along / 3.0) < 0.75)
        & (_frac(height_above_road / 3.2) > 0.35)
        & (_frac(height_above_road / 3.2) < 0.8)
        & (height_above_road > 1.2)
    )
    box_top = torch.gather(scenes["boxes"][..., 1], 1, index.flatten(1)).view_as(slot)
    glass_band = (kind == KIND_VEHICLE) & (axis != 1) & (py - box_top < 0.5)
    joints = _facade_joints(scenes, kind, index, noise["u"], noise["v"], noise["footprint"])
    shaded = shaded * (1 + 0.18 * noise["grain"].unsqueeze(1)) * (1 + 0.35 * joints.unsqueeze(1))
    reflection = noise["patches"]
    glass = torch.tensor([0.12, 0.15, 0.2], device=px.device).view(1, 3, 1, 1) * (
        1 + 0.8 * reflection.unsqueeze(1).clamp_min(0)
    )
    return torch.where((windows | glass_band).unsqueeze(1), glass, shaded)


def _facade_joints(scenes, kind, index, along, up, footprint) -> Tensor:
    """Joints of each building's facade style (1 on a joint), faded with distance."""
    style = torch.gather(scenes["facade_style"], 1, index.flatten(1)).view_as(kind)
    joints = torch.zeros_like(along)
    for code, spec in enumerate(FACADE_STYLES):
        if spec is None:
            continue
        size, width = spec
        visible = (width / footprint - 0.25).clamp(0, 1)  # a joint much thinner than a pixel fades
        lines = brick_mortar(along, up, size, width) * visible
        joints = torch.where((kind == KIND_BUILDING) & (style == code), lines, joints)
    return joints


def _sky(
    scenes: dict[str, Tensor], rows: Tensor, cols: Tensor, shape: torch.Size, footprint: float
) -> Tensor:
    """Vertical gradient from the horizon colour to the zenith, with fractal clouds."""
    up = (-rows / 0.35).clamp(0, 1).expand(shape).unsqueeze(1)
    gradient = torch.lerp(
        scenes["sky_horizon"].view(-1, 3, 1, 1), scenes["sky_top"].view(-1, 3, 1, 1), up**0.7
    )
    seed = scenes["surface_seed"][:, -1].view(-1, 1, 1) + 17
    # Clouds are smooth: computed on a grid 4x coarser, then upsampled (a sixteenth of the work).
    u = cols[..., ::SKY_STRIDE].expand(shape[0], -1, -1)
    v = rows[:, ::SKY_STRIDE] * 2.5  # clouds are wider than tall
    u, v = torch.broadcast_tensors(u, v)
    density = fractal_noise(u, v, seed, 3.0, 3, torch.full_like(u, footprint * SKY_STRIDE))
    cover = scenes["cloud_cover"].view(-1, 1, 1)
    clouds = ((density + cover - 0.5) * 2.5).clamp(0, 1).unsqueeze(1)
    clouds = F.interpolate(clouds, size=shape[-2:], mode="bilinear", align_corners=False)
    cloud_colour = torch.ones_like(gradient) * (0.95 - 0.25 * cover.view(-1, 1, 1, 1))
    return torch.lerp(gradient, cloud_colour, clouds * up.clamp_min(0.2))


class LaneScenes(Dataset):
    """Procedural road scenes with exact depth: the embedded default dataset (no download).

    Args:
        length: number of scenes.
        size: ``(H, W)``; the camera is scaled to it.
        seed: scene family; scene ``i`` of a seed is always the same.
        max_depth: farther ground counts as invalid (0), like missing LiDAR returns.
        exposure: ``(low, high)`` camera exposure factors (default `EXPOSURE_RANGE`);
            each scene's draw is mapped into it, so the scenes are the same but for their
            brightness. ``(1.0, 1.0)`` fixes it: RCFLane's darkening then is the only cause of a
            dark frame, which makes it identifiable for a restorer.
        camera: the camera the scenes are seen through (a `rainaug.Camera`, so physical rain
            and the scenes share one); None: KITTI's (`camera_intrinsics`).

    Shape:
        - ``dataset[i]``: image ``(3, H, W)`` in [0, 1], depth ``(1, H, W)`` in m (0 = invalid).

    Examples:
        >>> scenes = LaneScenes(4, size=(64, 208))
        >>> image, depth = scenes[0]
        >>> image.shape, depth.shape
        (torch.Size([3, 64, 208]), torch.Size([1, 64, 208]))
        >>> images, depths = scenes.batch([0, 1, 2])  # rendered together, same scenes
    """

    def __init__(
        self,
        length: int,
        size: tuple[int, int] = KITTI_IMAGE_SIZE,
        seed: int = 0,
        max_depth: float = 80.0,
        exposure: tuple[float, float] = EXPOSURE_RANGE,
        camera: Camera | None = None,
    ):
        if camera is not None and not isinstance(camera, Camera):
            raise TypeError(f"camera: expected a rainaug.Camera, got {type(camera).__name__}")
        self.camera = camera
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise ValueError(f"length: expected a positive int, got {length!r}")
        if not (
            isinstance(size, tuple | list) and len(size) == 2 and all(int(s) >= 16 for s in size)
        ):
            raise ValueError(f"size: expected (H, W) with both >= 16, got {size!r}")
        if not (isinstance(exposure, tuple | list) and len(exposure) == 2):
            raise ValueError(f"exposure: expected a (low, high) pair, got {exposure!r}")
        low, high = (float(v) for v in exposure)
        if not 0 < low <= high:
            raise ValueError(f"exposure: expected 0 < low <= high, got {exposure!r}")
        self.exposure = (low, high)
        self.length, self.size, self.seed, self.max_depth = (
            length,
            tuple(int(s) for s in size),
            seed,
            max_depth,
        )

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, index: int) -> tuple[Tensor, Tensor]:
        images, depths = self.batch([index])
        return images[0], depths[0]

    def sequence(self, indices, frames: int, speed_kmh: float = 50.0, interval: float = 0.1,
                 device: torch.device | str | None = None):  # fmt: skip
        """Scenes ``indices`` seen while driving along the road: a clip per scene.

        Returns images ``(B, T, 3, H, W)``, depth ``(B, T, 1, H, W)`` and the camera's position at
        each frame in the first frame's camera coordinates, ``(B, T, 3)`` metres (x right, y
        down, z forward): it drives ``speed_kmh`` along the road, which the camera sees turned
        by the scene's yaw. The world (buildings, parked and moving vehicles alike) stands still.

        Examples:
            >>> clip, depth, position = LaneScenes(2, size=(48, 160)).sequence([0, 1], frames=3)
            >>> clip.shape, position.shape
            (torch.Size([2, 3, 3, 48, 160]), torch.Size([2, 3, 3]))
        """
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
            raise ValueError(f"frames: expected an int >= 1, got {frames!r}")
        if not (speed_kmh >= 0 and interval > 0):
            raise ValueError(
                f"speed_kmh/interval: expected >= 0 and > 0, got {speed_kmh}, {interval}"
            )
        indices = [int(i) for i in indices]
        scenes = stack_scenes([sample_scene(self.seed, i) for i in indices], device)
        step = speed_kmh / 3.6 * interval
        shots = []
        for k in range(frames):
            moved = scenes | {"travel": torch.full_like(scenes["yaw"], k * step)}
            shots.append(render_scenes(moved, *self.size, max_depth=self.max_depth,
                                       camera=self.camera))  # fmt: skip
        images, depth = (torch.stack(parts, 1) for parts in zip(*shots, strict=True))
        # the road's z axis in camera coordinates: (-sin yaw, 0, cos yaw)
        yaw = scenes["yaw"].view(-1, 1)
        along = torch.stack((-torch.sin(yaw), torch.zeros_like(yaw), torch.cos(yaw)), -1)
        steps = torch.arange(frames, device=yaw.device, dtype=yaw.dtype).view(1, -1, 1) * step
        return images, depth, along * steps

    def stereo(self, indices, baseline: float = 0.54, device: torch.device | str | None = None):
        """Scenes ``indices`` seen by a stereo rig: the left camera's view, a right one.

        Returns left and right images ``(B, 3, H, W)`` and their depths ``(B, 1, H, W)``; the
        right camera sits ``baseline`` m to the left one's right (KITTI: 0.54), so a point at
        depth Z is ``f baseline / Z`` px further left in the right image.

        Examples:
            >>> left, right, depth, depth_right = LaneScenes(2, size=(48, 160)).stereo([0, 1])
            >>> left.shape == right.shape, torch.equal(left, right)
            (True, False)
        """
        if not (isinstance(baseline, int | float) and 0 < baseline < 10):
            raise ValueError(f"baseline: expected metres in (0, 10), got {baseline!r}")
        scenes = stack_scenes([sample_scene(self.seed, int(i)) for i in indices], device)
        size, options = self.size, {"max_depth": self.max_depth, "camera": self.camera}
        left, depth = render_scenes(scenes, *size, **options)
        shifted = scenes | {"baseline": torch.full_like(scenes["yaw"], float(baseline))}
        right, depth_right = render_scenes(shifted, *size, **options)
        return left, right, depth, depth_right

    def batch(self, indices, device: torch.device | str | None = None, vehicles: bool = False):
        """Render scenes ``indices`` together on ``device``: ``(B, 3, H, W)``, ``(B, 1, H, W)``.

        ``vehicles=True`` also returns the ``(B, 1, H, W)`` mask of the vehicles' pixels.
        """
        indices = [int(i) for i in (indices.tolist() if isinstance(indices, Tensor) else indices)]
        for i in indices:
            if not 0 <= i < self.length:
                raise IndexError(f"index: expected 0 <= index < {self.length}, got {i}")
        scenes = stack_scenes([sample_scene(self.seed, i) for i in indices], device)
        if self.exposure != EXPOSURE_RANGE:  # the same draw, mapped into the asked range
            (low, high), (drawn_low, drawn_high) = self.exposure, EXPOSURE_RANGE
            share = (scenes["exposure"] - drawn_low) / (drawn_high - drawn_low)
            scenes["exposure"] = low + share * (high - low)
        return render_scenes(scenes, *self.size, max_depth=self.max_depth, camera=self.camera,
                             vehicles=vehicles)  # fmt: skip
