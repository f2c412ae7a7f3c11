"""User model for the discovery tests: a heated block, temperature measured (°C),

    dT/dt = a·duty − (T − T_amb)/τ

(a heating rate per unit duty, τ the cooling time constant).
"""

from trms_id.models.base import ModelBuilder, System


class HeatedBlock(System):
    name = "user.heated_block"
    description = "heated block, first-order thermal model"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        T = b.state("T", "degC", "block temperature", initial=20.0)
        duty = b.input("duty", "-", "heater duty, 0…1")
        a = b.parameter("a", 0.1, 0.0, 100.0, unit="K/s", description="heating rate at full duty")
        tau = b.parameter("tau", 200.0, 1.0, 1e5, unit="s", description="cooling time constant")
        Ta = b.parameter("T_amb", 20.0, -20.0, 50.0, unit="degC", description="ambient temperature")
        b.derivative("T", a * duty - (T - Ta) / tau)
        b.output("temp", T, "degC", "thermocouple")


SYSTEM = HeatedBlock()
