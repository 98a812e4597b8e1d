"""The viz tests reuse the tiny diffusion checkpoint of the wrapper tests and the tiny
completion dataset of the completion tests."""

from tests.grasping.completion.conftest import tiny_dataset  # noqa: F401
from tests.manipulation.wrappers.conftest import tiny_checkpoint  # noqa: F401
