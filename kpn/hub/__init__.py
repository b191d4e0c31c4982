"""Weights both zoos share: weight cards, SHA-256-checked loading, shipping, and `Zoo`.

``cards`` reads and checks shipped weights, ``ship`` writes them (``kpn ship``), ``zoo`` is the
registry behind `kpn.create_model` and `depth.create_model`.
"""

from kpn.hub.cards import available, card, load_pretrained, sha256, total_steps
from kpn.hub.ship import ship_weights
from kpn.hub.zoo import Zoo

__all__ = ["Zoo", "available", "card", "load_pretrained", "sha256", "ship_weights", "total_steps"]
