"""The retrieval family declared to the benchmark: text, image, image-text, the thesis' token
methods (PALAVRA, Pic2Word, SEARLE) and the package's own learned token on a ConCon-Chi-layout
dataset, reported as Tables 7.2 / 7.3 / 7.7."""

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
            description="a pseudo-token per concept learned from its support images, the "
            "episode's other concepts as negatives (the package's own variant)",
        ),
        MethodSpec(
            "palavra",
            "PALAVRA",
            RETRIEVAL,
            f"{_METHODS}:build_palavra",
            description="a set network's token from the k images, refined on them against the "
            "coarse class (needs `kdpe-gym train-mapping --style palavra`)",
        ),
        MethodSpec(
            "pic2word",
            "Pic2Word",
            RETRIEVAL,
            f"{_METHODS}:build_pic2word",
            description="the mean over the k images of a trained image-to-token map (needs "
            "`kdpe-gym train-mapping --style pic2word`)",
        ),
        MethodSpec(
            "searle",
            "SEARLE",
            RETRIEVAL,
            f"{_METHODS}:build_searle",
            description="Pic2Word's map trained with a word-likeness regulariser (needs "
            "`kdpe-gym train-mapping --style searle`)",
        ),
    ),
)
"""The family's declaration (found through ``registry.FAMILY_DECLARATIONS``)."""
