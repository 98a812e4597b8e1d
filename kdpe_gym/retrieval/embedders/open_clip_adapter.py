"""open_clip models with weights on disk (``open_clip:MODEL:/path/to/weights``) as embedders.

``MODEL`` is an open_clip architecture name (``ViT-L-14``, the thesis' model, ``ViT-B-32``, …)
and the weights a local checkpoint file that ``open_clip.create_model_and_transforms(MODEL,
pretrained=PATH)`` reads; the path must exist, so open_clip never falls back to a download. An
architecture open_clip does not ship can be used by putting its config as ``MODEL.json`` beside
the weights (open_clip's model-config format); it is registered with
``open_clip.add_model_config`` before the model is built.

Textual inversion needs the text tower's internals: it is supported for open_clip's ``CLIP``
class with the CLIP BPE tokenizer (every OpenAI/LAION ViT and ResNet CLIP), whose text
forward pass :meth:`OpenClipEmbedder.encode_token_embeddings` reproduces from token embeddings
(checked against ``model.encode_text`` in the tests). Other architectures (HF text towers,
SigLIP's tokenizer) still embed images and texts; the ``token`` method refuses them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.embedders.preprocessing import check_image
from kdpe_gym.retrieval.embedders.tokenizer import PromptTokenizer, spaced_placeholders

SPEC_PREFIX = "open_clip:"


def parse_open_clip_spec(spec: str) -> tuple[str, Path]:
    """``(model_name, weights_path)`` from ``open_clip:MODEL:PATH``."""
    if not spec.startswith(SPEC_PREFIX):
        raise InputError(f"{spec!r} is not an open_clip spec (open_clip:MODEL:PATH)")
    model_name, sep, path = spec[len(SPEC_PREFIX) :].partition(":")
    if not model_name or not sep or not path:
        raise InputError(
            f"bad embedder spec {spec!r}: expected open_clip:MODEL:PATH, e.g. "
            "open_clip:ViT-L-14:/models/vit_l_14.pt"
        )
    return model_name, Path(path)


class OpenClipEmbedder:
    """A frozen open_clip model behind the :class:`Embedder` interface.

    Args:
        model_name: open_clip architecture name.
        weights: local checkpoint file.
        device: where to run it.
        batch_size: images or texts per forward pass.
    """

    def __init__(
        self,
        model_name: str,
        weights: Path,
        device: str | torch.device = "cpu",
        batch_size: int = 32,
    ) -> None:
        import open_clip

        weights = Path(weights)
        if not weights.is_file():
            raise MissingInputError(
                f"open_clip weights {weights} do not exist (nothing is downloaded: pass a local "
                "checkpoint file)"
            )
        if model_name not in open_clip.list_models():
            config = weights.parent / f"{model_name}.json"
            if not config.is_file():
                raise InputError(
                    f"open_clip has no architecture {model_name!r} and there is no {config}; "
                    "use a name from open_clip.list_models() or put the config beside the weights"
                )
            open_clip.add_model_config(config)
        # Building the modules initialises them from torch's global stream before the weights
        # are loaded; the fork leaves the caller's stream as it was.
        with torch.random.fork_rng(devices=[]):
            model, _, preprocess = open_clip.create_model_and_transforms(
                model_name, pretrained=str(weights), device=device
            )
        self.device = torch.device(device)
        self.model = model.eval()
        for parameter in self.model.parameters():
            parameter.requires_grad_(False)
        self.preprocess = preprocess
        self.model_name = model_name
        self.batch_size = batch_size
        self._own_tokenizer = open_clip.get_tokenizer(model_name)
        self._supports_tokens = isinstance(model, open_clip.CLIP) and isinstance(
            self._own_tokenizer, open_clip.tokenizer.SimpleTokenizer
        )
        with torch.inference_mode():
            probe = self._own_tokenizer(["a"]).to(self.device)
            self.embed_dim = int(self.model.encode_text(probe).shape[-1])
        context_length = int(getattr(model, "context_length", 77))
        self.tokenizer = PromptTokenizer(context_length)
        table = getattr(model, "token_embedding", None)
        self.token_width = int(table.weight.shape[1]) if table is not None else 0

    def _require_tokens(self) -> None:
        if not self._supports_tokens:
            raise InputError(
                f"open_clip model {self.model_name!r} is not a CLIP text transformer with the "
                "CLIP BPE tokenizer; learned-token methods cannot edit its token embeddings"
            )

    def encode_images(self, images: Sequence[np.ndarray]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised embeddings, preprocessed by open_clip's transform."""
        from PIL import Image

        chunks = [torch.zeros((0, self.embed_dim))]
        with torch.inference_mode():
            for start in range(0, len(images), self.batch_size):
                batch = []
                for index, image in enumerate(images[start : start + self.batch_size]):
                    check_image(image, start + index)
                    batch.append(self.preprocess(Image.fromarray(image)))
                pixels = torch.stack(batch).to(self.device)
                chunks.append(self.model.encode_image(pixels, normalize=True).float().cpu())
        return torch.cat(chunks)

    def encode_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised embeddings with the model's own tokenizer."""
        chunks = [torch.zeros((0, self.embed_dim))]
        with torch.inference_mode():
            for start in range(0, len(texts), self.batch_size):
                batch = [spaced_placeholders(t) for t in texts[start : start + self.batch_size]]
                token_ids = self._own_tokenizer(batch).to(self.device)
                chunks.append(self.model.encode_text(token_ids, normalize=True).float().cpu())
        return torch.cat(chunks)

    def token_embedding_table(self) -> torch.Tensor:
        """The text tower's token-embedding weights."""
        self._require_tokens()
        return self.model.token_embedding.weight.detach()

    def vocabulary_ids(self) -> torch.Tensor:
        """Every token id (an open_clip model is trained on a web-scale corpus)."""
        self._require_tokens()
        return torch.arange(self.model.token_embedding.weight.shape[0])

    def encode_token_embeddings(
        self, token_ids: torch.Tensor, token_embeddings: torch.Tensor
    ) -> torch.Tensor:
        """open_clip ``CLIP._encode_text`` from token embeddings instead of ids."""
        from open_clip.transformer import text_global_pool

        self._require_tokens()
        model = self.model
        token_ids = token_ids.to(self.device)
        cast_dtype = model.transformer.get_cast_dtype()
        x = token_embeddings.to(self.device, cast_dtype) + model.positional_embedding.to(cast_dtype)
        x = model.transformer(x, attn_mask=model.attn_mask)
        x = model.ln_final(x)
        x = text_global_pool(
            x, token_ids, model.text_pool_type, eos_token_id=getattr(model, "text_eos_id", None)
        )
        if model.text_projection is not None:
            if isinstance(model.text_projection, torch.nn.Linear):
                x = model.text_projection(x)
            else:
                x = x @ model.text_projection
        return F.normalize(x.float(), dim=-1)
