"""Completers: a trained model behind one call, world-frame partial cloud in, completed cloud
with per-point confidence out.

A :class:`Completer` normalises the partial cloud, runs its model and maps the result back to
the world frame (undoing the normalisation). Which normalised frame: the thesis trains and
scores in the complete object's frame, which a robot does not know. By default the frame is
estimated from the visible points
(:func:`~kdpe_gym.grasping.completion.frame.estimate_frame_from_partial`)
and then refined ``frame_refinements`` times with the box of the completion itself (the
completed shape's box is the object's box the model believes in); passing ``frame=`` uses a
given frame instead (the ground-truth frame, for the thesis' protocol on a dataset).

- :class:`HyperCompleter`: HyperCompletion + gradient-based sampling (or the naive grid);
  confidence = g(p).
- :class:`VoxelCompleter`: Varley or USN; the 40³ occupancy probability (USN: the mean of its
  Monte-Carlo dropout samples, their standard deviation kept as ``uncertainty``) becomes a cloud
  of occupied voxel centres (``output="centres"``) or of the vertices of its marching-cubes
  surface (``output="surface"``, scikit-image); confidence = the occupancy probability there.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from torch import nn

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import load_model, read_config
from kdpe_gym.grasping.completion.clouds import GRID_SIZE, grid_centers, occupancy_grid, resample_to
from kdpe_gym.grasping.completion.frame import NormalisedFrame, estimate_frame_from_partial
from kdpe_gym.grasping.completion.presets import CompletionPreset, SamplingConfig
from kdpe_gym.grasping.completion.sampling import gradient_sampling, grid_sampling


@dataclass(frozen=True)
class Completion:
    """A completed cloud.

    Attributes:
        points: (K, 3) world frame.
        normalised: (K, 3) the same points in ``frame``.
        confidence: (K,) in [0, 1], the model's confidence that each point is on the surface.
        frame: the normalised frame the model worked in.
        timings: seconds spent per stage (``encode``, ``sample``, ``total``).
        uncertainty: (K,) per-point spread when the model has one (USN), else ``None``.
    """

    points: np.ndarray
    normalised: np.ndarray
    confidence: np.ndarray
    frame: NormalisedFrame
    timings: dict[str, float] = field(default_factory=dict)
    uncertainty: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        """Whether the model produced no point."""
        return len(self.points) == 0


class Completer(Protocol):
    """Anything that completes a world-frame partial cloud."""

    method: str

    def complete(
        self, partial: np.ndarray, seed: int = 0, frame: NormalisedFrame | None = None
    ) -> Completion:
        """The completion of ``partial`` (N, 3), world frame."""
        ...


def _robust_box_frame(points: np.ndarray) -> NormalisedFrame:
    """The frame of the 0.5–99.5 % box of ``points`` (a few stray samples do not stretch it)."""
    low, high = np.percentile(points, [0.5, 99.5], axis=0)
    return NormalisedFrame.of_points(np.stack([low, high]))


class _FrameRefiningCompleter(ABC):
    """Shared frame logic: estimate, complete, refine with the completion's box."""

    method = "base"
    frame_refinements = 1
    input_points = 2048

    @abstractmethod
    def _complete_in(
        self, partial_normalised: np.ndarray, seed: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, float]]:
        """Points, confidences, optional spread and timings of a completion of the
        normalised partial cloud (each model's own step)."""

    def complete(
        self, partial: np.ndarray, seed: int = 0, frame: NormalisedFrame | None = None
    ) -> Completion:
        """The completion of ``partial`` (N, 3), world frame (see the module docstring)."""
        partial = np.asarray(partial, dtype=np.float32)
        if partial.ndim != 2 or partial.shape[1] != 3 or len(partial) == 0:
            raise InputError(
                f"a completer needs a non-empty (N, 3) cloud, got shape {partial.shape}"
            )
        if not np.all(np.isfinite(partial)):
            raise InputError("the partial cloud holds NaN or infinite coordinates")
        partial = resample_to(partial, self.input_points)
        start = time.perf_counter()
        rounds = 1 if frame is not None else 1 + self.frame_refinements
        current = frame if frame is not None else estimate_frame_from_partial(partial)
        timings: dict[str, float] = {}
        for round_index in range(rounds):
            normalised, confidence, uncertainty, stage = self._complete_in(
                current.to_normalised(partial), seed
            )
            for key, value in stage.items():
                timings[key] = timings.get(key, 0.0) + value
            if round_index + 1 < rounds and len(normalised) >= 8:
                world = current.to_world(normalised)
                current = _robust_box_frame(np.concatenate([world, partial]))
        timings["total"] = time.perf_counter() - start
        return Completion(
            points=current.to_world(normalised),
            normalised=normalised,
            confidence=confidence,
            frame=current,
            timings=timings,
            uncertainty=uncertainty,
        )


class HyperCompleter(_FrameRefiningCompleter):
    """HyperCompletion with gradient-based (``sampler="gradient"``) or grid sampling."""

    method = "hyper"

    def __init__(
        self,
        model: nn.Module,
        sampling: SamplingConfig,
        sampler: str = "gradient",
        frame_refinements: int = 1,
        grid_resolution: int = 64,
    ) -> None:
        if sampler not in ("gradient", "grid"):
            raise InputError(f"unknown sampler {sampler!r}; choose 'gradient' or 'grid'")
        self.model, self.sampling, self.sampler = model.eval(), sampling, sampler
        self.frame_refinements, self.grid_resolution = frame_refinements, grid_resolution
        self.input_points = model.config.num_points

    def _complete_in(self, partial_normalised: np.ndarray, seed: int):
        start = time.perf_counter()
        with torch.no_grad():
            feature = self.model.encode(torch.from_numpy(partial_normalised).unsqueeze(0))
            layers = [
                tuple(t.detach() for t in layer) for layer in self.model.implicit_weights(feature)
            ]
        encoded = time.perf_counter()

        def logits(points: torch.Tensor) -> torch.Tensor:
            return self.model.logits(layers, points.unsqueeze(0)).squeeze(0)

        if self.sampler == "gradient":
            cloud = gradient_sampling(
                logits, self.sampling, torch.Generator().manual_seed(int(seed))
            )
        else:
            cloud = grid_sampling(logits, self.sampling, self.grid_resolution)
        done = time.perf_counter()
        return (
            cloud.points,
            cloud.confidence,
            None,
            {"encode": encoded - start, "sample": done - encoded},
        )


class VoxelCompleter(_FrameRefiningCompleter):
    """Varley (one deterministic pass) or USN (``samples`` Monte-Carlo dropout passes)."""

    def __init__(
        self,
        model: nn.Module,
        method: str,
        samples: int = 1,
        threshold: float = 0.5,
        output: str = "centres",
        frame_refinements: int = 1,
    ) -> None:
        if output not in ("centres", "surface"):
            raise InputError(f"unknown voxel output {output!r}; choose 'centres' or 'surface'")
        self.model, self.method, self.samples = model.eval(), method, max(1, samples)
        self.threshold, self.output, self.frame_refinements = threshold, output, frame_refinements
        self._centers = grid_centers(GRID_SIZE)

    def probabilities(
        self, partial_normalised: np.ndarray, seed: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mean and standard deviation (40³ each) of the occupancy probability over the
        model's passes (one for a deterministic model)."""
        grid = torch.from_numpy(occupancy_grid(partial_normalised).astype(np.float32))[None, None]
        generator = torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            passes = torch.stack(
                [
                    torch.sigmoid(self.model(grid, generator=generator))[0]
                    for _ in range(self.samples)
                ]
            )
        return passes.mean(0).numpy(), passes.std(0, correction=0).numpy()

    def _complete_in(self, partial_normalised: np.ndarray, seed: int):
        start = time.perf_counter()
        mean, spread = self.probabilities(partial_normalised, seed)
        encoded = time.perf_counter()
        if self.output == "centres":
            occupied = mean.reshape(-1) > self.threshold
            points = self._centers[occupied]
            confidence, uncertainty = mean.reshape(-1)[occupied], spread.reshape(-1)[occupied]
        else:
            points, confidence, uncertainty = self._surface(mean, spread)
        done = time.perf_counter()
        has_spread = self.samples > 1
        return (
            points.astype(np.float32),
            confidence.astype(np.float32),
            uncertainty.astype(np.float32) if has_spread else None,
            {"encode": encoded - start, "sample": done - encoded},
        )

    def _surface(self, mean: np.ndarray, spread: np.ndarray):
        from skimage.measure import marching_cubes

        if not (mean.min() < self.threshold < mean.max()):
            empty = np.zeros(0, np.float32)
            return np.zeros((0, 3), np.float32), empty, empty
        spacing = 1.0 / GRID_SIZE
        vertices, _, _, _ = marching_cubes(mean, level=self.threshold, spacing=(spacing,) * 3)
        vertices = vertices + spacing / 2 - 0.5
        cells = np.clip(np.floor((vertices + 0.5) * GRID_SIZE).astype(int), 0, GRID_SIZE - 1)
        index = (cells[:, 0], cells[:, 1], cells[:, 2])
        return vertices, mean[index], spread[index]


def completer_from_checkpoint(path: str | Path, options: dict | None = None) -> Completer:
    """The completer of the trained model at ``path``; ``options`` may set ``sampler``,
    ``frame_refinements``, ``voxel_output``, ``threshold``, ``mc_samples`` and the sampling
    fields (``start_points``, ``iterations``, ``output_points``). A checkpoint's calibrated
    ``voxel_threshold`` (voxel models) or ``sampling_threshold`` (HyperCompletion: the
    ``threshold`` option) is the default of that option."""
    options = dict(options or {})
    model, preset, _ = load_model(path)
    calibration = read_config(path).get("calibration", {})
    if "voxel_threshold" in calibration:
        options.setdefault("voxel_threshold", calibration["voxel_threshold"])
    if "sampling_threshold" in calibration:
        options.setdefault("threshold", calibration["sampling_threshold"])
    return completer_for(model, preset, options)


def completer_for(
    model: nn.Module, preset: CompletionPreset, options: dict | None = None
) -> Completer:
    """The completer of a model and its preset (see :func:`completer_from_checkpoint`)."""
    options = dict(options or {})
    refinements = int(options.get("frame_refinements", 1))
    if preset.method == "hyper":
        sampling = preset.sampling
        overrides = {
            k: options[k]
            for k in ("start_points", "iterations", "output_points", "threshold")
            if k in options
        }
        if overrides:
            from dataclasses import replace

            sampling = replace(sampling, **overrides)
        return HyperCompleter(model, sampling, options.get("sampler", "gradient"), refinements)
    samples = int(options.get("mc_samples", preset.model.samples)) if preset.method == "usn" else 1
    return VoxelCompleter(
        model,
        preset.method,
        samples=samples,
        threshold=float(options.get("voxel_threshold", 0.5)),
        output=options.get("voxel_output", "centres"),
        frame_refinements=refinements,
    )
