"""The maker's published mass properties (docs/robot-facts.md), typed
here as the tests' independent oracle: the model file must agree with them."""

import dataclasses as dc


@dc.dataclass
class Inertial:
    """Mass properties of one link: mass (kg), CoM (m) and inertia about the CoM (kg m^2),
    both in the link frame; inertia as [ixx, iyy, izz, ixy, ixz, iyz]."""

    mass: float = 0.0
    com: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    inertia: list[float] = dc.field(default_factory=lambda: [0.0] * 6)


@dc.dataclass
class MassProperties:
    """Link mass properties [maker], per side where the link is sided.

    The maker's links add up to 21.283 kg, the paper says 22.90 kg. We put the missing
    1.617 kg in the head as the battery and electronics (the paper: "the head houses the
    battery, main control board, IMU"), centred on the head's own CoM so the maker's head
    CoM is kept; its inertia is that of a uniform 0.20 x 0.12 x 0.06 m box [est].
    """

    head: Inertial = dc.field(
        default_factory=lambda: Inertial(
            11.639,
            [0.020214, 0.0, 0.0092665],
            [0.071628, 0.16274, 0.14673, 0.0, -0.00097471, 0.0],
        )
    )
    battery: Inertial = dc.field(
        default_factory=lambda: Inertial(
            1.617,
            [0.020214, 0.0, 0.0092665],
            [
                1.617 / 12 * (0.12**2 + 0.06**2),
                1.617 / 12 * (0.20**2 + 0.06**2),
                1.617 / 12 * (0.20**2 + 0.12**2),
                0.0,
                0.0,
                0.0,
            ],
        )
    )
    # Hip-motor output link: carries the knee motor; its CoM sits on the hip axis, 6.7 cm
    # inboard (link z is the joint axis).
    hip_motor_link: Inertial = dc.field(
        default_factory=lambda: Inertial(
            1.3837,
            [0.0012043, 0.0, -0.066749],
            [0.003352, 0.0034908, 0.0034856, 0.0, -6.5913e-05, 0.0],
        )
    )
    thigh: Inertial = dc.field(
        default_factory=lambda: Inertial(
            0.10382,
            [0.056675, -0.014633, -0.0079998],
            [3.6972e-05, 0.00029278, 0.00032532, 2.4106e-05, 0.0, 0.0],
        )
    )
    shin: Inertial = dc.field(
        default_factory=lambda: Inertial(
            0.18218,
            [0.092381, 0.0, 0.012349],
            [4.1372e-05, 0.00048219, 0.00050441, 0.0, -7.3659e-06, 0.0],
        )
    )
    coupler: Inertial = dc.field(
        default_factory=lambda: Inertial(
            0.071103,
            [0.072113, 0.016825, -0.008],
            [1.6657e-05, 0.00017966, 0.00019328, -5.5246e-06, 0.0, 0.0],
        )
    )
    # The whole wheel motor turns with the wheel in the maker's model; so here. Link z is
    # the spin axis.
    wheel: Inertial = dc.field(
        default_factory=lambda: Inertial(
            2.9494,
            [0.0, 0.0, 0.0],
            [0.0069338, 0.006934, 0.012567, 0.0, 0.0, 0.0],
        )
    )
    roller: Inertial = dc.field(
        default_factory=lambda: Inertial(
            0.065911,
            [0.0, 0.0, 0.0],
            [1.7479e-05, 2.8907e-05, 1.7479e-05, 0.0, 0.0, 0.0],
        )
    )

    def total_mass(self) -> float:
        per_side = (
            self.hip_motor_link.mass + self.thigh.mass + self.shin.mass + self.coupler.mass
            + self.wheel.mass
        )
        return self.head.mass + self.battery.mass + 2 * per_side + 4 * self.roller.mass


