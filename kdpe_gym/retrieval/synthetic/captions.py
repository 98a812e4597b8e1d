"""Captions of the embedder-training images: varied in wording, always true of the image.

A test query names its concept once, in one fixed form, inside a fixed context label. An
embedder trained on captions in that one form memorises whole descriptions; varied captions
make it learn the words apart (colour, category, part). Each training image gets its own
caption, drawn from:

- a description of each concept in one of several forms (:data:`DESCRIPTION_FORMS`): the
  dataset's discriminative and rich descriptions, the body colour and category alone, another
  word order ("a toy robot in red with …"), the side part instead of the top, both parts, a
  synonym of "toy" (captions naming several concepts use the short forms only);
- the context's label as the test split writes it, or with a neutral prefix ("a photo of",
  "an image of", "there is") — the context words themselves are never changed, so the
  vocabulary of the evaluation contexts is the vocabulary training teaches;
- optionally (``SyntheticConfig.scene_captions``), for a share of the images, the context
  alone (:func:`scene_caption`).

:func:`flippable` says whether a horizontal flip keeps a caption true (not when it speaks of
left or right, of a mirror image, or of an order in a row).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence

import numpy as np

from kdpe_gym.retrieval.synthetic.concepts import ConceptDesign
from kdpe_gym.retrieval.synthetic.contexts import Context


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _kind(concept: ConceptDesign, toy: str = "toy") -> str:
    if concept.chimeric:
        return f"{concept.categories[0]} {toy} with the parts of a {concept.categories[1]}"
    if toy == "toy":
        return f"toy {concept.categories[0]}"
    return f"{concept.categories[0]} {toy}"


def _discriminative(concept: ConceptDesign) -> str:
    return concept.descriptions()[1]


def _rich(concept: ConceptDesign) -> str:
    return concept.descriptions()[2]


def _colour_and_kind(concept: ConceptDesign) -> str:
    colour = concept.part("body").colour
    return f"{_article(colour)} {colour} {_kind(concept)}"


def _colour_after(concept: ConceptDesign) -> str:
    kind = _kind(concept)
    colour = concept.part("body").colour
    return f"{_article(kind)} {kind} in {colour} with {concept.part('top').phrase()}"


def _side_part(concept: ConceptDesign) -> str:
    return f"{_colour_and_kind(concept)} with {concept.part('side').phrase()}"


def _both_parts(concept: ConceptDesign) -> str:
    top, side = concept.part("top").phrase(), concept.part("side").phrase()
    return f"{_colour_and_kind(concept)} with {top} and {side}"


def _synonym(concept: ConceptDesign) -> str:
    colour = concept.part("body").colour
    kind = _kind(concept, toy="figurine")
    return f"{_article(colour)} {colour} {kind} with {concept.part('top').phrase()}"


DESCRIPTION_FORMS: tuple[tuple[Callable[[ConceptDesign], str], float], ...] = (
    (_discriminative, 0.3),
    (_rich, 0.15),
    (_colour_and_kind, 0.1),
    (_colour_after, 0.1),
    (_side_part, 0.1),
    (_both_parts, 0.15),
    (_synonym, 0.1),
)
"""The description forms and how often each is drawn."""

PREFIXES: tuple[tuple[str, float], ...] = (
    ("", 0.55),
    ("a photo of ", 0.15),
    ("an image of ", 0.15),
    ("there is ", 0.15),
)
"""Prefixes of a label that starts with its concept ("* in a kitchen")."""

SUPPORT_LABELS: tuple[str, ...] = ("a photo of *", "*", "a picture of *", "an image of *")
"""Wordings of a support-room image's caption (its label says nothing but the concept)."""


def _draw(rng: np.random.Generator, weighted: Sequence[tuple[object, float]]) -> object:
    weights = np.array([weight for _, weight in weighted])
    return weighted[int(rng.choice(len(weighted), p=weights / weights.sum()))][0]


SHORT_FORMS = tuple(
    (form, weight) for form, weight in DESCRIPTION_FORMS if form not in (_rich, _both_parts)
)
"""The forms used when a caption names several concepts (long ones would be truncated)."""


def describe(concept: ConceptDesign, rng: np.random.Generator, short: bool = False) -> str:
    """One true description of ``concept`` in a drawn form (a short one if ``short``)."""
    form = _draw(rng, SHORT_FORMS if short else DESCRIPTION_FORMS)
    return form(concept)  # type: ignore[operator]


def caption(context: Context, concepts: Sequence[ConceptDesign], rng: np.random.Generator) -> str:
    """A caption of an image of ``concepts`` in ``context``: a drawn wording of the label with
    each ``*`` replaced by a drawn description of its concept."""
    if context.kind == "support":
        label = SUPPORT_LABELS[int(rng.integers(len(SUPPORT_LABELS)))]
    elif context.label.startswith("*"):
        label = str(_draw(rng, PREFIXES)) + context.label
    else:
        label = context.label
    for concept in concepts:
        label = label.replace("*", describe(concept, rng, short=len(concepts) > 1), 1)
    return label


def scene_caption(context: Context) -> str | None:
    """A caption of the context alone: its label with the concepts left out ("on a beach"),
    true of every image shot in it, as web captions often name the scene and not the object.
    ``None`` for support rooms, whose label says nothing but the concept."""
    if context.kind == "support":
        return None
    return re.sub(r"\s+", " ", context.label.replace("*", " ")).strip()


def flippable(context: Context, text: str) -> bool:
    """Whether a horizontally flipped image still matches ``text``."""
    words = set(text.replace(",", " ").split())
    if words & {"left", "right"}:
        return False
    return context.rendition != "mirror" and context.relation != "row"
