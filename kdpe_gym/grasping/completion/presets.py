"""Named configurations of the three completion methods: ``paper`` and ``cpu-small``.

``paper`` is the thesis' setting (ch. 6): the reference sizes of each network, 16384 queries
per shape, Adam 1e-4, batch 32, gradient clipping by value 1. ``cpu-small`` is sized to train a
useful model on a 2-core CPU in minutes: narrower networks, fewer queries per shape, batch 8.
The voxel baselines use a larger learning rate (1e-3) so that a thousand steps suffice;
HyperCompletion keeps the paper's 1e-4: at 1e-3 its implicit output collapsed to the label
prior (the same confidence everywhere) within 250 steps, while at 1e-4 it separated surface
from off-surface queries within 30 steps (measured on this data). The loss, labels, query mix
and sampling are the same in both presets.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.models.hyper import HyperConfig
from kdpe_gym.grasping.completion.models.usn import USNConfig
from kdpe_gym.grasping.completion.models.varley import VarleyConfig

METHODS = ("hyper", "varley", "usn")
PRESET_NAMES = ("paper", "cpu-small")
LABEL_UNITS = ("normalised", "metres")
OFF_CUBE_RULES = ("clamp", "resample")
ModelConfig = HyperConfig | VarleyConfig | USNConfig


@dataclass(frozen=True)
class SamplingConfig:
    """Gradient-based sampling (thesis Algorithm 1) of a HyperCompletion model.

    Attributes:
        start_points: N(0, I) starting points (the thesis uses 2×10⁵).
        iterations: Adam steps on BCE(g(x), 1).
        lr: Adam's learning rate.
        threshold: τ, the confidence a point needs to be kept.
        output_points: farthest-point-sampled size of the kept set.
        unit_cube_only: keep only points inside [-0.5, 0.5]³, where g was trained (the
            training queries are clipped to it). Outside, g is an extrapolation: with
            N(0, I) start points (94 % of them outside the cube) a quarter of a ``cpu-small``
            model's kept points lay outside, up to all of them for some shapes (measured).
    """

    start_points: int = 200_000
    iterations: int = 20
    lr: float = 0.1
    threshold: float = 0.85
    output_points: int = 16384
    unit_cube_only: bool = True


@dataclass(frozen=True)
class CompletionPreset:
    """Everything that defines one training run of one method, except data and output folder.

    Attributes:
        name: preset name on the command line.
        method: ``hyper``, ``varley`` or ``usn``.
        model: the network's sizes.
        steps: optimizer steps.
        batch_size: shapes per step.
        lr: Adam's learning rate.
        clip_value: gradient clipping by value.
        queries: implicit-network queries per shape (``hyper``).
        surface_fraction, noisy_fraction: query mix (the rest is uniform in the unit cube).
        noise_std: standard deviation of the near-surface queries' offset.
        label_voxel: side of the voxel whose ground-truth occupancy labels a query, in
            ``label_units``.
        label_units: ``"normalised"`` (default): ``label_voxel`` is a side in the unit cube, as
            the reference code's ``tolerance = 0.005`` (andrearosasco/pcr: a 200³ label grid
            of the normalised cube, a fifth of a 40³ metric cell); ``"metres"``: a side in the
            world, divided by each shape's scale — what checkpoints before this field were
            trained with (0.005 m = 1.0–4.1 metric cells, median 1.6, on the env's objects: a
            band whose perfect model scores 0.39 Jaccard against 0.91 for the reference's).
        save_every: steps between resumable checkpoints.
        sampling: how a trained ``hyper`` model is sampled at completion time.
        seed: training seed (weights, data order, queries, dropout).
        encoder_lr: ``hyper``: the encoder's own rate (grouper, transformer, global head),
            the hypernetwork's heads keeping ``lr``; ``None``: ``lr`` for every parameter.
        warmup_steps: every rate rises linearly from 0 over this many steps (0: none).
        off_cube: what becomes of a near-surface query whose offset takes it out of the unit
            cube: ``"clamp"`` (the default, as the reference code) moves it onto the nearest
            face, where the normalised frame puts the objects' end faces, so the faces collect
            extra off-surface labels; ``"resample"`` draws its offset again until it lands
            inside.
    """

    name: str
    method: str
    model: ModelConfig
    steps: int
    batch_size: int
    lr: float = 1e-4
    clip_value: float = 1.0
    queries: int = 16384
    surface_fraction: float = 0.5
    noisy_fraction: float = 0.4
    noise_std: float = 0.1
    label_voxel: float = 0.005
    label_units: str = "normalised"
    save_every: int = 500
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    seed: int = 0
    encoder_lr: float | None = None
    warmup_steps: int = 0
    off_cube: str = "clamp"

    def __post_init__(self) -> None:
        if self.encoder_lr is not None and self.method != "hyper":
            raise InputError(f"encoder_lr applies to the hyper method only, not {self.method!r}")
        if self.warmup_steps < 0:
            raise InputError(f"warmup_steps must be >= 0, got {self.warmup_steps}")
        if self.off_cube not in OFF_CUBE_RULES:
            raise InputError(
                f"unknown off-cube rule {self.off_cube!r}; choose one of {OFF_CUBE_RULES}"
            )
        if self.label_units not in LABEL_UNITS:
            raise InputError(
                f"unknown label units {self.label_units!r}; choose one of {LABEL_UNITS}"
            )

    def with_overrides(self, **changes: Any) -> CompletionPreset:
        """A copy with some fields changed (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def to_json(self) -> dict[str, Any]:
        """JSON-safe form (the model config nested)."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CompletionPreset:
        """Inverse of :meth:`to_json`."""
        data = dict(data)
        config_class = MODEL_CONFIGS[data["method"]]
        model = {k: tuple(v) if isinstance(v, list) else v for k, v in data["model"].items()}
        data["model"] = config_class(**model)
        data["sampling"] = SamplingConfig(**data["sampling"])
        data.setdefault("label_units", "metres")  # checkpoints older than the field
        return cls(**data)


MODEL_CONFIGS: dict[str, type] = {"hyper": HyperConfig, "varley": VarleyConfig, "usn": USNConfig}

_CPU_SAMPLING = SamplingConfig(
    start_points=8192, iterations=20, lr=0.1, threshold=0.85, output_points=4096
)

PRESETS: dict[tuple[str, str], CompletionPreset] = {
    ("hyper", "paper"): CompletionPreset(
        name="paper", method="hyper", model=HyperConfig(), steps=100_000, batch_size=32
    ),
    ("hyper", "cpu-small"): CompletionPreset(
        name="cpu-small",
        method="hyper",
        model=HyperConfig(
            grouper_k=8,
            proxy_counts=(256, 64),
            grouper_channels=(16, 32, 32, 64),
            embed_dim=96,
            depth=2,
            num_heads=4,
            global_dims=(256, 256),
        ),
        steps=1500,
        batch_size=8,
        lr=1e-4,
        queries=4096,
        save_every=250,
        sampling=_CPU_SAMPLING,
    ),
    ("varley", "paper"): CompletionPreset(
        name="paper", method="varley", model=VarleyConfig(), steps=100_000, batch_size=32
    ),
    ("varley", "cpu-small"): CompletionPreset(
        name="cpu-small",
        method="varley",
        model=VarleyConfig(filters=8, hidden=256),
        steps=1500,
        batch_size=8,
        lr=1e-3,
        save_every=250,
    ),
    ("usn", "paper"): CompletionPreset(
        name="paper", method="usn", model=USNConfig(), steps=100_000, batch_size=32
    ),
    ("usn", "cpu-small"): CompletionPreset(
        name="cpu-small",
        method="usn",
        model=USNConfig(channels=(16, 32, 64), bottleneck=256),
        steps=1500,
        batch_size=8,
        lr=1e-3,
        save_every=250,
    ),
}


def widened_hyper(
    model: HyperConfig,
    encoder_width: float | None = None,
    implicit_dims: tuple[int, ...] | None = None,
) -> HyperConfig:
    """``model`` with its encoder's widths (grouper channels, transformer width, global head)
    scaled by ``encoder_width`` and/or its generated implicit network's hidden widths set to
    ``implicit_dims``: the capacity ablations. The transformer width is rounded to a multiple
    of its heads, the other widths to multiples of 4 (the grouper's group count)."""
    if encoder_width is not None and encoder_width <= 0:
        raise InputError(f"encoder width factor must be > 0, got {encoder_width}")
    changes: dict[str, Any] = {}
    if encoder_width is not None:

        def scaled(width: int, multiple: int = 4) -> int:
            return max(multiple, round(width * encoder_width / multiple) * multiple)

        changes["grouper_channels"] = tuple(scaled(c) for c in model.grouper_channels)
        changes["embed_dim"] = scaled(model.embed_dim, model.num_heads)
        changes["global_dims"] = tuple(scaled(d) for d in model.global_dims)
    if implicit_dims is not None:
        changes["implicit_dims"] = tuple(implicit_dims)
    return replace(model, **changes)


def get_preset(method: str, name: str) -> CompletionPreset:
    """The preset ``name`` of ``method``; :class:`InputError` naming the choices otherwise."""
    if method not in METHODS:
        raise InputError(f"unknown completion method {method!r}; choose one of {METHODS}")
    if name not in PRESET_NAMES:
        raise InputError(f"unknown completion preset {name!r}; choose one of {PRESET_NAMES}")
    return PRESETS[(method, name)]
