"""The AMORPHEUS TransformerModel in PyTorch, as the reference code builds it.

A reference to test against and to compare speed with; never part of the product. Mirrors
TransformerActor.py / TransformerCritic.py of the reference (docs/reference.md §1): an encoder
Linear scaled by sqrt(d_model), nn.TransformerEncoder of post-norm layers without positional
encoding or mask, an optional final LayerNorm, an optional concatenation of the raw token before
the decoder Linear. Sequence-first layout: (limbs, batch, features).
"""
import math

import torch
from torch import nn


class TransformerModel(nn.Module):
    def __init__(self, feature_size, output_size, d_model=128, heads=2, ff_dim=256, layers=3,
                 final_norm=True, condition_decoder=True, norm_first=False):
        super().__init__()
        self.d_model = d_model
        self.condition_decoder = condition_decoder
        self.encoder = nn.Linear(feature_size, d_model)
        layer = nn.TransformerEncoderLayer(d_model, heads, ff_dim, dropout=0.0,
                                           norm_first=norm_first)
        self.transformer_encoder = nn.TransformerEncoder(
            layer, layers, norm=nn.LayerNorm(d_model) if final_norm else None,
            enable_nested_tensor=False)
        self.decoder = nn.Linear(d_model + (feature_size if condition_decoder else 0), output_size)
        # The reference's initialisation (docs/reference.md §1.1).
        nn.init.uniform_(self.encoder.weight, -0.1, 0.1)
        nn.init.uniform_(self.decoder.weight, -0.1, 0.1)
        nn.init.zeros_(self.decoder.bias)

    def forward(self, src):
        """src: (limbs, batch, features) -> (limbs, batch, outputs)."""
        h = self.encoder(src) * math.sqrt(self.d_model)
        h = self.transformer_encoder(h)
        if self.condition_decoder:
            h = torch.cat([h, src], dim=-1)
        return self.decoder(h)


class Actor(nn.Module):
    """TransformerPolicy: max_action * tanh(model(tokens)), one action per limb."""

    def __init__(self, feature_size=19, max_action=1.0, **kw):
        super().__init__()
        self.actor = TransformerModel(feature_size, 1, **kw)
        self.max_action = max_action

    def forward(self, src):
        return self.max_action * torch.tanh(self.actor(src))


def paper_actor(feature_size=19):
    """The paper's configuration: d_model 128, 3 layers, 2 heads, ff 256, final norm, conditioning."""
    return Actor(feature_size, d_model=128, heads=2, ff_dim=256, layers=3, final_norm=True,
                 condition_decoder=True)
