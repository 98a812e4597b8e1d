"""``from kdpe_gym.manipulation.wrappers import KDPEPolicy`` works, and lazily."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

import kdpe_gym.manipulation.wrappers as wrappers

POLICIES = ("SelectionPolicy", "DPPolicy", "KDPEPolicy", "TrKDPEPolicy", "KDPEOODPolicy")


def test_policy_classes_import_from_the_package() -> None:
    from kdpe_gym.manipulation.wrappers import (
        DPPolicy,
        KDPEOODPolicy,
        KDPEPolicy,
        SelectionPolicy,
        TrKDPEPolicy,
        policies,
    )

    assert KDPEPolicy is policies.KDPEPolicy
    assert DPPolicy is policies.DPPolicy
    assert TrKDPEPolicy is policies.TrKDPEPolicy
    assert KDPEOODPolicy is policies.KDPEOODPolicy
    assert SelectionPolicy is policies.SelectionPolicy
    for cls in (DPPolicy, KDPEPolicy, TrKDPEPolicy, KDPEOODPolicy):
        assert issubclass(cls, SelectionPolicy)


def test_every_exported_name_resolves_and_is_listed() -> None:
    for name in wrappers.__all__:
        value = getattr(wrappers, name)
        assert value.__name__ == name
    assert set(POLICIES) <= set(wrappers.__all__)
    assert set(wrappers.__all__) <= set(dir(wrappers))


def test_unknown_name_raises_attribute_error() -> None:
    with pytest.raises(AttributeError, match="has no attribute 'KDPEPolicyy'"):
        wrappers.KDPEPolicyy  # noqa: B018
    with pytest.raises(ImportError):
        from kdpe_gym.manipulation.wrappers import NoSuchPolicy  # noqa: F401


def test_importing_the_package_imports_no_policy_module() -> None:
    # A fresh interpreter: this test process has imported the policies already.
    script = textwrap.dedent(
        """
        import sys
        import kdpe_gym.manipulation.wrappers
        loaded = [m for m in ("kdpe_gym.manipulation.wrappers.policies",
        "kdpe_gym.manipulation.wrappers.sampler",
                              "kdpe_gym.manipulation.wrappers.observations", "lerobot") if m in
                              sys.modules]
        print(loaded)
        from kdpe_gym.manipulation.wrappers import KDPEPolicy
        print("kdpe_gym.manipulation.wrappers.policies" in sys.modules)
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.split("\n")[:2] == ["[]", "True"]


def test_all_lists_exactly_the_lazy_exports() -> None:
    assert sorted(wrappers.__all__) == sorted(wrappers._EXPORTS)
