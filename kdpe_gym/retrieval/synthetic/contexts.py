"""The contexts of the synthetic dataset: what changes around (or on) a concept, and its text.

A context has a label with one ``*`` per concept ("``*`` in a kitchen", "``*`` in front of
``*``"), a kind (the thesis' kinds, :data:`KINDS`) and the scene change that realises it: a
room (floor, sky, light), a view, a pose, an accessory, a prop, a property change, a relation
between several concepts, or a rendition filter applied to the rendered image.

The benchmark's premise (a *known* context, a *new* concept) decides what training sees:

- :func:`evaluation_contexts`: the 62 contexts of the test split;
- :data:`HELD_OUT_CONTEXTS`: one evaluation context per kind that training never shows, so the
  report can compare seen with held-out contexts (context generalisation);
- :func:`training_only_contexts`: contexts of the training set that no test query uses;
- :func:`training_contexts`: what the embedder-training set renders: every evaluation context
  except the held-out ones, plus the training-only ones;
- :data:`SUPPORT_ROOMS`: neutral rooms where support images are shot and nothing else is, so
  a support image's background matches no query's room.
"""

from __future__ import annotations

from dataclasses import dataclass

KINDS: tuple[str, ...] = (
    "recontextualization",
    "view",
    "action",
    "accessorization",
    "property_modification",
    "interaction_object",
    "interaction_concept",
    "rendition",
)
"""Context kinds (ConCon-Chi's, without interaction with a person: there is no person here)."""

SUPPORT_KIND = "support"
"""Kind of the contexts support images are shot in (never a query's kind)."""


@dataclass(frozen=True)
class Room:
    """Floor, sky and light of a scene.

    Attributes:
        floor: floor colour (RGB) and ``floor_second`` the second colour of its texture.
        floor_pattern: ``"checker"``, ``"tiles"`` or ``"plain"``.
        sky_top / sky_bottom: the skybox gradient.
        light: RGB multiplier of the lights (a dim room, a warm sunset).
        surface: an optional table-top (RGB) the concepts stand on.
    """

    floor: tuple[float, float, float]
    floor_second: tuple[float, float, float]
    floor_pattern: str
    sky_top: tuple[float, float, float]
    sky_bottom: tuple[float, float, float]
    light: tuple[float, float, float] = (1.0, 1.0, 1.0)
    surface: tuple[float, float, float] | None = None


STUDIO = Room((0.62, 0.62, 0.6), (0.58, 0.58, 0.56), "plain", (0.9, 0.9, 0.92), (0.7, 0.7, 0.72))
"""The neutral room of support images and of contexts that do not change the room."""


@dataclass(frozen=True)
class Context:
    """One context: its label, kind and the scene change that realises it.

    Attributes:
        key: a unique short id (file names use it).
        label: the text with one ``*`` per concept.
        kind: one of :data:`KINDS`.
        room: the room, or ``None`` for :data:`STUDIO`.
        view: a view preset (``behind``, ``left``, ``right``, ``close``, ``above``, ``low``,
            ``three_quarter_back``, ``far``, ``overhead_close``), or ``None`` for a frontal
            view with jitter.
        pose: ``lying``, ``upside_down``, ``tilted``, ``stacked``, ``floating``,
            ``face_down``, ``lying_other_side``, ``tilted_back``, ``on_ball``, or ``None``.
        accessory: an accessory recipe (see ``scene.ACCESSORIES``), or ``None``.
        prop: a prop recipe placed beside the concept (see ``scene.PROPS``), or ``None``.
        modification: ``no_top``, ``no_sides``, ``no_base``, ``paint:<colour>`` or
            ``transplant_top`` (the first concept wears the second's top part).
        relation: ``next_to``, ``in_front_of``, ``behind``, ``on_top_of``, ``side_by_side``,
            ``between``, ``row``, ``facing``, ``far_apart``, ``stacked_three``, or ``None``.
        rendition: an image filter (see ``rendition.FILTERS``), or ``None``.
    """

    key: str
    label: str
    kind: str
    room: Room | None = None
    view: str | None = None
    pose: str | None = None
    accessory: str | None = None
    prop: str | None = None
    modification: str | None = None
    relation: str | None = None
    rendition: str | None = None

    @property
    def arity(self) -> int:
        """How many concepts the label composes (its ``*`` count)."""
        return self.label.count("*")

    def __post_init__(self) -> None:
        if self.kind not in KINDS and self.kind != SUPPORT_KIND:
            raise ValueError(f"unknown context kind {self.kind!r}")
        if self.arity < 1:
            raise ValueError(f"context {self.key!r}: the label needs at least one '*'")


def _room(key: str, label: str, room: Room) -> Context:
    return Context(key, label, "recontextualization", room=room)


_EVALUATION_ROOMS: tuple[Context, ...] = (
    _room(
        "kitchen",
        "* in a kitchen",
        Room((0.92, 0.92, 0.88), (0.3, 0.3, 0.32), "tiles", (0.95, 0.9, 0.6), (0.8, 0.7, 0.4)),
    ),
    _room(
        "bathroom",
        "* in a bathroom",
        Room((0.5, 0.75, 0.9), (0.95, 0.95, 0.98), "tiles", (0.85, 0.95, 1.0), (0.6, 0.8, 0.9)),
    ),
    _room(
        "bedroom",
        "* in a bedroom",
        Room((0.55, 0.35, 0.2), (0.5, 0.3, 0.18), "plain", (0.9, 0.75, 0.8), (0.6, 0.45, 0.5)),
    ),
    _room(
        "grass",
        "* on the grass",
        Room((0.2, 0.55, 0.15), (0.15, 0.45, 0.1), "checker", (0.5, 0.75, 1.0), (0.85, 0.92, 1.0)),
    ),
    _room(
        "beach",
        "* on a beach",
        Room((0.93, 0.83, 0.6), (0.88, 0.78, 0.55), "plain", (0.3, 0.6, 1.0), (0.7, 0.9, 1.0)),
    ),
    _room(
        "snow",
        "* in the snow",
        Room((0.97, 0.97, 1.0), (0.9, 0.92, 0.97), "plain", (0.75, 0.8, 0.88), (0.9, 0.92, 0.95)),
    ),
    _room(
        "wooden_table",
        "* on a wooden table",
        Room(
            (0.6, 0.6, 0.6),
            (0.55, 0.55, 0.55),
            "plain",
            (0.9, 0.9, 0.9),
            (0.7, 0.7, 0.7),
            surface=(0.55, 0.34, 0.16),
        ),
    ),
    _room(
        "red_carpet",
        "* on a red carpet",
        Room((0.7, 0.05, 0.08), (0.6, 0.03, 0.06), "plain", (0.2, 0.15, 0.2), (0.5, 0.4, 0.3)),
    ),
    _room(
        "blue_rug",
        "* on a blue rug",
        Room((0.15, 0.25, 0.7), (0.9, 0.9, 0.95), "checker", (0.9, 0.9, 0.9), (0.75, 0.75, 0.8)),
    ),
    _room(
        "chessboard",
        "* on a chessboard",
        Room((0.05, 0.05, 0.05), (0.95, 0.95, 0.95), "checker", (0.7, 0.7, 0.7), (0.5, 0.5, 0.5)),
    ),
    _room(
        "dark_room",
        "* in a dark room",
        Room(
            (0.3, 0.3, 0.3),
            (0.25, 0.25, 0.25),
            "plain",
            (0.05, 0.05, 0.08),
            (0.1, 0.1, 0.12),
            light=(0.35, 0.35, 0.4),
        ),
    ),
    _room(
        "night",
        "* outside at night",
        Room(
            (0.15, 0.2, 0.15),
            (0.1, 0.15, 0.1),
            "plain",
            (0.02, 0.03, 0.15),
            (0.1, 0.1, 0.3),
            light=(0.45, 0.5, 0.8),
        ),
    ),
    _room(
        "marble",
        "* on a marble counter",
        Room(
            (0.95, 0.95, 0.95),
            (0.8, 0.8, 0.82),
            "tiles",
            (0.8, 0.8, 0.8),
            (0.6, 0.6, 0.6),
            surface=(0.9, 0.9, 0.92),
        ),
    ),
    _room(
        "office_desk",
        "* on an office desk",
        Room(
            (0.4, 0.4, 0.45),
            (0.35, 0.35, 0.4),
            "plain",
            (0.85, 0.88, 0.9),
            (0.6, 0.65, 0.7),
            surface=(0.25, 0.25, 0.28),
        ),
    ),
    _room(
        "forest",
        "* in a forest",
        Room(
            (0.3, 0.22, 0.1),
            (0.15, 0.35, 0.1),
            "checker",
            (0.2, 0.45, 0.2),
            (0.1, 0.3, 0.1),
            light=(0.8, 0.9, 0.7),
        ),
    ),
    _room(
        "sunset",
        "* at sunset",
        Room(
            (0.55, 0.4, 0.3),
            (0.5, 0.35, 0.25),
            "plain",
            (0.95, 0.45, 0.15),
            (0.6, 0.2, 0.35),
            light=(1.0, 0.65, 0.45),
        ),
    ),
)

_TRAINING_ROOMS: tuple[Context, ...] = (
    _room(
        "desert",
        "* in a desert",
        Room((0.85, 0.65, 0.35), (0.8, 0.6, 0.3), "plain", (0.95, 0.8, 0.5), (0.9, 0.7, 0.4)),
    ),
    _room(
        "garage",
        "* in a garage",
        Room((0.35, 0.35, 0.35), (0.3, 0.3, 0.3), "tiles", (0.5, 0.5, 0.5), (0.3, 0.3, 0.3)),
    ),
    _room(
        "classroom",
        "* in a classroom",
        Room((0.7, 0.55, 0.35), (0.65, 0.5, 0.3), "tiles", (0.2, 0.45, 0.3), (0.9, 0.9, 0.85)),
    ),
    _room(
        "moon",
        "* on the moon",
        Room(
            (0.55, 0.55, 0.55), (0.45, 0.45, 0.45), "checker", (0.0, 0.0, 0.0), (0.05, 0.05, 0.08)
        ),
    ),
    _room(
        "stage",
        "* on a stage",
        Room(
            (0.3, 0.15, 0.05),
            (0.25, 0.1, 0.05),
            "plain",
            (0.5, 0.0, 0.1),
            (0.1, 0.0, 0.05),
            light=(1.0, 0.9, 0.7),
        ),
    ),
    _room(
        "pool",
        "* by a swimming pool",
        Room((0.2, 0.65, 0.85), (0.9, 0.9, 0.9), "tiles", (0.5, 0.8, 1.0), (0.8, 0.95, 1.0)),
    ),
    _room(
        "lab",
        "* in a laboratory",
        Room((0.9, 0.9, 0.92), (0.85, 0.88, 0.9), "tiles", (0.85, 0.95, 0.95), (0.7, 0.8, 0.8)),
    ),
    _room(
        "picnic",
        "* on a picnic blanket",
        Room((0.85, 0.1, 0.1), (0.95, 0.95, 0.95), "checker", (0.5, 0.75, 1.0), (0.8, 0.9, 1.0)),
    ),
    _room(
        "shelf",
        "* on a bookshelf",
        Room(
            (0.5, 0.5, 0.5),
            (0.5, 0.5, 0.5),
            "plain",
            (0.8, 0.8, 0.8),
            (0.6, 0.6, 0.6),
            surface=(0.35, 0.2, 0.1),
        ),
    ),
    _room(
        "foggy",
        "* on a foggy morning",
        Room(
            (0.6, 0.62, 0.6),
            (0.55, 0.57, 0.55),
            "plain",
            (0.85, 0.85, 0.85),
            (0.85, 0.85, 0.85),
            light=(0.7, 0.7, 0.7),
        ),
    ),
)


def evaluation_contexts() -> tuple[Context, ...]:
    """The 62 contexts of the synthetic test split (54 single-concept, 8 multi-concept)."""
    return (
        *_EVALUATION_ROOMS,
        Context("behind", "* seen from behind", "view", view="behind"),
        Context("left", "* seen from its left side", "view", view="left"),
        Context("right", "* seen from its right side", "view", view="right"),
        Context("close_up", "a close-up of *", "view", view="close"),
        Context("above", "* seen from above", "view", view="above"),
        Context("low_angle", "* seen from a low angle", "view", view="low"),
        Context("lying", "* lying on its side", "action", pose="lying"),
        Context("upside_down", "* upside down", "action", pose="upside_down"),
        Context("tilted", "* tilted forward", "action", pose="tilted"),
        Context("stacked", "* stacked on a pile of boxes", "action", pose="stacked"),
        Context("floating", "* floating in the air", "action", pose="floating"),
        Context("face_down", "* lying face down", "action", pose="face_down"),
        Context("top_hat", "* wearing a top hat", "accessorization", accessory="top_hat"),
        Context("party_hat", "* wearing a party hat", "accessorization", accessory="party_hat"),
        Context("sunglasses", "* wearing sunglasses", "accessorization", accessory="sunglasses"),
        Context("scarf", "* with a scarf", "accessorization", accessory="scarf"),
        Context("backpack", "* carrying a backpack", "accessorization", accessory="backpack"),
        Context("crown", "* wearing a crown", "accessorization", accessory="crown"),
        Context("bow_tie", "* wearing a bow tie", "accessorization", accessory="bow_tie"),
        Context("balloon", "* holding a balloon", "accessorization", accessory="balloon"),
        Context("no_top", "* without its top part", "property_modification", modification="no_top"),
        Context(
            "transplant",
            "* with the top part of *",
            "property_modification",
            modification="transplant_top",
        ),
        Context(
            "no_sides", "* without its side parts", "property_modification", modification="no_sides"
        ),
        Context("gold", "* painted gold", "property_modification", modification="paint:gold"),
        Context("mug", "* next to a mug", "interaction_object", prop="mug"),
        Context("ball", "* with a red ball", "interaction_object", prop="ball"),
        Context("lemon", "* next to a lemon", "interaction_object", prop="lemon"),
        Context("bottle", "* beside a bottle", "interaction_object", prop="bottle"),
        Context("bread", "* next to a loaf of bread", "interaction_object", prop="bread"),
        Context("cereal", "* in front of a cereal box", "interaction_object", prop="cereal"),
        Context(
            "cardboard_box", "* inside a cardboard box", "interaction_object", prop="cardboard_box"
        ),
        Context("can", "* next to a tin can", "interaction_object", prop="can"),
        Context("grayscale", "a grayscale photo of *", "rendition", rendition="grayscale"),
        Context("sketch", "a sketch of *", "rendition", rendition="sketch"),
        Context("blurred", "a blurry photo of *", "rendition", rendition="blur"),
        Context("posterised", "a posterised picture of *", "rendition", rendition="posterise"),
        Context("negative", "a colour-inverted photo of *", "rendition", rendition="invert"),
        Context("pixelated", "a pixelated image of *", "rendition", rendition="pixelate"),
        Context("sepia", "a sepia photo of *", "rendition", rendition="sepia"),
        Context("next_to", "* next to *", "interaction_concept", relation="next_to"),
        Context("between", "* between * and *", "interaction_concept", relation="between"),
        Context("in_front_of", "* in front of *", "interaction_concept", relation="in_front_of"),
        Context("behind_of", "* behind *", "interaction_concept", relation="behind"),
        Context("on_top_of", "* on top of *", "interaction_concept", relation="on_top_of"),
        Context(
            "side_by_side", "* and * side by side", "interaction_concept", relation="side_by_side"
        ),
        Context("row", "*, * and * in a row", "interaction_concept", relation="row"),
    )


HELD_OUT_CONTEXTS: frozenset[str] = frozenset(
    {
        "bedroom",
        "low_angle",
        "floating",
        "bow_tie",
        "no_sides",
        "can",
        "posterised",
        "on_top_of",
    }
)
"""Keys of the evaluation contexts (one per kind) that the embedder-training set never shows."""

SUPPORT_ROOMS: tuple[Context, ...] = tuple(
    Context(f"support_{name}", "a photo of *", SUPPORT_KIND, room=room)
    for name, room in (
        (
            "sage",
            Room(
                (0.58, 0.66, 0.56), (0.55, 0.63, 0.53), "plain", (0.8, 0.86, 0.8), (0.62, 0.7, 0.62)
            ),
        ),
        (
            "sand",
            Room(
                (0.76, 0.7, 0.6), (0.72, 0.66, 0.56), "plain", (0.92, 0.88, 0.8), (0.75, 0.7, 0.62)
            ),
        ),
        (
            "slate",
            Room(
                (0.42, 0.46, 0.52), (0.4, 0.44, 0.5), "plain", (0.7, 0.75, 0.82), (0.5, 0.55, 0.62)
            ),
        ),
        (
            "lilac",
            Room(
                (0.68, 0.62, 0.74),
                (0.65, 0.59, 0.71),
                "plain",
                (0.88, 0.84, 0.92),
                (0.7, 0.65, 0.76),
            ),
        ),
    )
)
"""The rooms of support images: plain backdrops no query context uses (not the studio, which is
the room of every context that does not change the room)."""


def training_only_contexts() -> tuple[Context, ...]:
    """Contexts of the embedder-training set that no test query uses."""
    return (
        *_TRAINING_ROOMS,
        Context(
            "three_quarter_back",
            "* seen from behind at an angle",
            "view",
            view="three_quarter_back",
        ),
        Context("far", "* seen from far away", "view", view="far"),
        Context("overhead_close", "a close view of * from above", "view", view="overhead_close"),
        Context("lying_other", "* lying on its other side", "action", pose="lying_other_side"),
        Context("tilted_back", "* leaning backwards", "action", pose="tilted_back"),
        Context("on_ball", "* balancing on a ball", "action", pose="on_ball"),
        Context("helmet", "* wearing a helmet", "accessorization", accessory="helmet"),
        Context("necklace", "* wearing a necklace", "accessorization", accessory="necklace"),
        Context("cape", "* wearing a cape", "accessorization", accessory="cape"),
        Context("flag", "* carrying a flag", "accessorization", accessory="flag"),
        Context("no_base", "* without its base", "property_modification", modification="no_base"),
        Context("white", "* painted white", "property_modification", modification="paint:white"),
        Context("black", "* painted black", "property_modification", modification="paint:black"),
        Context("milk", "* next to a milk carton", "interaction_object", prop="milk"),
        Context("blocks", "* with toy blocks", "interaction_object", prop="blocks"),
        Context("plate", "* on a plate", "interaction_object", prop="plate"),
        Context("vase", "* beside a vase", "interaction_object", prop="vase"),
        Context("contrast", "a high-contrast photo of *", "rendition", rendition="contrast"),
        Context("red_tint", "a red-tinted photo of *", "rendition", rendition="red_tint"),
        Context("mirrored", "a mirrored photo of *", "rendition", rendition="mirror"),
        Context("outline", "a cartoon of *", "rendition", rendition="cartoon"),
        Context("facing", "* facing *", "interaction_concept", relation="facing"),
        Context("far_apart", "* far away from *", "interaction_concept", relation="far_apart"),
        Context("stacked_three", "* on * on *", "interaction_concept", relation="stacked_three"),
    )


def training_contexts() -> tuple[Context, ...]:
    """The contexts of the embedder-training set: the evaluation contexts that are not held out
    (the benchmark's premise: the context is known, the concept is new) and the training-only
    ones."""
    seen = tuple(c for c in evaluation_contexts() if c.key not in HELD_OUT_CONTEXTS)
    return (*seen, *training_only_contexts())
