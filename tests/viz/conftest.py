"""The viz tests reuse the tiny diffusion checkpoint of the wrapper tests."""

from tests.wrappers.conftest import tiny_checkpoint  # noqa: F401
