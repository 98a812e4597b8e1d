"""Does the chosen member close the gripper when part of its population does?

A density selector picks the population's densest mode. When the policy hesitates over an
object, its population can hold two modes, "close the gripper now" and "keep the hand open",
and if the open mode is the larger one a density selector keeps choosing it while a uniform
draw (DP) picks the closing minority with probability equal to its share. This module measures
that per decision, for any selector (it was written for the colour-shift time-outs):

- member i **closes** when the gripper command of its last executed action exceeds
  ``threshold`` (robosuite: −1 open, +1 closed, so the default 0 is the midpoint); with several
  arms, when any arm's does;
- the population's **closing share**, the fraction of its N members that close;
- whether the **chosen** member closes; a uniform draw closes with probability equal to the
  share, so over many decisions its closing rate matches the mean share, and a selector whose
  rate is far below the share it was offered is avoiding the closing mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from kdpe_gym.selection.diagnostics import chosen_indices, population_tensor
from kdpe_gym.selection.kernel import ArrayLike
from kdpe_gym.selection.layout import ActionLayout


@dataclass(frozen=True)
class GripperModeDiagnostic:
    """The gripper-mode diagnostic of B decisions (numpy arrays).

    Shapes are (B,) for a batch of populations and () for a single (N, T, D) population;
    ``closes`` adds the member axis: (B, N) or (N,).

    Attributes:
        closes: whether each member's last executed action closes the gripper (bool).
        share: the fraction of members that close, in [0, 1] (float64).
        chosen_closes: whether the chosen member closes (bool).
    """

    closes: np.ndarray
    share: np.ndarray
    chosen_closes: np.ndarray


def member_closes(
    population: ArrayLike, layout: ActionLayout | None = None, threshold: float = 0.0
) -> np.ndarray:
    """Whether each member's last executed action commands the gripper closed.

    Args:
        population: executed slices (N, T, D) or (B, N, T, D) in ``layout``.
        layout: the action layout (default: the 10-D pos | rot6d | gripper); at least one arm
            must have a gripper.
        threshold: a command above it closes (robosuite's commands run from −1 to +1).

    Returns:
        (N,) or (B, N) booleans.
    """
    layout = layout or ActionLayout()
    grippers = [arm.gripper for arm in layout.arms if arm.gripper is not None]
    if not grippers:
        raise ValueError("the layout has no gripper entry: no arm can close a gripper")
    pop = population_tensor(population, layout)
    commands = pop[..., -1, grippers]  # (..., N, arms with a gripper)
    return (commands > threshold).any(dim=-1).cpu().numpy()


def gripper_mode_diagnostic(
    population: ArrayLike,
    chosen: int | np.ndarray | torch.Tensor,
    layout: ActionLayout | None = None,
    threshold: float = 0.0,
) -> GripperModeDiagnostic:
    """The closing share of each population and whether its chosen member closes.

    Args:
        population: executed slices (N, T, D) or (B, N, T, D), numpy or torch.
        chosen: the chosen member: an int for one population, (B,) indices for a batch
            (e.g. ``Selection.index``).
        layout: the action layout (default: the 10-D pos | rot6d | gripper).
        threshold: see :func:`member_closes`.
    """
    closes = member_closes(population, layout, threshold)
    batched = closes.ndim == 2
    closes2 = closes if batched else closes[None]
    b, n = closes2.shape
    index = chosen_indices(chosen, b, n, batched)
    share = closes2.mean(axis=-1, dtype=np.float64)
    picked = closes2[np.arange(b), index]
    if batched:
        return GripperModeDiagnostic(closes=closes, share=share, chosen_closes=picked)
    return GripperModeDiagnostic(closes=closes, share=share[0], chosen_closes=picked[0])
