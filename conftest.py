"""Doctest collection of the packages: adapters of optional libraries are skipped without them."""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("albumentations") is None:  # the [albumentations] extra
    collect_ignore.append("rainaug/integrations/albumentations.py")
