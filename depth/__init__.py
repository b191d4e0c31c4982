"""depth: LapDepth, the KPNDepth framework, Eigen metrics, SILog and datasets.

Examples:
    >>> from depth import create_model, eigen_metrics
    >>> model = create_model("lapdepth_r18")
"""

from depth.framework import KPNDepth
from depth.losses import gradient_loss, silog_loss
from depth.metrics import DepthMetrics, eigen_metrics
from depth.models import LapDepth, create_model, list_models

__all__ = [
    "DepthMetrics",
    "KPNDepth",
    "LapDepth",
    "create_model",
    "eigen_metrics",
    "gradient_loss",
    "list_models",
    "silog_loss",
]
