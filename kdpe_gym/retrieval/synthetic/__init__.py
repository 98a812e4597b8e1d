"""A synthetic concept–context dataset in ConCon-Chi's layout, rendered with MuJoCo.

``generate_dataset(out, SyntheticConfig(...))`` (CLI: ``kdpe-gym retrieval-data``) writes the
test dataset (``out/data``) and a pre-training set of image–caption pairs
(``out/training_pairs``, read with :func:`load_training_pairs`). Modules: ``shapes`` (geoms,
meshes, part recipes), ``concepts`` (categories, chimeras, descriptions), ``contexts`` (the
62 test and the training contexts), ``scene`` (placement, MJCF, cameras), ``renderer``
(offscreen EGL), ``rendition`` (image filters), ``generator`` (plan, render, write),
``training_pairs`` and ``cache`` (the default dataset's folder).
"""

from kdpe_gym.retrieval.synthetic.cache import (
    ROOT_ENV_VAR,
    default_dataset_root,
    ensure_default_dataset,
)
from kdpe_gym.retrieval.synthetic.generator import (
    DatasetPlan,
    SyntheticConfig,
    generate_dataset,
    is_complete,
    plan_dataset,
)
from kdpe_gym.retrieval.synthetic.training_pairs import ImageCaptionPair, load_training_pairs

__all__ = [
    "ROOT_ENV_VAR",
    "DatasetPlan",
    "ImageCaptionPair",
    "SyntheticConfig",
    "default_dataset_root",
    "ensure_default_dataset",
    "generate_dataset",
    "is_complete",
    "load_training_pairs",
    "plan_dataset",
]
