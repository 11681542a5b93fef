"""The networks as torch modules behind the numpy interface the pipeline calls
(`backend.Networks`): loading and saving their diffusers folders, and one forward pass per
call, without gradients, on the device they were loaded on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from diffusers import AutoencoderKL

from ... import defaults
from ...errors import RecadFileError
from .box_denoiser import BoxDenoiser
from .box_float64 import float64_copy
from .sketch_denoiser import SketchDenoiser
from ..backend import rasters_of
from ..encoding import is_box_space
from .sketch_vae import decode_values, encode_mean


def _load_part(cls, folder: Path):
    if not (folder / "config.json").is_file():
        raise RecadFileError(f"{folder}: missing config.json (not a trained RECAD component)")
    try:
        return cls.from_pretrained(str(folder), use_safetensors=True, low_cpu_mem_usage=False)
    # diffusers raises OSError for missing, unreadable or corrupt files and configs, the
    # constructors ValueError / TypeError for bad config values, torch RuntimeError for tensors
    # of the wrong shape
    except (OSError, ValueError, TypeError, RuntimeError) as exc:
        raise RecadFileError(f"{folder}: cannot load weights ({type(exc).__name__}: {exc})") from None


class TorchNetworks:
    """The sketch VAE, the box denoiser and the sketch denoiser as torch modules on `device`;
    the box denoiser predicts from its float64 copy (`box_float64`), as its ONNX graph does."""

    def __init__(self, vae, box_denoiser, sketch_denoiser, *, device: str = defaults.DEVICE):
        self.vae = vae.to(device).eval()
        self.box_denoiser = box_denoiser.to(device).eval()
        self.box_float64 = float64_copy(self.box_denoiser)
        self.sketch_denoiser = sketch_denoiser.to(device).eval()
        self.device = device
        self.n_max = int(box_denoiser.config.n_max)
        self.latent_scale = float(sketch_denoiser.config.latent_scale)
        self.item_frames = bool(getattr(sketch_denoiser.config, "item_frames", False))
        self.guidance_histogram = box_denoiser.config.guidance_histogram or []
        self.box_space = getattr(box_denoiser.config, "box_space", None)  # saved before the option: corners
        if not is_box_space(self.box_space):
            raise RecadFileError(f"box denoiser config: box_space must be null or a box space entry "
                                 f"(encoding.box_space_of), got {self.box_space!r:.80}")

    @classmethod
    def load(cls, *, vae: Path, box_denoiser: Path, sketch_denoiser: Path,
             device: str = defaults.DEVICE) -> "TorchNetworks":
        """The networks from their saved folders; a missing or corrupt one is a RecadFileError
        that names it."""
        return cls(_load_part(AutoencoderKL, vae), _load_part(BoxDenoiser, box_denoiser),
                   _load_part(SketchDenoiser, sketch_denoiser), device=device)

    def save_pretrained(self, *, vae: Path, box_denoiser: Path, sketch_denoiser: Path) -> None:
        self.vae.save_pretrained(str(vae))
        self.box_denoiser.save_pretrained(str(box_denoiser))
        self.sketch_denoiser.save_pretrained(str(sketch_denoiser))

    def _run(self, module, *arrays: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return module(*(torch.as_tensor(a).to(self.device) for a in arrays)).cpu().numpy()

    def box_eps(self, x: np.ndarray, guide: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._run(self.box_float64, np.asarray(x, np.float64), np.asarray(guide, np.float64),
                         t).astype(np.float32, copy=False)

    def sketch_eps(self, x: np.ndarray, boxes: np.ndarray, t: np.ndarray) -> np.ndarray:
        return self._run(self.sketch_denoiser, x, boxes, t)

    def decode(self, latents: np.ndarray) -> np.ndarray:
        return rasters_of(self._run(lambda z: decode_values(self.vae, z), np.asarray(latents, np.float32)))

    def encode(self, rasters: np.ndarray) -> np.ndarray:
        return self._run(lambda x: encode_mean(self.vae, x), np.asarray(rasters, np.float32)[:, None])

    def runtime(self) -> dict:
        facts = {"backend": "torch", "version": torch.__version__, "device": self.device,
                 "threads": torch.get_num_threads()}
        if self.device.startswith("cuda"):
            facts["gpu"] = torch.cuda.get_device_name(torch.device(self.device))
        return facts
