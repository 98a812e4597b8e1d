"""Personalization methods for ``kdpe_gym/PersonalizedRetrieval-v0``: the thesis' baselines
(text descriptions, mean image embedding, image-text mix and its α sweep), the thesis' token
methods (PALAVRA, Pic2Word and SEARLE, over mapping networks trained once on the pre-training
images) and the package's own episode-contrastive token, each an agent (``reset(seed, info)`` /
``act(obs) -> scores``).

The benchmark's method registry names the builders here (``kdpe_gym.retrieval.methods:build_*``);
:mod:`.agents` defines the methods, :mod:`.concept_tokens` the token learning, :mod:`.mapping`
the mapping networks, :mod:`.alpha_sweep` the bias probe.
"""

from kdpe_gym.retrieval.methods.builders import (
    build_image,
    build_image_text,
    build_palavra,
    build_pic2word,
    build_searle,
    build_text_coarse,
    build_text_discriminative,
    build_text_rich,
    build_token,
)

__all__ = [
    "build_image",
    "build_image_text",
    "build_palavra",
    "build_pic2word",
    "build_searle",
    "build_text_coarse",
    "build_text_discriminative",
    "build_text_rich",
    "build_token",
]
