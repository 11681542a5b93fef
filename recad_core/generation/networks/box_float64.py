"""The box denoiser in float64, as both backends run it, so that ONNX Runtime and torch give
the same boxes: in float32 one call already differs by about 2e-6 between them, and the
sampling steps carry that to 1e-5 in the boxes; in float64 the two agree to about 1e-13, so
their outputs, rounded to the float32 the sampling loop runs in, are the same numbers.

ONNX Runtime's CPU provider has no float64 `Erf` (the exact GELU of the transformer layers)
and computes diffusers' timestep sinusoid in float32, so the copy replaces both with float64
formulas that the exporter writes as plain arithmetic. Training and the saved weights stay
float32; the copy is made where the networks are loaded and exported.
"""

from __future__ import annotations

import copy
import math

import torch
from diffusers.models.embeddings import Timesteps
from torch import nn

#: erf(z) for z >= ERF_TOP is 1 in float64 (erfc(6) is 2e-17).
ERF_TOP = 6.0
_T_LOW = 2.0 / (2.0 + ERF_TOP)
#: erfcx(z) = exp(z^2) erfc(z) on [0, ERF_TOP] as a polynomial in s, where t = 2 / (2 + z)
#: maps [0, ERF_TOP] onto [_T_LOW, 1] and s maps that onto [-1, 1]; lowest degree first. A
#: least-squares Chebyshev fit of degree 20 (numpy.polynomial.chebyshev.chebfit on 400,001
#: evenly spaced z, reference math.erfc), converted to powers of s: erf = 1 - exp(-z^2) erfcx
#: is then within 4e-15 of math.erf everywhere (tests/test_onnx.py checks it).
ERFCX_POWERS = (
    0.37853741692924037, 0.42218758361344405, 0.16940759095443786, 0.032993429477886825,
    -0.0016702444036032253, -0.001665364364923782, 0.00013358426068439398, 0.00010054187595134,
    -2.270012274806429e-05, -4.271001951442905e-06, 2.8380575107129762e-06, -2.826535382518385e-07,
    -1.9828275415751026e-07, 8.69658629233671e-08, -6.553500648999119e-09, -7.810230935343731e-09,
    3.3232329003093155e-09, -4.861777166637482e-11, -2.4477907042830466e-10, 4.5848868450061715e-11,
    -1.745256090475382e-11,
)


def erf(x: torch.Tensor) -> torch.Tensor:
    """erf in the precision of `x`, from Exp, Div and polynomial arithmetic only."""
    z = x.abs().clamp(max=ERF_TOP)
    s = (2.0 * (2.0 / (2.0 + z)) - (1.0 + _T_LOW)) / (1.0 - _T_LOW)
    erfcx = torch.full_like(z, ERFCX_POWERS[-1])
    for power in reversed(ERFCX_POWERS[:-1]):
        erfcx = erfcx * s + power
    return torch.sign(x) * (1.0 - torch.exp(-z * z) * erfcx)


class Gelu(nn.Module):
    """The exact GELU, x Phi(x), with `erf` above."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return 0.5 * x * (1.0 + erf(x * math.sqrt(0.5)))


class Sinusoid(nn.Module):
    """diffusers' `Timesteps` embedding computed in float64 (diffusers computes it in float32)."""

    def __init__(self, timesteps: Timesteps, max_period: int = 10000):
        super().__init__()
        self.channels, self.flip = timesteps.num_channels, timesteps.flip_sin_to_cos
        self.shift, self.scale, self.max_period = timesteps.downscale_freq_shift, timesteps.scale, max_period

    def forward(self, timesteps: torch.Tensor) -> torch.Tensor:
        half = self.channels // 2
        exponent = -math.log(self.max_period) * torch.arange(half, dtype=torch.float64) / (half - self.shift)
        angles = self.scale * timesteps[:, None].to(torch.float64) * torch.exp(exponent)[None, :]
        sin, cos = torch.sin(angles), torch.cos(angles)
        emb = torch.cat([cos, sin] if self.flip else [sin, cos], dim=-1)
        return nn.functional.pad(emb, (0, self.channels % 2))


def float64_copy(module: nn.Module) -> nn.Module:
    """A float64 copy of `module` (in eval mode) in which every transformer layer's GELU is
    `Gelu` and every diffusers `Timesteps` is `Sinusoid`; `module` itself is untouched."""
    copied = copy.deepcopy(module).double().eval()
    for name, child in list(copied.named_modules()):
        if isinstance(child, nn.TransformerEncoderLayer):
            child.activation = Gelu()
            child.activation_relu_or_gelu = 0  # torch's fused layer would run its own GELU
        elif isinstance(child, Timesteps):
            parent, _, attribute = name.rpartition(".")
            setattr(copied.get_submodule(parent), attribute, Sinusoid(child))
    return copied
