"""Manipulation: RoboMimic and MimicGen tasks on robosuite/MuJoCo with colour-shifted twins,
scripted ph/mh demonstrations in LeRobot datasets, Diffusion Policy training, the DP / KDPE /
Tr-KDPE / KDPE-OOD policy wrappers, the LeRobot plug-in and the family's benchmark report
(Table 8.1).

Sub-packages: :mod:`~kdpe_gym.manipulation.envs` (``RobosuiteTaskEnv``, the rebuilt MimicGen
tasks, colour shift), :mod:`~kdpe_gym.manipulation.datasets` (experts, collection, LeRobot and
robomimic files), :mod:`~kdpe_gym.manipulation.policies` (LeRobot policy types),
:mod:`~kdpe_gym.manipulation.training`, :mod:`~kdpe_gym.manipulation.wrappers` (population
sampler, selection policies, ``lerobot_plugin``); :mod:`~kdpe_gym.manipulation.report` and
:mod:`~kdpe_gym.manipulation.family` declare the family to the benchmark. KDPE's selection core
(:mod:`kdpe_gym.selection`) sits below every family.

Names are imported on first use, so ``import kdpe_gym.manipulation`` is cheap.
"""

from __future__ import annotations

from kdpe_gym.lazy_exports import lazy_exports

_M = "kdpe_gym.manipulation."
_EXPORTS: dict[str, str] = {
    "RobosuiteTaskEnv": _M + "envs.robosuite_env",
    "ColorShift": _M + "envs.perturbation",
    **dict.fromkeys(("CollectionConfig", "collect"), _M + "datasets.collect"),
    **dict.fromkeys(
        (
            "DPPolicy",
            "DiffusionPopulationSampler",
            "KDPEOODPolicy",
            "KDPEPolicy",
            "SelectionPolicy",
            "TrKDPEPolicy",
        ),
        _M + "wrappers",
    ),
    **dict.fromkeys(("RECORD_INFO_KEYS", "report_markdown", "report_plots"), _M + "report"),
}
"""Public name -> the module defining it."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
