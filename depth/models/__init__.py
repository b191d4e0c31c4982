"""Depth models: LapDepth and its encoders, registered by name (`depth.zoo`)."""

from depth.models.lapdepth import LapDepth
from depth.zoo import MODELS, create_model, list_models

__all__ = ["MODELS", "LapDepth", "create_model", "list_models"]
