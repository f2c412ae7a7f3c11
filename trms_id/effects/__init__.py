"""The candidate-effect library of the discovery loop (discovery.md §2, §5): effects that know where they enter a model.

``library_for(model)`` gives the effects applicable to any model: the TRMS/gyro effects where the model
declares their sites, the generic role-based effects (:mod:`.generic`) on its velocities, positions,
storages, inputs and outputs, and the user's candidates.
"""

from .base import ACTS_ON, Effect, EffectLibrary
from .generic import (bias_force, coulomb_friction, cubic_stiffness, input_coupling, input_deadzone, input_delay,
                      input_lag, input_saturation, output_drift, output_offset, output_scale, overflow, quadratic_drag,
                      stribeck_friction)
from .gyro import GYRO_EFFECTS
from .library import GENERIC_KINDS, builtin_effects, effect_from_entry, library_for, role_effects
from .scales import SignalScales, merge_scales, signal_scales
from .trms import TRMS_EFFECTS

LIBRARY = TRMS_EFFECTS + GYRO_EFFECTS


def default_library() -> EffectLibrary:
    """Every site-bound effect of the project (TRMS and gyro); see :func:`library_for` for any model."""
    return LIBRARY


__all__ = ["ACTS_ON", "Effect", "EffectLibrary", "GENERIC_KINDS", "GYRO_EFFECTS", "LIBRARY", "SignalScales",
           "TRMS_EFFECTS", "bias_force", "builtin_effects", "coulomb_friction", "cubic_stiffness", "default_library",
           "effect_from_entry", "input_coupling", "input_deadzone", "input_delay", "input_lag", "input_saturation",
           "library_for", "merge_scales", "output_drift", "output_offset", "output_scale", "overflow",
           "quadratic_drag", "role_effects", "signal_scales", "stribeck_friction"]
