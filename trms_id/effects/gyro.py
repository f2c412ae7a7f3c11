"""MEMS rate-gyro candidate effects G1–G5 and a decoy (discovery.md §2, seed 002 eqs. 89–92)."""

from __future__ import annotations

from .base import Effect, EffectLibrary
from .generic import bias_force

_VARY_RATE = "a record with a changing (or sign-reversing) platform rate"
# A platform-rate offset and the damping coupling both add −c·θ̇_z to the sense equation, for any rate
# profile: no record of the same mounting separates them. Flipping the sensor on the rate table reverses
# the sensor's axis relative to the platform rate (and its offset) but not the sensor's own coupling.
_FLIP = ("a second record with the sensor mounted flipped on the rate table (sense axis reversed): a platform-"
         "rate offset changes sign relative to the sensor, a damping coupling does not; records of one mounting "
         "cannot separate them (both add −c·θ̇_z to the sense equation at every rate)")

_SENSE = ("velocity", "dtheta_x")  # every gyro effect enters the sense (x) acceleration equation

GYRO_EFFECTS = EffectLibrary((
    Effect("G1", "quadrature (stiffness coupling drive → sense)",
           "sense force ∝ drive displacement, 90° from Coriolis, independent of Ω",
           "θ̈_x += −ω_xn²·κ_xz·θ_z", "sense_x", {"kind": "gyro_coupling.stiffness_z"}, sign="any",
           partners={"G3": _VARY_RATE}, binds=_SENSE, key="gyro_quadrature"),
    Effect("G2", "zero-rate output (damping coupling drive → sense)",
           "in phase with Coriolis; structurally identical to a rate bias at constant Ω",
           "θ̈_x += −ν_xz·θ̇_z", "sense_x", {"kind": "gyro_coupling.damping_z"}, sign="any",
           partners={"RB": _FLIP}, binds=_SENSE, key="gyro_damping_coupling"),
    Effect("G3", "angular-acceleration (Euler) term",
           "only during rate changes; confusable with quadrature", "θ̈_x += γ·Ω̇_y·θ_z", "sense_x",
           {"kind": "gyro_extra.product", "factors": ("rate_dot_y", "theta_z"), "name": "gamma_euler",
            "unit": "1/s²·s", "scale": 1.0}, sign="any", partners={"G1": _VARY_RATE}, binds=_SENSE,
           key="gyro_euler"),
    Effect("G4", "centrifugal softening", "even in Ω: the sense stiffness drops as k − J·Ω²",
           "θ̈_x += γ·Ω_y²·θ_x", "sense_x",
           {"kind": "gyro_extra.product", "factors": ("rate_y", "rate_y", "theta_x"), "name": "gamma_centr",
            "unit": "-", "scale": 1.0}, sign="γ ≥ 0 expected (softening)", binds=_SENSE, key="gyro_centrifugal"),
    Effect("G5", "cross-axis sensitivity (misalignment)", "correlated with the orthogonal rate input",
           "θ̈_x += γ·Ω_x·θ̇_z", "sense_x",
           {"kind": "gyro_extra.product", "factors": ("rate_x", "dtheta_z"), "name": "gamma_cross",
            "unit": "-", "scale": 1e-2}, sign="any", binds=_SENSE, key="gyro_cross_axis"),
    Effect("RB", "platform-rate offset (rate bias) in the Coriolis term",
           "Ω_y → Ω_y + b in the sense Coriolis term: identical in form to the zero-rate output G2",
           "θ̈_x += γ·θ̇_z, γ = −(J_zz/J_xx)·b", "sense_x",
           {"kind": "gyro_extra.product", "factors": ("dtheta_z",), "name": "gamma_rate_bias", "unit": "1/s",
            "scale": 1.0}, sign="any", partners={"G2": _FLIP}, binds=_SENSE, key="gyro_rate_bias"),
    bias_force("dtheta_x", site="sense_x", name="DG1", title="decoy: sense bias acceleration",
               description="constant sense forcing", equation="θ̈_x += a₀",
               term={"kind": "decoy.bias", "scale": 1.0, "bound": 1e12}),
))
