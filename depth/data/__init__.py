"""Datasets: procedural LaneScenes (the embedded default), dead leaves, the real KITTI layout."""

from depth.data.kitti import KITTIDepth
from depth.data.scenes import LaneScenes
from kpn.data.textures import DeadLeaves

__all__ = ["DeadLeaves", "KITTIDepth", "LaneScenes"]
