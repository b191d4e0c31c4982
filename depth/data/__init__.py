"""Depth datasets: procedural LaneScenes (the embedded default) and the real KITTI layout."""

from depth.data.kitti import KITTIDepth
from depth.data.scenes import LaneScenes

__all__ = ["KITTIDepth", "LaneScenes"]
