"""Synthetic personal concepts: toy-like objects built from parts, and chimeras of two kinds.

Each category (robot, bird, mushroom, lamp, rocket…) says which recipe (``shapes.RECIPES``)
makes its base, body, top part and side parts, and what they are called. A concept draws its
category's proportions, colours and textures from a seeded generator; a **chimera** takes the
base and body of one category and the top and side parts of another (as ConCon-Chi's puppets
crafted from two tools). Descriptions come from the construction:

- ``coarse``: the category only ("a toy robot"; "a toy" for a chimera);
- ``discriminative``: the body's colour and the most telling part ("a red toy robot with a
  blue antenna");
- ``rich``: every part with its colour and texture.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from kdpe_gym.retrieval.synthetic.shapes import (
    RECIPES,
    Anchor,
    Geom,
    part_half_width,
    part_height,
)

PALETTE: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.12, 0.1),
    "orange": (0.95, 0.5, 0.08),
    "yellow": (0.95, 0.85, 0.15),
    "lime": (0.6, 0.9, 0.2),
    "green": (0.12, 0.6, 0.2),
    "teal": (0.1, 0.6, 0.6),
    "cyan": (0.3, 0.85, 0.95),
    "blue": (0.12, 0.3, 0.85),
    "navy": (0.08, 0.1, 0.4),
    "purple": (0.5, 0.2, 0.7),
    "pink": (0.95, 0.5, 0.7),
    "magenta": (0.85, 0.1, 0.6),
    "brown": (0.45, 0.28, 0.12),
    "beige": (0.88, 0.8, 0.62),
    "white": (0.95, 0.95, 0.95),
    "grey": (0.5, 0.5, 0.5),
    "black": (0.08, 0.08, 0.08),
    "gold": (0.85, 0.68, 0.2),
}
"""Colour names used by concepts and descriptions, and their RGB."""

PATTERNS: tuple[str | None, ...] = (None, None, None, "checkered", "tiled")
"""Textures a part may get (plain is the most common)."""

ROLES: tuple[str, ...] = ("base", "body", "top", "side")


@dataclass(frozen=True)
class PartChoice:
    """How a category may make one of its parts: recipe, noun, dimension ranges."""

    recipe: str
    noun: str
    low: tuple[float, ...]
    high: tuple[float, ...]


@dataclass(frozen=True)
class Category:
    """An object category: the part choices for each role."""

    name: str
    base: tuple[PartChoice, ...]
    body: tuple[PartChoice, ...]
    top: tuple[PartChoice, ...]
    side: tuple[PartChoice, ...]

    def choices(self, role: str) -> tuple[PartChoice, ...]:
        """The choices of one role."""
        return getattr(self, role)


def _c(recipe: str, noun: str, low: Iterable[float], high: Iterable[float]) -> PartChoice:
    return PartChoice(recipe, noun, tuple(low), tuple(high))


CATEGORIES: tuple[Category, ...] = (
    Category(
        "robot",
        base=(
            _c("legs", "legs", (0.04, 0.06), (0.06, 0.1)),
            _c("wheels_base", "wheels", (0.06, 0.025), (0.08, 0.035)),
        ),
        body=(_c("box_body", "body", (0.06, 0.12), (0.09, 0.18)),),
        top=(
            _c("box_head", "head", (0.045,), (0.065,)),
            _c("antenna", "antenna", (0.08,), (0.14,)),
        ),
        side=(_c("arms", "arms", (0.06,), (0.1,)),),
    ),
    Category(
        "bird",
        base=(_c("legs", "legs", (0.03, 0.05), (0.045, 0.08)),),
        body=(_c("ellipsoid_body", "body", (0.06, 0.1), (0.08, 0.14)),),
        top=(_c("beak_head", "head", (0.04,), (0.055,)),),
        side=(_c("wings", "wings", (0.08,), (0.13,)),),
    ),
    Category(
        "mushroom",
        base=(_c("disc_base", "foot", (0.05, 0.015), (0.07, 0.03)),),
        body=(_c("cylinder_body", "stem", (0.03, 0.08), (0.045, 0.14)),),
        top=(_c("cap", "cap", (0.09,), (0.13,)),),
        side=(_c("buttons", "spots", (0.012,), (0.018,)),),
    ),
    Category(
        "lamp",
        base=(_c("disc_base", "base", (0.07, 0.015), (0.09, 0.03)),),
        body=(_c("capsule_body", "pole", (0.015, 0.14), (0.022, 0.22)),),
        top=(_c("shade", "shade", (0.07, 0.06), (0.1, 0.09)),),
        side=(_c("handle", "switch handle", (0.03,), (0.05,)),),
    ),
    Category(
        "rocket",
        base=(_c("disc_base", "exhaust", (0.035, 0.02), (0.05, 0.035)),),
        body=(_c("cylinder_body", "hull", (0.04, 0.14), (0.055, 0.22)),),
        top=(_c("nose_cone", "nose cone", (0.05,), (0.09,)),),
        side=(_c("fins", "fins", (0.05,), (0.08,)),),
    ),
    Category(
        "cactus",
        base=(_c("pot_base", "pot", (0.06, 0.05), (0.08, 0.08)),),
        body=(_c("capsule_body", "trunk", (0.03, 0.12), (0.045, 0.2)),),
        top=(_c("flower", "flower", (0.025,), (0.035,)),),
        side=(_c("arms", "branches", (0.04,), (0.07,)),),
    ),
    Category(
        "teddy bear",
        base=(_c("legs", "feet", (0.035, 0.03), (0.05, 0.05)),),
        body=(_c("sphere_body", "belly", (0.06,), (0.085,)),),
        top=(_c("sphere_head", "head", (0.045,), (0.06,)), _c("ears", "ears", (0.025,), (0.035,))),
        side=(_c("arms", "paws", (0.04,), (0.07,)),),
    ),
    Category(
        "bottle",
        base=(_c("disc_base", "coaster", (0.05, 0.01), (0.07, 0.02)),),
        body=(_c("bottle_body", "bottle", (0.16,), (0.24,)),),
        top=(
            _c("antenna", "straw", (0.06,), (0.1,)),
            _c("lemon_top", "lemon cap", (0.04,), (0.06,)),
        ),
        side=(_c("handle", "handle", (0.03,), (0.05,)),),
    ),
    Category(
        "milk carton",
        base=(_c("legs", "legs", (0.025, 0.03), (0.035, 0.05)),),
        body=(_c("milk_body", "carton", (0.16,), (0.24,)),),
        top=(_c("sphere_head", "head", (0.035,), (0.05,)),),
        side=(_c("arms", "arms", (0.04,), (0.07,)),),
    ),
    Category(
        "can",
        base=(_c("wheels_base", "wheels", (0.04, 0.02), (0.05, 0.03)),),
        body=(_c("can_body", "can", (0.1,), (0.16,)),),
        top=(_c("turret", "lid", (0.035, 0.02), (0.045, 0.03)),),
        side=(_c("handle", "handle", (0.03,), (0.05,)),),
    ),
    Category(
        "octopus",
        base=(_c("disc_base", "rock", (0.07, 0.015), (0.09, 0.03)),),
        body=(_c("sphere_body", "mantle", (0.06,), (0.085,)),),
        top=(_c("sphere_head", "head", (0.04,), (0.055,)),),
        side=(_c("tentacles", "tentacles", (0.08,), (0.12,)),),
    ),
    Category(
        "tower",
        base=(_c("disc_base", "plinth", (0.08, 0.02), (0.1, 0.035)),),
        body=(_c("box_body", "wall", (0.05, 0.12), (0.07, 0.2)),),
        top=(_c("turret", "turret", (0.04, 0.04), (0.055, 0.07)),),
        side=(_c("buttons", "windows", (0.012,), (0.018,)),),
    ),
    Category(
        "car",
        base=(_c("disc_base", "chassis", (0.08, 0.015), (0.1, 0.025)),),
        body=(_c("box_body", "body", (0.07, 0.06), (0.09, 0.09)),),
        top=(_c("box_head", "cabin", (0.04,), (0.055,)),),
        side=(_c("side_wheels", "wheels", (0.025,), (0.035,)),),
    ),
    Category(
        "snack",
        base=(_c("legs", "legs", (0.03, 0.04), (0.045, 0.06)),),
        body=(
            _c("bread_body", "loaf", (0.08,), (0.12,)),
            _c("cereal_body", "cereal box", (0.16,), (0.22,)),
        ),
        top=(_c("ears", "ears", (0.02,), (0.03,)), _c("can_top", "can hat", (0.04,), (0.06,))),
        side=(_c("arms", "arms", (0.04,), (0.07,)),),
    ),
)
"""The object categories concepts are drawn from."""

_CATEGORY_BY_NAME = {category.name: category for category in CATEGORIES}


@dataclass(frozen=True)
class Part:
    """One drawn part of a concept."""

    role: str
    recipe: str
    noun: str
    dims: tuple[float, ...]
    colour: str
    pattern: str | None
    accent: str
    source_category: str

    def phrase(self) -> str:
        """ "a red checkered head" / "blue wings" for descriptions."""
        texture = f" {self.pattern}" if self.pattern else ""
        words = f"{self.colour}{texture} {self.noun}"
        plural = self.noun.endswith("s")
        return words if plural else f"{_article(self.colour)} {words}"


@dataclass(frozen=True)
class ConceptDesign:
    """A synthetic concept: its name, categories and parts (base, body, top, side)."""

    name: str
    categories: tuple[str, ...]
    parts: tuple[Part, ...]

    @property
    def chimeric(self) -> bool:
        """Whether the concept combines parts of two categories."""
        return len(self.categories) > 1

    def part(self, role: str) -> Part:
        """The concept's part of ``role``."""
        for part in self.parts:
            if part.role == role:
                return part
        raise KeyError(role)

    def with_part(self, part: Part) -> ConceptDesign:
        """A copy with the part of ``part.role`` replaced (e.g. another concept's top)."""
        parts = tuple(part if p.role == part.role else p for p in self.parts)
        return replace(self, parts=parts)

    def geoms(self, omit: Iterable[str] = (), recolour: str | None = None) -> tuple[Geom, ...]:
        """The concept's geoms, standing on z = 0 and facing +x.

        Args:
            omit: roles to leave out ("a part missing").
            recolour: paint every part this colour ("painted gold").
        """
        omitted = set(omit)
        base, body, top, side = (self.part(role) for role in ROLES)
        base_height = part_height(base.recipe, base.dims)
        body_height = part_height(body.recipe, body.dims)
        half_width = part_half_width(body.recipe, body.dims)
        geoms: list[Geom] = []
        anchors = {
            "base": Anchor(0.0, half_width, body_height, base_height),
            "body": Anchor(base_height, half_width, body_height, base_height),
            "top": Anchor(base_height + body_height, half_width, body_height, base_height),
            "side": Anchor(base_height, half_width, body_height, base_height),
        }
        for part in (base, body, top, side):
            if part.role in omitted:
                continue
            made = RECIPES[part.recipe](
                part.dims, anchors[part.role], part.colour, part.pattern, part.accent
            )
            if recolour is not None:
                made = tuple(geom.recoloured(recolour) for geom in made)
            geoms.extend(made)
        return tuple(geoms)

    def descriptions(self) -> tuple[str, str, str]:
        """(coarse, discriminative, rich) descriptions generated from the construction."""
        body, top, side, base = (self.part(role) for role in ("body", "top", "side", "base"))
        if self.chimeric:
            kind = f"{self.categories[0]} toy with the parts of a {self.categories[1]}"
            coarse = "a toy"
        else:
            kind = f"toy {self.categories[0]}"
            coarse = f"a toy {self.categories[0]}"
        discriminative = f"{_article(body.colour)} {body.colour} {kind} with {top.phrase()}"
        rich = (
            f"{_article(body.colour)} {body.colour}{' ' + body.pattern if body.pattern else ''} "
            f"{kind}: its {body.noun} stands on {base.phrase()}, with {top.phrase()} on top "
            f"and {side.phrase()} on its sides"
        )
        return coarse, discriminative, rich


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _uniform(rng: np.random.Generator, choice: PartChoice) -> tuple[float, ...]:
    return tuple(
        round(float(rng.uniform(low, high)), 4)
        for low, high in zip(choice.low, choice.high, strict=True)
    )


def _draw_part(
    rng: np.random.Generator, category: Category, role: str, recipe: str | None = None
) -> Part:
    choices = category.choices(role)
    if recipe is not None:
        choices = tuple(choice for choice in choices if choice.recipe == recipe)
    choice = choices[int(rng.integers(len(choices)))]
    colours = list(PALETTE)
    colour = colours[int(rng.integers(len(colours)))]
    accent = colours[int(rng.integers(len(colours)))]
    pattern = PATTERNS[int(rng.integers(len(PATTERNS)))]
    return Part(
        role,
        choice.recipe,
        choice.noun,
        _uniform(rng, choice),
        colour,
        pattern,
        accent,
        category.name,
    )


_SYLLABLES = ("ba", "zo", "ki", "lu", "mo", "ri", "pe", "xa", "du", "fi", "no", "te", "vy", "go")


def _name(rng: np.random.Generator, categories: tuple[str, ...], taken: set[str]) -> str:
    """A ConCon-Chi-like capitalised name ("BIRDYER"), unique among ``taken``."""
    stems = [c.replace(" ", "")[: 4 if len(categories) == 1 else 3].upper() for c in categories]
    for _ in range(1000):
        tail = "".join(_SYLLABLES[int(i)] for i in rng.integers(len(_SYLLABLES), size=2))
        name = "".join(stems) + tail.upper()
        if name not in taken:
            taken.add(name)
            return name
    raise RuntimeError("could not draw a fresh concept name")


def design_concepts(
    rng: np.random.Generator, count: int, chimeras: int, taken_names: set[str]
) -> tuple[ConceptDesign, ...]:
    """Draw ``count`` concepts, ``chimeras`` of them chimeric, with names not in ``taken_names``.

    Common concepts cycle through the categories (in a seeded order) so that the set is as
    varied as the category list allows; ``taken_names`` is updated with the new names.
    """
    if not 0 <= chimeras <= count:
        raise ValueError(f"chimeras must lie in [0, {count}], got {chimeras}")
    order = [CATEGORIES[int(i)] for i in rng.permutation(len(CATEGORIES))]
    designs: list[ConceptDesign] = []
    for index in range(count - chimeras):
        category = order[index % len(order)]
        parts = tuple(_draw_part(rng, category, role) for role in ROLES)
        designs.append(
            ConceptDesign(_name(rng, (category.name,), taken_names), (category.name,), parts)
        )
    for _ in range(chimeras):
        first, second = (CATEGORIES[int(i)] for i in rng.choice(len(CATEGORIES), 2, replace=False))
        parts = (
            _draw_part(rng, first, "base"),
            _draw_part(rng, first, "body"),
            _draw_part(rng, second, "top"),
            _draw_part(rng, second, "side"),
        )
        names = (first.name, second.name)
        designs.append(ConceptDesign(_name(rng, names, taken_names), names, parts))
    # Chimeras are mixed in among the common concepts rather than listed last.
    shuffled = [designs[int(i)] for i in rng.permutation(len(designs))]
    return tuple(shuffled)


def resembles(candidate: ConceptDesign, reference: ConceptDesign) -> bool:
    """Whether ``candidate`` could be mistaken for ``reference``: the same categories and either
    the same body colour or the same top part (recipe and colour), the two things the
    discriminative description names."""
    if candidate.categories != reference.categories:
        return False
    same_body = candidate.part("body").colour == reference.part("body").colour
    top, other = candidate.part("top"), reference.part("top")
    same_top = (top.recipe, top.colour) == (other.recipe, other.colour)
    return same_body or same_top


def design_training_concepts(
    rng: np.random.Generator,
    count: int,
    chimeras: int,
    avoid: Sequence[ConceptDesign],
    taken_names: set[str],
) -> tuple[ConceptDesign, ...]:
    """``count`` pre-training concepts (``chimeras`` chimeric) none of which resembles a concept
    of ``avoid`` (:func:`resembles`) or pairs the categories of one of its chimeras, so an
    embedder trained on them has seen the categories, colours and parts of the evaluation
    concepts but never one of them, nor one of their chimera pairings."""
    if not 0 <= chimeras <= count:
        raise ValueError(f"chimeras must lie in [0, {count}], got {chimeras}")
    pairings = {frozenset(c.categories) for c in avoid if c.chimeric}
    designs: list[ConceptDesign] = []
    order = [CATEGORIES[int(i)] for i in rng.permutation(len(CATEGORIES))]
    attempts = 0
    while len(designs) < count:
        attempts += 1
        if attempts > 200 * count + 1000:
            raise RuntimeError("could not draw enough training concepts unlike the test ones")
        if len(designs) < count - chimeras:
            categories: tuple[Category, ...] = (order[len(designs) % len(order)],)
            parts = tuple(_draw_part(rng, categories[0], role) for role in ROLES)
        else:
            picked = rng.choice(len(CATEGORIES), 2, replace=False)
            categories = tuple(CATEGORIES[int(i)] for i in picked)
            if frozenset(c.name for c in categories) in pairings:
                continue
            parts = (
                _draw_part(rng, categories[0], "base"),
                _draw_part(rng, categories[0], "body"),
                _draw_part(rng, categories[1], "top"),
                _draw_part(rng, categories[1], "side"),
            )
        names = tuple(c.name for c in categories)
        probe = ConceptDesign("", names, parts)
        if any(resembles(probe, reference) for reference in avoid):
            continue
        designs.append(ConceptDesign(_name(rng, names, taken_names), names, parts))
    return tuple(designs)


def lookalike(rng: np.random.Generator, concept: ConceptDesign, taken: set[str]) -> ConceptDesign:
    """A hard negative: the same categories and recipes, other colours and proportions."""
    parts = []
    for part in concept.parts:
        category = _CATEGORY_BY_NAME[part.source_category]
        parts.append(_draw_part(rng, category, part.role, recipe=part.recipe))
    return ConceptDesign(_name(rng, concept.categories, taken), concept.categories, tuple(parts))
