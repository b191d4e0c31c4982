"""ResNet / ResNeXt encoders written in the project (no torchvision), truncated after layer3.

Module names follow torchvision/timm (``conv1, bn1, layer1.0.conv1, ..., downsample.0``), so
ImageNet weights load from timm when it is installed. LapDepth's level-5 decoder reads four
features: after the stem ReLU (1/2), layer1 (1/4), layer2 (1/8) and layer3 (1/16).
"""

from __future__ import annotations

from collections.abc import Callable

from torch import Tensor, nn

NormFactory = Callable[[int], nn.Module]


def norm_factory(norm: str) -> NormFactory:
    """``"bn"`` (BatchNorm) or ``"gn"`` (GroupNorm, 16 channels a group as in LapDepth)."""
    if norm == "bn":
        return nn.BatchNorm2d
    if norm == "gn":
        return lambda channels: nn.GroupNorm(max(1, channels // 16), channels)
    raise ValueError(f"norm: expected 'bn' or 'gn', got {norm!r}")


class BasicBlock(nn.Module):
    """ResNet-18/34 block: two 3x3 convs."""

    expansion = 1

    def __init__(
        self, inplanes: int, planes: int, stride: int, norm: NormFactory, **_: int
    ) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = norm(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = norm(planes)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = _shortcut(inplanes, planes, stride, norm)

    def forward(self, x: Tensor) -> Tensor:
        """Run the module (see the class docstring for shapes)."""
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + (x if self.downsample is None else self.downsample(x)))


class Bottleneck(nn.Module):
    """ResNet-50 / ResNeXt block: 1x1 reduce, grouped 3x3, 1x1 expand (x4)."""

    expansion = 4

    def __init__(
        self,
        inplanes: int,
        planes: int,
        stride: int,
        norm: NormFactory,
        groups: int = 1,
        base_width: int = 64,
    ) -> None:
        super().__init__()
        width = int(planes * base_width / 64) * groups
        self.conv1 = nn.Conv2d(inplanes, width, 1, bias=False)
        self.bn1 = norm(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, groups=groups, bias=False)
        self.bn2 = norm(width)
        self.conv3 = nn.Conv2d(width, planes * 4, 1, bias=False)
        self.bn3 = norm(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = _shortcut(inplanes, planes * 4, stride, norm)

    def forward(self, x: Tensor) -> Tensor:
        """Run the module (see the class docstring for shapes)."""
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + (x if self.downsample is None else self.downsample(x)))


def _shortcut(inplanes: int, outplanes: int, stride: int, norm: NormFactory) -> nn.Module | None:
    if stride == 1 and inplanes == outplanes:
        return None
    return nn.Sequential(nn.Conv2d(inplanes, outplanes, 1, stride, bias=False), norm(outplanes))


# name: (block, blocks per layer 1-3, groups, width per group, timm name)
ENCODER_SPECS = {
    "resnet18": (BasicBlock, (2, 2, 2), 1, 64, "resnet18"),
    "resnet34": (BasicBlock, (3, 4, 6), 1, 64, "resnet34"),
    "resnet50": (Bottleneck, (3, 4, 6), 1, 64, "resnet50"),
    "resnext50": (Bottleneck, (3, 4, 6), 32, 4, "resnext50_32x4d"),
    "resnext101": (Bottleneck, (3, 4, 23), 32, 8, "resnext101_32x8d"),
}


class ResNetEncoder(nn.Module):
    """A ResNet/ResNeXt up to layer3, returning the four LapDepth features.

    Args:
        arch: one of `ENCODER_SPECS`.
        norm: ``"bn"`` or ``"gn"``.
        pretrained: load ImageNet weights through timm (must be installed).

    Shape:
        - Input: ``(B, 3, H, W)``, H and W multiples of 16.
        - Output: four maps at 1/2, 1/4, 1/8, 1/16 with `channels` channels.
    """

    def __init__(self, arch: str = "resnet50", norm: str = "bn", pretrained: bool = False) -> None:
        super().__init__()
        if arch not in ENCODER_SPECS:
            raise ValueError(f"arch: expected one of {sorted(ENCODER_SPECS)}, got {arch!r}")
        block, depths, groups, width, self.timm_name = ENCODER_SPECS[arch]
        make_norm, self.norm = norm_factory(norm), norm
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = make_norm(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        inplanes, layers = 64, []
        for i, (planes, blocks) in enumerate(zip((64, 128, 256), depths, strict=True)):
            stride = 1 if i == 0 else 2
            stage = []
            for j in range(blocks):
                stage.append(
                    block(
                        inplanes,
                        planes,
                        stride if j == 0 else 1,
                        make_norm,
                        groups=groups,
                        base_width=width,
                    )
                )
                inplanes = planes * block.expansion
            layers.append(nn.Sequential(*stage))
        self.layer1, self.layer2, self.layer3 = layers
        self.channels = (64, 64 * block.expansion, 128 * block.expansion, 256 * block.expansion)
        if pretrained:
            self.load_timm_weights()

    def load_timm_weights(self) -> None:
        """Copy ImageNet weights from timm's model of the same architecture."""
        try:
            import timm
        except ImportError as error:
            raise ImportError(
                "encoder_pretrained=True loads ImageNet weights through timm: pip install timm "
                "(the weights are downloaded on first use)"
            ) from error
        self.load_imagenet_state(timm.create_model(self.timm_name, pretrained=True).state_dict())

    def load_imagenet_state(self, source: dict[str, Tensor]) -> None:
        """Load a timm ResNet/ResNeXt state dict: every key of ours must be there, shape for shape.

        Only the parts we do not have (``layer4``, ``fc``) may be left over; anything else, a
        missing key or a shape mismatch raises, naming the keys, instead of loading silently
        less. The GroupNorm variant is refused: ImageNet's BatchNorm statistics and affine
        weights do not carry over to GroupNorm.
        """
        if self.norm != "bn":
            raise ValueError(
                f"pretrained: ImageNet weights are BatchNorm weights; norm={self.norm!r} "
                "cannot take them (train the GroupNorm variant from scratch)"
            )
        own = self.state_dict()
        missing = sorted(set(own) - set(source))
        extra = sorted(k for k in set(source) - set(own) if not k.startswith(("layer4.", "fc.")))
        shapes = sorted(k for k in own if k in source and source[k].shape != own[k].shape)
        if missing or extra or shapes:
            raise ValueError(
                f"pretrained: {self.timm_name} does not fit (missing {missing[:5]}, unexpected "
                f"{extra[:5]}, other shapes {shapes[:5]})"
            )
        self.load_state_dict({k: source[k] for k in own})

    def forward(self, x: Tensor) -> list[Tensor]:
        """Run the module (see the class docstring for shapes)."""
        stem = self.relu(self.bn1(self.conv1(x)))
        f1 = self.layer1(self.maxpool(stem))
        f2 = self.layer2(f1)
        return [stem, f1, f2, self.layer3(f2)]
