"""Large CPU buffers on transparent huge pages.

A fresh 44 MB tensor (a batch of eight 1238x374 RGB float images) costs more to touch than to
compute: glibc maps every allocation over 32 MB anew on each call, and the kernel then faults it
in 4 KiB at a time (18 of the 21 ms a first copy into it takes here). Asking for 2 MiB pages
(``madvise(MADV_HUGEPAGE)``, honoured where transparent huge pages are ``always`` or ``madvise``)
cuts that to about 4 ms. Elsewhere, and for smaller buffers, which glibc reuses, it is
``torch.empty``.
"""

from __future__ import annotations

import mmap

import torch
from torch import Tensor

# glibc's largest mmap threshold (64-bit): a buffer this large is fresh pages on every call
_FRESH_PAGES_FROM = 32 << 20
_HUGE_PAGES = hasattr(mmap, "MADV_HUGEPAGE") and hasattr(mmap, "MAP_PRIVATE")


def empty(shape: tuple[int, ...], dtype: torch.dtype, *, at_least: int = _FRESH_PAGES_FROM):
    """An uninitialised contiguous CPU tensor, on huge pages from ``at_least`` bytes on.

    Such a tensor cannot grow its storage (``resize_`` to more elements raises), like any
    ``torch.frombuffer`` tensor; everything else (views, ``share_memory_``, pickling into
    DataLoader workers) is as usual, and the pages are unmapped when the last view goes.
    """
    nbytes = torch.Size(shape).numel() * dtype.itemsize
    if not _HUGE_PAGES or nbytes < max(at_least, 1):
        return torch.empty(shape, dtype=dtype)
    pages = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    pages.madvise(mmap.MADV_HUGEPAGE)
    return torch.frombuffer(pages, dtype=dtype).view(shape)


def empty_like(x: Tensor) -> Tensor:
    """`empty` shaped as ``x`` where ``x`` is a contiguous CPU tensor, else ``torch.empty_like``."""
    if x.device.type != "cpu" or not x.is_contiguous() or x.requires_grad:
        return torch.empty_like(x)
    return empty(tuple(x.shape), x.dtype)
