"""User model for the generic-effect suite: a sled on a spring, driven through a voltage-controlled force.

    dpos/dt = spd,   mass·dspd/dt = gain·cmd − damp·spd − stiff·pos

Written as a user would, with names unlike the built-in models (no sites, no slots): the discovery library must
find its velocity, position, input and output from the equations alone (roles, discovery.md §5). The start
values are a user's round guesses, not the truth of any benchmark case.
"""

from trms_id.models.base import ModelBuilder, System


class Sled(System):
    name = "user.sled"
    description = "sled on a spring with viscous damping, force proportional to the command voltage"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        pos = b.state("pos", "m", "sled position", initial=0.0)
        spd = b.state("spd", "m/s", "sled speed", initial=0.0)
        cmd = b.input("cmd", "V", "drive command")
        mass = b.parameter("mass", 1.5, 0.01, 100.0, unit="kg", description="moving mass", scale=1.0)
        gain = b.parameter("gain", 1.5, 0.0, 100.0, unit="N/V", description="force per volt", scale=1.0)
        damp = b.parameter("damp", 3.0, 0.0, 1000.0, unit="N·s/m", description="viscous damping", scale=1.0)
        stiff = b.parameter("stiff", 30.0, 0.0, 1e4, unit="N/m", description="spring stiffness", scale=10.0)
        b.derivative("pos", spd)
        b.derivative("spd", (gain * cmd - damp * spd - stiff * pos) / mass)
        b.output("pos_m", pos, "m", "measured sled position")


SYSTEM = Sled()
