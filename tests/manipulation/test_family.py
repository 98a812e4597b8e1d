"""The manipulation family's declaration: its methods, its typed run options and its hooks."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from kdpe_gym.contracts.family import FAMILY_SPECS, METHODS, family_spec
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.family import FAMILY, ManipulationHooks, ManipulationOptions


def _settings(**overrides) -> SimpleNamespace:
    values = dict(
        population=16, sampler="ddim:10", obs_mode="low_dim", perturbed=False,
        mh_horizon=True, max_steps=None,
    )  # fmt: skip
    return SimpleNamespace(**{**values, **overrides})


def test_the_declaration_is_the_registered_family_with_its_methods() -> None:
    assert FAMILY_SPECS["manipulation"] is FAMILY and family_spec("manipulation") is FAMILY
    assert [m.name for m in FAMILY.methods] == ["dp", "kdpe", "tr-kdpe", "kdpe-ood", "kdpe-dir"]
    assert all(METHODS[m.name] is m for m in FAMILY.methods)
    assert isinstance(FAMILY.behaviour(), ManipulationHooks)


def test_options_are_typed_and_validated_one_line_per_bad_setting() -> None:
    options = ManipulationHooks().options(_settings())
    assert options == ManipulationOptions(16, "ddim:10", "low_dim", False, True, None)
    for bad, message in (
        ({"obs_mode": "rgb"}, "--obs-mode must be one of low_dim, image, both, got 'rgb'"),
        ({"population": 0}, "--population must be at least 1, got 0"),
        ({"max_steps": 0}, "--max-steps must be at least 1, got 0"),
    ):
        with pytest.raises(InputError) as err:
            ManipulationHooks().options(_settings(**bad))
        assert str(err.value) == message and "\n" not in str(err.value)


def test_hooks_name_the_twin_ids_the_observation_mode_and_the_mh_horizon() -> None:
    hooks = ManipulationHooks()
    assert hooks.env_id("Lift", _settings()) == "kdpe_gym/Lift-v0"
    assert hooks.env_id("Lift", _settings(perturbed=True)) == "kdpe_gym/Lift-ColorShift-v0"
    assert hooks.env_kwargs(["kdpe_gym/Lift-v0"], _settings(obs_mode="image")) == {
        "obs_mode": "image"
    }
    assert hooks.env_kwargs(["my_pkg:Task-v0"], _settings()) == {"action_mode": None}
    assert hooks.max_steps("mh", "kdpe_gym/Lift-v0", _settings()) == 500
    assert hooks.max_steps("mh", "kdpe_gym/Lift-v0", _settings(mh_horizon=False)) is None
    assert hooks.max_steps("ph", "kdpe_gym/Lift-v0", _settings(max_steps=40)) == 40
    assert "population N: 16; sampler: ddim:10" in hooks.settings_lines(_settings())[0]


@pytest.mark.parametrize(
    "first",
    [
        "kdpe_gym.manipulation.family",
        "kdpe_gym.grasping.family",
        "kdpe_gym.retrieval.family",
        "kdpe_gym.contracts.family",
    ],
)
def test_any_declaration_can_be_imported_first(first: str) -> None:
    """A family's declaration imports the registry module, which finds every declaration on
    first use: importing one of them first must not run into itself."""
    import subprocess
    import sys

    code = (
        f"import {first}\n"
        "from kdpe_gym.contracts.family import FAMILY_SPECS, METHODS\n"
        "print(sorted(FAMILY_SPECS), len(METHODS))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "['grasping', 'manipulation', 'retrieval'] 20"
