"""The benchmark tests use the tiny diffusion checkpoint of the wrapper tests."""

from tests.manipulation.wrappers.conftest import tiny_checkpoint  # noqa: F401
