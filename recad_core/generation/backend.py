"""What the pipeline asks of its networks: the box denoiser's and the sketch denoiser's noise
predictions and the sketch VAE's decode and encode, on float32 numpy arrays. The sampling
loop, retrieval and assembly are the same numpy code whatever answers: the torch modules
(`networks.torch_networks.TorchNetworks`, for training, export and CUDA) or their ONNX
graphs in ONNX Runtime (`onnx_networks.OnnxNetworks`, on the CPU, without torch).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..errors import ValidationError

#: Which implementation runs the networks: `auto` is ONNX Runtime on the CPU and torch on CUDA
#: (ONNX Runtime runs here on the CPU only; torch is what a GPU user has anyway).
BACKENDS = ("auto", "onnx", "torch")
#: A decoded raster's pixel holds material where the VAE decoder's output exceeds this.
RASTER_THRESHOLD = 0.5


def resolve_backend(backend: str, device: str) -> str:
    """"onnx" or "torch": what `backend` runs on `device`; ONNX on CUDA is a ValidationError."""
    if backend not in BACKENDS:
        raise ValidationError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if backend == "auto":
        return "onnx" if device == "cpu" else "torch"
    if backend == "onnx" and device != "cpu":
        raise ValidationError(f"the onnx backend runs on the CPU, not {device}: use --backend torch (or auto)")
    return backend


def rasters_of(decoded: np.ndarray) -> np.ndarray:
    """Boolean rasters (K, 32, 32) of the VAE decoder's output (K, 32, 32)."""
    return decoded > RASTER_THRESHOLD


class Networks(Protocol):
    """The three networks of a trained pipeline, and the facts of their configs the pipeline
    needs: slots per part (`n_max`), the sketch latents' scale, whether the sketch denoiser
    takes one frame per extrusion (`item_frames`) or every slot, the training histogram of
    (direction, op) sets, the box denoiser's coordinate space (`encoding.box_space_of`;
    None: corners) and the device they run on."""

    n_max: int
    latent_scale: float
    item_frames: bool
    guidance_histogram: list
    box_space: dict | None
    device: str

    def box_eps(self, x: np.ndarray, guide: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Noisy boxes (B, N, 6) in `box_space`, guidance (B, N, 5), timesteps (B,) -> predicted
        noise (B, N, 6)."""

    def sketch_eps(self, x: np.ndarray, boxes: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Noisy latents (B, F, 3, 4, 4), boxes E (B, F, 11), timesteps (B,) -> predicted noise;
        F is N_max, or with item_frames any number of extrusions."""

    def decode(self, latents: np.ndarray) -> np.ndarray:
        """Latents (K, 3, 4, 4) -> boolean rasters (K, 32, 32), thresholded at one half."""

    def encode(self, rasters: np.ndarray) -> np.ndarray:
        """Boolean rasters (K, 32, 32) -> the VAE posterior means (K, 3, 4, 4)."""

    def runtime(self) -> dict:
        """What runs the networks, for benchmark records: backend, its version, threads, device
        (and the GPU's name on CUDA)."""
