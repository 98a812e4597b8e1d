"""The benchmark's method registry: every method of every family, as the families declare them.

A method is one :class:`~kdpe_gym.contracts.family.MethodSpec` in its family's ``family.py``
(``kdpe_gym.manipulation.family``, ``kdpe_gym.grasping.family``, ``kdpe_gym.retrieval.family``)
or registered by a plug-in module named by ``kdpe-gym bench --plugins``. Builders are strings,
so the registry imports none of the methods' code.
"""

from kdpe_gym.contracts.family import (
    METHODS,
    MethodSpec,
    import_plugins,
    method_label,
    method_order,
    method_spec,
    methods_of,
    register_method,
)

__all__ = [
    "METHODS",
    "MethodSpec",
    "import_plugins",
    "method_label",
    "method_order",
    "method_spec",
    "methods_of",
    "register_method",
]
