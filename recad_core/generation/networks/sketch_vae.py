"""Sketch VAE: 32x32x1 binary sketch <-> 4x4x3 latent (downsampling 8, depth 3), the paper's
first network. diffusers' AutoencoderKL blocks, sized for a 2-core CPU; trained with MSE
reconstruction + a small KL term."""

from __future__ import annotations

import torch
from diffusers import AutoencoderKL


def build_sketch_vae(channels: tuple[int, ...] = (8, 16, 32, 32), groups: int = 4) -> AutoencoderKL:
    """Four blocks (three downsamplings: 32 -> 4) and 3 latent channels."""
    return AutoencoderKL(in_channels=1, out_channels=1, latent_channels=3,
                         down_block_types=("DownEncoderBlock2D",) * len(channels),
                         up_block_types=("UpDecoderBlock2D",) * len(channels),
                         block_out_channels=tuple(channels), layers_per_block=1, norm_num_groups=groups,
                         sample_size=32, mid_block_add_attention=False)


def vae_loss(vae: AutoencoderKL, raster: torch.Tensor, kl_weight: float) -> tuple[torch.Tensor, dict]:
    """MSE of the reconstruction (rasters in {0, 1}) plus kl_weight * KL to N(0, I)."""
    posterior = vae.encode(raster).latent_dist
    recon = vae.decode(posterior.sample()).sample
    mse = torch.mean((recon - raster) ** 2)
    kl = posterior.kl().mean() / raster[0].numel()
    return mse + kl_weight * kl, {"mse": float(mse.detach()), "kl": float(kl.detach())}


@torch.no_grad()
def encode_mean(vae: AutoencoderKL, raster: torch.Tensor) -> torch.Tensor:
    """The posterior mean: the deterministic latent used for training data and retrieval."""
    return vae.encode(raster).latent_dist.mean


@torch.no_grad()
def decode_values(vae: AutoencoderKL, latent: torch.Tensor) -> torch.Tensor:
    """The decoder's output (K, 32, 32) for latents (K, 3, 4, 4); `backend.rasters_of` makes
    it a raster, whichever backend decoded it."""
    return vae.decode(latent).sample[:, 0]
