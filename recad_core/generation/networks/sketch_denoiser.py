"""Stage 2, the sketch denoiser: diffusers' 3D conditional UNet (ResNet blocks, temporal
convolutions and attention across the N_max frames, cross-attention) over the latent
sketches of one model, conditioned on the embedded boxes MLP(W E) by cross-attention.

Cross-attention lets every frame see every box, but not which box is its own; so each
frame also gets its own box, projected to a few channels and broadcast over the 4x4 latent,
as extra input channels; with `contact_maps`, also where the other boxes meet its face
(`contact_maps.py`), so a sketch can reach the boxes it must hold together with.

With `item_frames` the frames are the part's extrusions, one each (`encoding.first_slots`),
not its N_max slots with their padding copies: a part of one extrusion costs one frame, not
six (54.5% of the Fusion 360 parts have one, 76.6% at most two). The frame axis then varies
from batch to batch; the UNet's temporal layers take any number of frames. Networks saved
before either option load without it."""

from __future__ import annotations

import torch
from diffusers import UNet3DConditionModel
from diffusers.configuration_utils import ConfigMixin, register_to_config
from diffusers.models.modeling_utils import ModelMixin
from torch import nn

from ..encoding import BOX_DIMS
from .box_denoiser import mlp
from .contact_maps import CONTACT_CHANNELS
from .contact_maps import contact_maps as face_contacts

LATENT_CHANNELS, LATENT_SIZE = 3, 4


class SketchDenoiser(ModelMixin, ConfigMixin):
    """`latent_scale` (saved in the config) divides the VAE's latents so the diffusion sees
    unit variance: latents for this network are encode_mean(vae, raster) / latent_scale."""

    @register_to_config
    def __init__(self, cond_dim: int = 128, own_box_channels: int = 8,
                 block_channels: tuple[int, ...] = (32, 64), head_dim: int = 16, groups: int = 8,
                 latent_scale: float = 1.0, contact_maps: bool = False, item_frames: bool = False):
        super().__init__()
        self.box_embed = mlp(BOX_DIMS, cond_dim)
        self.own_box = nn.Linear(BOX_DIMS, own_box_channels)
        in_channels = LATENT_CHANNELS + own_box_channels + (CONTACT_CHANNELS if contact_maps else 0)
        self.unet = UNet3DConditionModel(
            sample_size=LATENT_SIZE, in_channels=in_channels, out_channels=LATENT_CHANNELS,
            down_block_types=("CrossAttnDownBlock3D", "DownBlock3D"), up_block_types=("UpBlock3D", "CrossAttnUpBlock3D"),
            block_out_channels=tuple(block_channels), layers_per_block=1, cross_attention_dim=cond_dim,
            attention_head_dim=head_dim, norm_num_groups=groups)

    def forward(self, latents: torch.Tensor, boxes: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """latents (B, F, 3, 4, 4) noisy, boxes (B, F, 11) = E_c || E_g, timestep (B,) ->
        predicted noise (B, F, 3, 4, 4); F is N_max, or with item_frames the extrusions."""
        b, n = latents.shape[:2]
        own = self.own_box(boxes)[..., None, None].expand(-1, -1, -1, LATENT_SIZE, LATENT_SIZE)
        extra = [face_contacts(boxes, LATENT_SIZE)] if self.config.contact_maps else []
        x = torch.cat([latents, own, *extra], dim=2).permute(0, 2, 1, 3, 4)  # (B, C, frames, H, W)
        out = self.unet(x, timestep, encoder_hidden_states=self.box_embed(boxes)).sample
        return out.permute(0, 2, 1, 3, 4)
