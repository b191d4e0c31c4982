"""KPN (EfDeRain-style) and the dual-layer DLKPN, with a registry of named variants."""

from __future__ import annotations

from types import MappingProxyType

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from kpn.engine.precision import channels_last_on_cpu
from kpn.filtering import DEFAULT_DILATIONS, pixel_filter_dilations

PAD_MULTIPLE = 16  # four 2x poolings in the U-Net
MODES = ("full", "single", "adaptive")
# Largest gain of the degradation layer: exp(3) ~ 20 undoes a transmission x daylight product
# down to 0.05 (rainkitti's densest, at the centre of a KITTI frame: 0.12 x 0.6 ~ 0.07; the
# heavy preset's thickest fog goes lower, and what it hides is lost to 8-bit input anyway).
MAX_LOG_GAIN = 3.0
GATE_START_LOGIT = 3.0
GATE_POOLS = ("mean", "max")
# DLKPN's lean streak layer: most of a plain layer 2's time at full resolution goes to its three
# full-resolution convs, its 27-channel last decoder block and its 3x3 fusion; these shrink them.
LEAN_LAYER2 = MappingProxyType({"stem_convs": 1, "head_width": 12, "fuse_size": 1})


class PlainBlock(nn.Sequential):
    """``convs`` 3x3 conv + ReLU (three: EfDeRain's ``Basic`` without attention)."""

    def __init__(self, cin: int, cout: int, convs: int = 3) -> None:
        layers: list[nn.Module] = []
        for i in range(convs):
            layers += [
                nn.Conv2d(cin if i == 0 else cout, cout, 3, padding=1),
                nn.ReLU(inplace=True),
            ]
        super().__init__(*layers)


def _up(x: Tensor, like: Tensor) -> Tensor:
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


class KernelUNet(nn.Module):
    """U-Net predicting ``out_channels`` maps at full resolution (EfDeRain's layout).

    Encoder levels at 1, 1/2, ... 1/2^(n-1) (average-pool down); the decoder climbs back to 1/2
    with skips, and the last level is mixed by a 1x1 conv and upsampled to full resolution.
    Two knobs make a lean U-Net for DLKPN's streak layer (defaults: EfDeRain's layout):
    ``stem_convs`` convs at full resolution, and ``head_width`` channels out of the last decoder
    block (EfDeRain: ``out_channels``), which the 1x1 head then maps to ``out_channels``.
    """

    def __init__(
        self,
        cin: int,
        widths: tuple[int, ...],
        out_channels: int,
        global_context: bool = False,
        smooth_channels: int = 0,
        stem_convs: int = 3,
        head_width: int | None = None,
    ) -> None:
        super().__init__()
        # Smooth maps (e.g. fog transmission) straight from the bottleneck, upsampled: a strong
        # smoothness prior, and a short gradient path to the features that see the whole image.
        self.smooth_head = nn.Conv2d(widths[-1], smooth_channels, 1) if smooth_channels else None
        # Image-wide context at the bottleneck (mean-pooled, 1x1 conv, added back): airlight and
        # daylight are properties of the whole image that a 3x3 receptive field cannot see.
        self.context = nn.Conv2d(widths[-1], widths[-1], 1) if global_context else None
        self.encoder = nn.ModuleList(
            PlainBlock(a, b, stem_convs if level == 0 else 3)
            for level, (a, b) in enumerate(zip((cin, *widths[:-1]), widths, strict=True))
        )
        head_width = out_channels if head_width is None else head_width
        decoder, below = [], widths[-1]
        for level in range(len(widths) - 2, 0, -1):  # decode back to 1/2 resolution
            width = widths[level] if level > 1 else head_width
            decoder.append(PlainBlock(widths[level] + below, width))
            below = width
        self.decoder = nn.ModuleList(decoder)
        self.head = nn.Conv2d(head_width, out_channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        """The kernel maps, then the smooth ones if any: ``(B, out + smooth channels, H, W)``."""
        kernels, smooth = self.maps(x)
        return kernels if smooth is None else torch.cat([kernels, smooth], dim=1)

    def maps(self, x: Tensor) -> tuple[Tensor, Tensor | None]:
        """The kernel maps and the smooth maps (None without), apart.

        What :meth:`forward` returns, without the full-resolution copy that joining them costs:
        the kernels stay contiguous. Joining and re-slicing them had made DLKPN's layer 1 1.13x
        kpn_t's time; apart, 1.01x (``kpn/weights/probe_shipped.py``, 1238x374 on the CPU).
        """
        features = [self.encoder[0](channels_last_on_cpu(x))]
        for block in self.encoder[1:]:
            features.append(block(F.avg_pool2d(features[-1], 2)))
        y = features[-1]
        if self.context is not None:
            y = y + self.context(y.mean(dim=(2, 3), keepdim=True))
        smooth = None if self.smooth_head is None else _up(self.smooth_head(y).contiguous(), x)
        for block, skip in zip(self.decoder, reversed(features[1:-1]), strict=True):
            y = block(torch.cat([skip, _up(y, skip)], dim=1))
        # The 1x1 head commutes with bilinear upsampling (whose weights sum to 1), so it runs at
        # half resolution: the same maps up to rounding, a quarter of the head's cost. The maps
        # go back contiguous (NCHW), whatever the layout above: the upsampling and the per-pixel
        # filter read them a channel plane at a time (on channels-last maps the filter ran ~10x
        # slower).
        return _up(self.head(y).contiguous(), x), smooth


def pad_to_multiple(x: Tensor, multiple: int) -> Tensor:
    """Replicate-pad ``x`` at the bottom and right to a multiple of ``multiple`` in H and W."""
    pad_h, pad_w = (-x.shape[-2]) % multiple, (-x.shape[-1]) % multiple
    # An exported graph with dynamic sizes must keep the pad: skipping it would be decided once,
    # on the example input's size, and baked in.
    if pad_h or pad_w or torch.onnx.is_in_onnx_export():
        x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")
    return x


def _pad(x: Tensor) -> tuple[Tensor, tuple[int, int]]:
    return pad_to_multiple(x, PAD_MULTIPLE), (x.shape[-2], x.shape[-1])


def _check_image(x: Tensor, channels: int) -> None:
    if not isinstance(x, Tensor) or not x.is_floating_point():
        raise TypeError(
            f"x: expected a float image tensor, got {getattr(x, 'dtype', type(x).__name__)}"
        )
    if x.ndim != 4 or x.shape[1] != channels:
        raise ValueError(f"x: expected shape (B, {channels}, H, W), got {tuple(x.shape)}")


class KernelLayer(nn.Module):
    """Predict per-pixel kernels from ``guide``; apply them to ``source`` at each dilation; fuse.

    With ``affine=True`` the layer also predicts smooth maps (from the U-Net's bottleneck,
    upsampled) of a gain ``g = exp(z)`` (1 channel) and an offset ``b`` (C channels) and returns
    ``g * filtered + b``: the inverse of any degradation ``k * O + (1 - k) * L``, which is what
    RCFLane's fog (``td * O + (1 - td) * A``) and darkening (``gamma * O + (1 - gamma) * D``)
    compose to (``g = 1 / k``, ``b = -L (1 - k) / k``). A kernel sum alone is multiplicative
    and cannot remove an additive veil. Gain and offset start at 1 and 0, where both already get
    full gradients (a veil-colour form, ``L + g (x - L)``, gives the veil no gradient at g = 1).
    ``stem_convs`` and ``head_width`` shape the U-Net (:class:`KernelUNet`); ``fuse_size`` is
    the size of the conv that fuses the dilations (EfDeRain: 3).
    """

    def __init__(
        self,
        guide_channels: int,
        widths: tuple[int, ...],
        kernel_size: int,
        channels: int = 3,
        dilations: tuple[int, ...] = DEFAULT_DILATIONS,
        affine: bool = False,
        global_context: bool = False,
        stem_convs: int = 3,
        head_width: int | None = None,
        fuse_size: int = 3,
    ) -> None:
        super().__init__()
        self.dilations, self.affine = dilations, affine
        extra = 1 + channels if affine else 0  # log gain, offsets
        self.predictor = KernelUNet(
            guide_channels,
            widths,
            channels * kernel_size**2,
            global_context,
            smooth_channels=extra,
            stem_convs=stem_convs,
            head_width=head_width,
        )
        self.fuse = nn.Conv2d(
            channels * len(dilations), channels, fuse_size, padding=fuse_size // 2
        )
        self._start_as_identity(kernel_size, channels)

    @torch.no_grad()
    def _start_as_identity(self, kernel_size: int, channels: int) -> None:
        """Initialise so the layer begins as the identity: centre-tap kernels, averaged dilations.

        Training then starts from "output = input" (the rainy image's PSNR) and learns the
        correction, instead of first having to learn to reproduce the image from random kernels.
        The affine part starts at gain 1 (log gain 0) and offset 0.
        """
        head = self.predictor.head
        head.weight.mul_(0.01)
        head.bias.zero_()
        centre = (kernel_size**2) // 2
        head.bias.view(channels, kernel_size**2)[:, centre] = 1.0
        if self.predictor.smooth_head is not None:
            nn.init.zeros_(self.predictor.smooth_head.weight)
            nn.init.zeros_(self.predictor.smooth_head.bias)
        self.fuse.weight.zero_()
        self.fuse.bias.zero_()
        tap = self.fuse.kernel_size[0] // 2  # the fusion's centre tap
        for d in range(len(self.dilations)):
            for c in range(channels):
                self.fuse.weight[c, d * channels + c, tap, tap] = 1.0 / len(self.dilations)

    def forward(self, guide: Tensor, source: Tensor) -> Tensor:
        """Filter ``source`` with the kernels predicted from ``guide`` (same size, padded)."""
        kernels, smooth = self.predictor.maps(guide)
        filtered = pixel_filter_dilations(source, kernels, self.dilations)
        filtered = self.fuse(channels_last_on_cpu(filtered)).contiguous()
        if smooth is None:
            return filtered
        log_gain, offset = smooth[:, :1], smooth[:, 1:]
        gain = torch.exp(log_gain.clamp(-MAX_LOG_GAIN, MAX_LOG_GAIN))
        return torch.addcmul(offset, gain, filtered)  # gain * filtered + offset


class RainGate(nn.Module):
    """Does an image need restoring? A per-sample logit that it is rained or fogged.

    The paper's "preliminary assessment of the lane environment before inference": strided
    3x3 convs (each halves the resolution) and a pool over the image (the mean, or the maximum:
    sparse streaks leave a strong response in few places) give one logit per sample,
    ``sigmoid(logit)`` the probability that rain or fog degraded it. Trained as a classifier
    (clean against rained samples), it lets a restorer leave clean input alone even where the
    restoration itself would change it: photos unlike the training images are the common case.

    Args:
        widths: channels of the strided convs (each a 2x downsampling).
        channels: image channels.
        pool: ``"mean"`` or ``"max"`` over the image of the last conv's features.

    Shape:
        - Input: ``(B, C, H, W)``; Output: ``(B,)`` logits.

    Example:
        >>> RainGate()(torch.rand(2, 3, 40, 64)).shape
        torch.Size([2])
    """

    def __init__(
        self, widths: tuple[int, ...] = (16, 32, 64, 64, 64), channels: int = 3, pool: str = "mean"
    ) -> None:
        super().__init__()
        if pool not in GATE_POOLS:
            raise ValueError(f"pool must be one of {GATE_POOLS}, got {pool!r}")
        self.pool = pool
        layers: list[nn.Module] = []
        for cin, cout in zip((channels, *widths[:-1]), widths, strict=True):
            layers += [nn.Conv2d(cin, cout, 3, stride=2, padding=1), nn.ReLU(inplace=True)]
        self.features = nn.Sequential(*layers)
        self.head = nn.Linear(widths[-1], 1)
        # An untrained gate lets the restoration through (p = sigmoid(3) ~ 0.95): adding a gate
        # to trained weights starts from what they restore.
        nn.init.constant_(self.head.bias, GATE_START_LOGIT)

    def forward(self, x: Tensor) -> Tensor:
        """Logits that each sample of ``x`` is degraded."""
        features = self.features(x)
        pooled = features.mean(dim=(2, 3)) if self.pool == "mean" else features.amax(dim=(2, 3))
        return self.head(pooled).squeeze(1)


class KPN(nn.Module):
    """Single-layer kernel prediction network (EfDeRain).

    A U-Net of plain blocks predicts one K x K kernel per pixel and channel; the same kernels are
    applied at dilations 1, 2, 3, 4 and the four results fused by a 3x3 conv. Any H, W (padded to
    a multiple of 16 inside, cropped back); eval-mode output is clamped to [0, 1].

    Args:
        widths: U-Net widths per level (EfDeRain: 64, 128, 256, 512, 512).
        kernel_size: K (odd).
        channels: image channels.
        affine: also predict a smooth per-pixel gain and offset (see :class:`KernelLayer`);
            False is EfDeRain exactly.
        global_context: add image-wide mean-pooled features at the U-Net bottleneck.

    Shape:
        - Input: ``(B, C, H, W)`` in [0, 1]; Output: ``(B, C, H, W)``.

    Example:
        >>> KPN(widths=(8, 16, 16, 32, 32))(torch.rand(1, 3, 30, 41)).shape
        torch.Size([1, 3, 30, 41])
    """

    def __init__(
        self,
        widths: tuple[int, ...] = (32, 64, 128, 256, 256),
        kernel_size: int = 3,
        channels: int = 3,
        affine: bool = False,
        global_context: bool = False,
    ):
        super().__init__()
        if kernel_size % 2 == 0 or kernel_size < 1:
            raise ValueError(f"kernel_size: expected an odd size >= 1, got {kernel_size}")
        self.channels = channels
        self.layer = KernelLayer(
            channels,
            tuple(widths),
            kernel_size,
            channels,
            affine=affine,
            global_context=global_context,
        )

    def forward(self, x: Tensor) -> Tensor:
        """Restore ``x``."""
        _check_image(x, self.channels)
        padded, (height, width) = _pad(x)
        out = self.layer(padded, padded)[..., :height, :width]
        return out if self.training else out.clamp(0, 1)


class DLKPN(nn.Module):
    """Dual-layer KPN: a degradation layer gives ``Om``, a light streak layer refines it to ``Of``.

    Layer 1 is a KPN whose kernels are followed by a smooth per-pixel gain and offset (``affine``,
    :class:`KernelLayer`) with image-wide context: it undoes fog and darkening, which are affine
    in the image, and its stage target is RCFLane's ``o1`` (rain without fog or darkening).
    Layer 2 predicts a second, independent kernel set from ``(x, Om)`` and filters ``Om``: it
    removes the streaks.

    Modes: ``"full"`` (both layers), ``"single"`` (layer 1 only) and ``"adaptive"``: a cheap
    per-sample severity decides which samples need layer 2; near-clean inputs (severity below
    ``threshold``) skip it. The severity is the mean absolute change layer 1 made
    (``|Om - x|``), or with ``gate=True`` the gate's probability.

    With ``gate=True`` a :class:`RainGate` looks at the input first and every mode returns
    ``x + p * (restored - x)``, ``p`` the probability that the input is rained or fogged: clean
    input is left alone even where the restoration would have changed it.

    Args:
        widths: layer-1 U-Net widths.
        light_widths: layer-2 U-Net widths (small: layer 2 must stay cheap).
        lean: build layer 2 lean (:data:`LEAN_LAYER2`): one conv at full resolution instead of
            three, a 12-channel last decoder block and a 1x1 fusion of the dilations: under
            half the plain layout's conv work.
        kernel_size: K for both layers.
        mode: ``"full"``, ``"single"`` or ``"adaptive"``.
        threshold: adaptive-mode severity below which layer 2 is skipped.
        channels: image channels.
        affine: give layer 1 the gain, offset and global context (False: the first
            version, two plain kernel layers).
        gate: add a :class:`RainGate` whose probability blends input and restoration.
        gate_pool: the gate's pooling over the image, ``"mean"`` or ``"max"`` (unused without a
            gate, so that ``gate=False`` on a gated card's kwargs gives the restorer alone).
        layer2_affine: give layer 2 layer 1's smooth gain and offset and image-wide context
            (:class:`KernelLayer`), so that it can correct layer 1's brightness without spending
            kernel capacity on it: a few smooth maps from the bottleneck, little extra cost.

    Shape:
        - Input: ``(B, 3, H, W)`` in [0, 1]; Output: ``(B, 3, H, W)``.

    Example:
        >>> model = DLKPN(widths=(8, 16, 16, 32, 32), light_widths=(8, 8, 16, 16, 16))
        >>> stages = model(torch.rand(2, 3, 32, 48), return_stages=True)
        >>> sorted(stages)
        ['of', 'om', 'severity', 'used_layer2']
        >>> sorted(DLKPN(gate=True)(torch.rand(1, 3, 32, 48), return_stages=True))
        ['gate_logit', 'of', 'om', 'severity', 'used_layer2']
    """

    def __init__(
        self,
        widths: tuple[int, ...] = (32, 64, 128, 256, 256),
        light_widths: tuple[int, ...] = (8, 16, 32, 64, 64),
        kernel_size: int = 3,
        mode: str = "full",
        threshold: float = 0.02,
        channels: int = 3,
        affine: bool = True,
        gate: bool = False,
        gate_pool: str = "mean",
        lean: bool = False,
        layer2_affine: bool = False,
    ) -> None:
        super().__init__()
        if gate_pool not in GATE_POOLS:
            raise ValueError(f"gate_pool must be one of {GATE_POOLS}, got {gate_pool!r}")
        self.layer1 = KPN(widths, kernel_size, channels, affine=affine, global_context=affine)
        layout = dict(LEAN_LAYER2 if lean else {})
        if layer2_affine:
            layout |= {"affine": True, "global_context": True}
        self.layer2 = KernelLayer(
            2 * channels, tuple(light_widths), kernel_size, channels, **layout
        )
        if layer2_affine:  # silent context too: a warm start from a layer 2 without it is exact
            nn.init.zeros_(self.layer2.predictor.context.weight)
            nn.init.zeros_(self.layer2.predictor.context.bias)
        self.gate = RainGate(channels=channels, pool=gate_pool) if gate else None
        self.channels = channels
        self.threshold = threshold
        self.mode = mode

    @property
    def mode(self) -> str:
        """``"full"``, ``"single"`` or ``"adaptive"``."""
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        self._mode = _checked_mode(value)

    def _refine_severe(self, padded: Tensor, om: Tensor, use: Tensor) -> Tensor:
        """Layer 2 on the samples flagged in ``use`` only, in one batched call (one host sync)."""
        index = use.nonzero().flatten()
        if index.numel() == use.numel():
            return self.layer2(torch.cat([padded, om], dim=1), om)
        if index.numel() == 0:
            return om
        refined = self.layer2(torch.cat([padded[index], om[index]], dim=1), om[index])
        return om.index_copy(0, index, refined)

    def forward(
        self,
        x: Tensor,
        *,
        mode: str | None = None,
        return_stages: bool = False,
        gate_logit: Tensor | None = None,
    ) -> Tensor | dict[str, Tensor]:
        """Restore ``x``; with ``return_stages`` also ``om``, ``severity`` and ``used_layer2``.

        ``mode`` overrides :attr:`mode` for this call. ``"full"`` and ``"single"`` never wait for
        the device; ``"adaptive"`` reads the per-sample decision once (one host sync), since
        which samples go through layer 2 decides the work done. A gated model also returns the
        gate's ``gate_logit``; ``om`` is layer 1's image before the blend. ``gate_logit``
        ``(B,)`` gives a gated model its decision instead of running the gate on ``x``: the
        whole image's, when it is restored in tiles (:func:`kpn.inference.restore`).
        """
        mode = self.mode if mode is None else _checked_mode(mode)
        _check_image(x, self.channels)
        if gate_logit is not None:
            _check_given_gate_logit(gate_logit, x, self.gate is not None)
        padded, (height, width) = _pad(x)
        # Layer 1 through KPN's public forward: in eval mode layer 2 refines exactly the clamped
        # image that mode "single" returns (the input is padded already: no second pad).
        om = self.layer1(padded)
        if gate_logit is None and self.gate is not None:
            gate_logit = self.gate(x)
        if gate_logit is None:
            severity = (om - padded).abs().mean(dim=(1, 2, 3)).detach()
        else:
            severity = torch.sigmoid(gate_logit).detach()
        if mode == "adaptive":
            use = severity >= self.threshold
            of = self._refine_severe(padded, om, use)
        else:
            use = torch.full_like(severity, mode == "full", dtype=torch.bool)
            of = self.layer2(torch.cat([padded, om], dim=1), om) if mode == "full" else om
        om, of = om[..., :height, :width], of[..., :height, :width]
        if not self.training:
            om, of = om.clamp(0, 1), of.clamp(0, 1)
        if gate_logit is not None:  # x + p (of - x): the restoration as far as the gate trusts it
            of = torch.lerp(x, of, torch.sigmoid(gate_logit).view(-1, 1, 1, 1))
        stages = {"om": om, "of": of, "severity": severity, "used_layer2": use}
        if not return_stages:
            return of
        return stages if gate_logit is None else stages | {"gate_logit": gate_logit}


def _check_given_gate_logit(gate_logit: Tensor, x: Tensor, gated: bool) -> None:
    """A ``gate_logit`` passed to :meth:`DLKPN.forward` needs a gate and one logit per sample."""
    if not gated:
        raise ValueError("gate_logit: given to a DLKPN without a rain gate (gate=False)")
    if gate_logit.shape != x.shape[:1]:
        raise ValueError(
            f"gate_logit: expected shape ({x.shape[0]},), one per sample, "
            f"got {tuple(gate_logit.shape)}"
        )


def _checked_mode(value: str) -> str:
    if value not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {value!r}")
    return value
