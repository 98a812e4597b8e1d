"""Query texts rewritten for the text baselines and the context-only probe.

A query marks its concepts with ``*`` in the order of its concept ids ("``*`` in front of
``*``"). The text baselines put a description in each ``*``; the α probe embeds the query's
context alone, the text with the ``*``s removed (thesis Fig. 7.5).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.tokenizer import PLACEHOLDER


def check_placeholders(text: str, concept_ids: Sequence[int]) -> None:
    """Raise :class:`InputError` unless ``text`` has one ``*`` per concept id."""
    count = text.count(PLACEHOLDER)
    if count != len(concept_ids):
        raise InputError(
            f"query {text!r} has {count} '*' but {len(concept_ids)} concept ids {list(concept_ids)}"
        )


def substitute(text: str, replacements: Sequence[str]) -> str:
    """``text`` with its i-th ``*`` replaced by ``replacements[i]``."""
    parts = text.split(PLACEHOLDER)
    if len(parts) - 1 != len(replacements):
        raise InputError(f"query {text!r} has {len(parts) - 1} '*' for {len(replacements)} texts")
    pieces = [parts[0]]
    for replacement, rest in zip(replacements, parts[1:], strict=True):
        pieces += [replacement, rest]
    return re.sub(r"\s+", " ", "".join(pieces)).strip()


def context_only(text: str) -> str:
    """The query without its ``*``s: the context the α probe embeds."""
    return re.sub(r"\s+", " ", text.replace(PLACEHOLDER, " ")).strip()
