"""The retrieval family declared to the benchmark: text, image, image-text and learned-token
personalization methods on a ConCon-Chi-layout dataset, reported as Tables 7.2 / 7.3 / 7.7."""

from __future__ import annotations

from kdpe_gym.contracts.family import FamilySpec, MethodSpec
from kdpe_gym.registry import RETRIEVAL

_METHODS = "kdpe_gym.retrieval.methods"

FAMILY = FamilySpec(
    RETRIEVAL,
    "kdpe_gym.retrieval.report",
    ("text-coarse", "text-discriminative", "text-rich", "image", "image-text", "token"),
    videos=False,
    methods=(
        MethodSpec(
            "text-coarse",
            "Coarse",
            RETRIEVAL,
            f"{_METHODS}:build_text_coarse",
            description="the concept replaced by its coarse description (k = 0)",
        ),
        MethodSpec(
            "text-discriminative",
            "Discriminative",
            RETRIEVAL,
            f"{_METHODS}:build_text_discriminative",
            description="the concept replaced by its discriminative description",
        ),
        MethodSpec(
            "text-rich",
            "Rich",
            RETRIEVAL,
            f"{_METHODS}:build_text_rich",
            description="the concept replaced by its rich description",
        ),
        MethodSpec(
            "image",
            "Image",
            RETRIEVAL,
            f"{_METHODS}:build_image",
            description="mean support-image embedding of the query's concepts",
        ),
        MethodSpec(
            "image-text",
            "Image + text",
            RETRIEVAL,
            f"{_METHODS}:build_image_text",
            description="image and context-text embeddings mixed (alpha = 0.5)",
        ),
        MethodSpec(
            "token",
            "Learned token",
            RETRIEVAL,
            f"{_METHODS}:build_token",
            description="a pseudo-token per concept learned from its support images",
        ),
    ),
)
"""The family's declaration (found through ``registry.FAMILY_DECLARATIONS``)."""
