"""Datasets: procedural LaneScenes (the embedded default), dead leaves, KITTI and DrivingStereo."""

from depth.data.drivingstereo import DrivingStereoWeather
from depth.data.kitti import KITTIDepth
from depth.data.scenes import LaneScenes
from kpn.data.textures import DeadLeaves

__all__ = ["DeadLeaves", "DrivingStereoWeather", "KITTIDepth", "LaneScenes"]
