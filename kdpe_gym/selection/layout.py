"""Where the pose parts of an action vector sit, and how its rotation is written.

KDPE's kernel needs, for every arm, the end-effector position, its rotation as a matrix and the
gripper command. :class:`ActionLayout` names those slots; the default is the 10-D absolute
layout used throughout the thesis and this package: position (3) | rotation 6D (6) | gripper (1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import torch

from kdpe_gym.geometry import axis_angle_to_matrix, quaternion_to_matrix, rotation_6d_to_matrix

RotationRepr = Literal["rot6d", "quat_xyzw", "quat_wxyz", "axis_angle"]
ROTATION_SIZES: dict[str, int] = {"rot6d": 6, "quat_xyzw": 4, "quat_wxyz": 4, "axis_angle": 3}


@dataclass(frozen=True)
class ArmLayout:
    """The slots of one arm in an action vector.

    Attributes:
        position: index of the first of the 3 position entries.
        rotation: index of the first rotation entry.
        rotation_repr: how the rotation is written: ``"rot6d"`` (first two rows of the matrix,
            Diffusion Policy convention), ``"quat_xyzw"``, ``"quat_wxyz"`` or ``"axis_angle"``.
        gripper: index of the gripper entry, or ``None`` for an arm without one.
    """

    position: int = 0
    rotation: int = 3
    rotation_repr: RotationRepr = "rot6d"
    gripper: int | None = 9

    def __post_init__(self) -> None:
        if self.rotation_repr not in ROTATION_SIZES:
            raise ValueError(
                f"unknown rotation representation {self.rotation_repr!r}; "
                f"use one of {list(get_args(RotationRepr))}"
            )
        for name in ("position", "rotation", "gripper"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"{name} index must be non-negative, got {value}")

    @property
    def tangent_dim(self) -> int:
        """Dimension of this arm's kernel: 3 (position) + 3 (SO(3)) + 1 (gripper, if any)."""
        return 6 + (self.gripper is not None)

    def indices(self) -> list[int]:
        """Every action index this arm occupies."""
        out = list(range(self.position, self.position + 3))
        out += list(range(self.rotation, self.rotation + ROTATION_SIZES[self.rotation_repr]))
        if self.gripper is not None:
            out.append(self.gripper)
        return out

    def describe(self) -> str:
        """A short human-readable description, used in error messages."""
        rot_end = self.rotation + ROTATION_SIZES[self.rotation_repr]
        text = f"pos[{self.position}:{self.position + 3}] "
        text += f"{self.rotation_repr}[{self.rotation}:{rot_end}]"
        if self.gripper is not None:
            text += f" grip[{self.gripper}]"
        return text


@dataclass(frozen=True)
class ArmPose:
    """One arm's action parts as float tensors: positions (..., 3), rotations (..., 3, 3),
    gripper (..., 1) or ``None``."""

    position: torch.Tensor
    rotation: torch.Tensor
    gripper: torch.Tensor | None


@dataclass(frozen=True)
class ActionLayout:
    """The layout of an action vector: one :class:`ArmLayout` per arm and the total dimension.

    ``ActionLayout()`` is the 10-D single-arm layout pos | rot6d | gripper. Use
    :meth:`single_arm` for other rotation representations or no gripper and
    :meth:`multi_arm` for several arms laid out one after the other (e.g. 20-D for two arms).
    Entries of the action not covered by any arm are ignored by the kernel.
    """

    arms: tuple[ArmLayout, ...] = (ArmLayout(),)
    dim: int = 10

    def __post_init__(self) -> None:
        if not self.arms:
            raise ValueError("an ActionLayout needs at least one arm")
        used: list[int] = []
        for arm in self.arms:
            used += arm.indices()
        if len(set(used)) != len(used):
            raise ValueError(f"arm slots overlap in layout {self.describe()}")
        if max(used) >= self.dim:
            raise ValueError(
                f"layout {self.describe()} uses index {max(used)} but dim is {self.dim}"
            )

    @classmethod
    def single_arm(
        cls, rotation_repr: RotationRepr = "rot6d", gripper: bool = True
    ) -> ActionLayout:
        """position (3) | rotation (its size) | gripper (1, optional)."""
        return cls.multi_arm(1, rotation_repr=rotation_repr, gripper=gripper)

    @classmethod
    def multi_arm(
        cls, n_arms: int, rotation_repr: RotationRepr = "rot6d", gripper: bool = True
    ) -> ActionLayout:
        """``n_arms`` single-arm blocks concatenated: [arm 0 | arm 1 | ...]."""
        if n_arms < 1:
            raise ValueError(f"n_arms must be at least 1, got {n_arms}")
        size = 3 + ROTATION_SIZES[rotation_repr] + int(gripper)
        arms = tuple(
            ArmLayout(
                position=k * size,
                rotation=k * size + 3,
                rotation_repr=rotation_repr,
                gripper=k * size + size - 1 if gripper else None,
            )
            for k in range(n_arms)
        )
        return cls(arms=arms, dim=n_arms * size)

    @property
    def tangent_dim(self) -> int:
        """Dimension of the product kernel's tangent space (7 for the default layout)."""
        return sum(arm.tangent_dim for arm in self.arms)

    def describe(self) -> str:
        """A short human-readable description, used in error messages."""
        return f"D={self.dim}: " + "; ".join(arm.describe() for arm in self.arms)

    def check_dim(self, d: int) -> None:
        """Raise ``ValueError`` unless the action dimension ``d`` is this layout's."""
        if d != self.dim:
            raise ValueError(
                f"action dimension {d} does not fit the action layout ({self.describe()}); "
                "pass the ActionLayout that describes your actions"
            )

    def split(self, actions: torch.Tensor) -> list[ArmPose]:
        """Per-arm positions, rotation matrices and gripper values of ``actions`` (..., D).

        Raises ``ValueError`` for a degenerate rotation (zero or parallel rot6d vectors,
        zero quaternion).
        """
        self.check_dim(actions.shape[-1])
        poses = []
        for k, arm in enumerate(self.arms):
            rot = actions[..., arm.rotation : arm.rotation + ROTATION_SIZES[arm.rotation_repr]]
            try:
                if arm.rotation_repr == "rot6d":
                    matrix = rotation_6d_to_matrix(rot)
                elif arm.rotation_repr == "axis_angle":
                    matrix = axis_angle_to_matrix(rot)
                else:
                    order = "xyzw" if arm.rotation_repr == "quat_xyzw" else "wxyz"
                    matrix = quaternion_to_matrix(rot, order=order)
            except ValueError as err:
                raise ValueError(f"arm {k} ({arm.describe()}): {err}") from err
            grip = None if arm.gripper is None else actions[..., arm.gripper : arm.gripper + 1]
            poses.append(ArmPose(actions[..., arm.position : arm.position + 3], matrix, grip))
        return poses
