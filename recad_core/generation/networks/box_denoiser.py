"""Stage 1, the box denoiser: a pre-LN Transformer over the set of N_max boxes that predicts
the noise on their 6 coordinates E_c, conditioned by adding MLP(W_g E_g) (the 5-dim one-hot
of direction and op) to MLP(W_c E_c), plus the timestep embedding. No positional encoding:
the boxes are a set (training shuffles them)."""

from __future__ import annotations

import torch
from diffusers.configuration_utils import ConfigMixin, register_to_config
from diffusers.models.embeddings import TimestepEmbedding, Timesteps
from diffusers.models.modeling_utils import ModelMixin
from torch import nn

from ... import defaults
from ..encoding import COORDS, GUIDES


def mlp(inputs: int, width: int) -> nn.Sequential:
    """The paper's embedding: a linear map W then fully connected layers with SiLU."""
    return nn.Sequential(nn.Linear(inputs, width), nn.SiLU(), nn.Linear(width, width))


class BoxDenoiser(ModelMixin, ConfigMixin):
    """`n_max` (the set size) and `guidance_histogram` (the training data's (direction, op)
    sets with their counts: [[count, [[direction, op], ...]], ...], sampled for E_g) are
    part of the saved config, so a trained model carries what sampling needs, as is
    `box_space`, the coordinates it denoises (`encoding.box_space_of`; None: corners)."""

    @register_to_config
    def __init__(self, n_max: int = defaults.N_MAX, width: int = 128, layers: int = 4, heads: int = 4, feedforward: int = 256,
                 guidance_histogram: list | None = None, box_space: dict | None = None):
        super().__init__()
        self.coords_in = mlp(COORDS, width)
        self.guide_in = mlp(GUIDES, width)
        self.time_proj = Timesteps(width, flip_sin_to_cos=True, downscale_freq_shift=0)
        self.time_in = TimestepEmbedding(width, width)
        layer = nn.TransformerEncoderLayer(width, heads, feedforward, dropout=0.0, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm_out = nn.LayerNorm(width)
        self.out = nn.Linear(width, COORDS)

    def forward(self, coords: torch.Tensor, guide: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """coords (B, N, 6) noisy E_c, guide (B, N, 5), timestep (B,) -> predicted noise (B, N, 6)."""
        t = self.time_in(self.time_proj(timestep).to(coords.dtype))
        h = self.coords_in(coords) + self.guide_in(guide) + t[:, None, :]
        return self.out(self.norm_out(self.encoder(h)))
