"""Synthetic recordings for the map tests: robots on circles and features that code their place."""

import math

import torch

from minav_core.posegraph import wrap


def loop_episode(n: int, radius: float, phase: float, centre=(0.0, 0.0)) -> torch.Tensor:
    """n poses driving counter-clockwise on a circle, facing along it."""
    a = phase + torch.arange(n, dtype=torch.float64) * (2 * math.pi / 60)
    return torch.stack([centre[0] + radius * torch.cos(a), centre[1] + radius * torch.sin(a), wrap(a + math.pi / 2)], 1)


def place_codes(pose: torch.Tensor, width: float = 0.15) -> torch.Tensor:
    """Unit features that are near-identical only for near poses: RBF activations of the
    position on a 0.1 m grid, joined with the heading's unit vector."""
    g = torch.arange(-3.0, 3.01, 0.1, dtype=torch.float64)
    cx, cy = torch.meshgrid(g, g, indexing="ij")
    d2 = (pose[:, None, 0] - cx.flatten()) ** 2 + (pose[:, None, 1] - cy.flatten()) ** 2
    code = torch.cat([torch.exp(-d2 / (2 * width ** 2)), 0.5 * torch.stack([pose[:, 2].cos(), pose[:, 2].sin()], 1)], 1)
    return torch.nn.functional.normalize(code, dim=1).float()


def episodes(*poses: torch.Tensor):
    """Concatenated poses and their per-frame episode bounds."""
    start, end, offset = [], [], 0
    for p in poses:
        start.append(torch.full((len(p),), offset))
        end.append(torch.full((len(p),), offset + len(p) - 1))
        offset += len(p)
    return torch.cat(poses), torch.cat(start), torch.cat(end)
