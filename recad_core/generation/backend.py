"""What the pipeline asks of its networks: the box denoiser's and the sketch denoiser's noise
predictions and the sketch VAE's decode and encode, on float32 numpy arrays. The sampling
loop, retrieval and assembly are the same numpy code whatever answers: the torch modules
(`networks.torch_networks.TorchNetworks`, for training, export and CUDA) or another runtime.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Networks(Protocol):
    """The three networks of a trained pipeline, and the facts of their configs the pipeline
    needs: slots per part (`n_max`), the sketch latents' scale, the training histogram of
    (direction, op) sets and the device they run on."""

    n_max: int
    latent_scale: float
    guidance_histogram: list
    device: str

    def box_eps(self, x: np.ndarray, guide: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Noisy boxes (B, N, 6), guidance (B, N, 5), timesteps (B,) -> predicted noise (B, N, 6)."""

    def sketch_eps(self, x: np.ndarray, boxes: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Noisy latents (B, N, 3, 4, 4), boxes E (B, N, 11), timesteps (B,) -> predicted noise."""

    def decode(self, latents: np.ndarray) -> np.ndarray:
        """Latents (K, 3, 4, 4) -> boolean rasters (K, 32, 32), thresholded at one half."""

    def encode(self, rasters: np.ndarray) -> np.ndarray:
        """Boolean rasters (K, 32, 32) -> the VAE posterior means (K, 3, 4, 4)."""
