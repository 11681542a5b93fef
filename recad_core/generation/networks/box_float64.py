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
#: s = t * _S_SCALE + _S_SHIFT maps t = 2 / (2 + z), which is in [_T_LOW, 1] for z in
#: [0, ERF_TOP], onto [-1, 1].
_S_SCALE, _S_SHIFT = 2.0 / (1.0 - _T_LOW), -(1.0 + _T_LOW) / (1.0 - _T_LOW)
#: erfcx(z) = exp(z^2) erfc(z) on [0, ERF_TOP] as a polynomial in s; lowest degree first. A
#: least-squares Chebyshev fit of degree 12 (numpy.polynomial.chebyshev.chebfit on 400,001
#: evenly spaced z, reference math.erfc), converted to powers of s: erf = 1 - exp(-z^2) erfcx
#: is then within 1e-10 of math.erf everywhere (tests/test_onnx.py checks it), 700 times
#: finer than float32's rounding at 1, the precision the network was trained in. Degree 20
#: reaches float64's 4e-15 with two thirds more multiply-adds, each a pass over the activations.
ERFCX_POWERS = (
    0.3785374169229589, 0.4221875834847566, 0.16940759143822548, 0.032993433491487534,
    -0.0016702503583069929, -0.0016653997407272544, 0.0001336107658730136, 0.00010067501613546106,
    -2.275310710298731e-05, -4.51605191642905e-06, 2.887704941186171e-06, -6.014941960088369e-08,
    -2.1949716314984543e-07,
)


def erf(x: torch.Tensor) -> torch.Tensor:
    """erf in the precision of `x`, from Exp, Div and polynomial arithmetic only."""
    z = x.abs().clamp(max=ERF_TOP)
    s = (2.0 / (2.0 + z)) * _S_SCALE + _S_SHIFT
    erfcx = s * ERFCX_POWERS[-1] + ERFCX_POWERS[-2]
    for power in reversed(ERFCX_POWERS[:-2]):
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
