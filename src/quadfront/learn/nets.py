"""The four SL policy networks (paper Fig. 6): pure torch modules and their config.

Each network is a residual MLP (paper: 10 residual blocks, He et al.):

    h = relu(W0 x + b0)                       # (B, width)
    h = relu(h + W2 relu(W1 h + b1) + b2)     # per block
    y = Wh h + bh                             # (B, out)

with the input standardised (mean / std of the training rows, stored as
buffers). ``policy/net.py`` runs the same arithmetic in numpy / numba from
the exported ``.npz``; the standardisation is folded into W0 there.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from ..policy.state import STATE_DIM

#: output size of each network: pi_a accept/reject logits (reject, accept), pi_b type-1..4
#: logits, pi_c one new vertex (angle, radius fraction), pi_d two new vertices.
OUT_DIM = {"a": 2, "b": 4, "c": 2, "d": 4}


@dataclass
class NetConfig:
    """Architecture of one policy network."""

    name: str = "a"          # which policy: a, b, c or d
    in_dim: int = STATE_DIM
    width: int = 64
    blocks: int = 4

    @property
    def out_dim(self) -> int:
        return OUT_DIM[self.name]

    def to_dict(self) -> dict:
        return asdict(self)


class ResBlock(nn.Module):
    def __init__(self, width: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(width, width)
        self.fc2 = nn.Linear(width, width)

    def forward(self, h: torch.Tensor) -> torch.Tensor:  # (B, W) -> (B, W)
        return torch.relu(h + self.fc2(torch.relu(self.fc1(h))))


class PolicyNet(nn.Module):
    """Residual MLP from the state (B, STATE_DIM) to logits or coordinates (B, out_dim)."""

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.register_buffer("in_mean", torch.zeros(cfg.in_dim))
        self.register_buffer("in_std", torch.ones(cfg.in_dim))
        self.inp = nn.Linear(cfg.in_dim, cfg.width)
        self.blocks = nn.ModuleList(ResBlock(cfg.width) for _ in range(cfg.blocks))
        self.head = nn.Linear(cfg.width, cfg.out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.inp((x - self.in_mean) / self.in_std))
        for blk in self.blocks:
            h = blk(h)
        return self.head(h)

    @classmethod
    def from_layers(cls, name: str, layers: list[tuple[np.ndarray, np.ndarray]]) -> PolicyNet:
        """The network whose ``layers()`` are ``layers`` (an exported ``.npz``'s, folded
        standardisation kept in the first layer: mean 0, std 1), e.g. to fine-tune it."""
        width, in_dim = layers[0][0].shape
        model = cls(NetConfig(name=name, in_dim=in_dim, width=width, blocks=(len(layers) - 2) // 2))
        mods = [model.inp]
        for blk in model.blocks:
            mods += [blk.fc1, blk.fc2]
        mods.append(model.head)
        with torch.no_grad():
            for m, (w, b) in zip(mods, layers, strict=True):
                m.weight.copy_(torch.from_numpy(np.asarray(w, np.float32)))
                m.bias.copy_(torch.from_numpy(np.asarray(b, np.float32)))
        return model

    def layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(W (out, in), b (out,)) in forward order, standardisation folded into the first layer."""
        w0 = self.inp.weight / self.in_std[None, :]
        b0 = self.inp.bias - w0 @ self.in_mean
        out = [(w0, b0)]
        for blk in self.blocks:
            out += [(blk.fc1.weight, blk.fc1.bias), (blk.fc2.weight, blk.fc2.bias)]
        out.append((self.head.weight, self.head.bias))
        return [(w.detach().double(), b.detach().double()) for w, b in out]


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: torch.Tensor,
               gamma: float) -> torch.Tensor:
    """Focal loss (paper eq. 9): mean of -alpha_y (1 - p_y)^gamma log p_y."""
    logp = torch.log_softmax(logits, dim=1).gather(1, target[:, None]).squeeze(1)
    p = logp.exp()
    return -(alpha[target] * (1.0 - p) ** gamma * logp).mean()
