"""The wheel motor split into the stator, fixed to the shin, and the rotor with the tyre.

The maker's model file lumps the whole 2.6 kg hub motor into the wheel link (2.9494 kg, spin
inertia 0.012567 kg m^2, about 1/2 m R^2 with R = 0.0925 m: a uniform disc of the tyre's
size), although it draws the stator on the shin (``{side}_wheel_motor_stator``, a 0.045 m
radius disc). In an outer-rotor hub motor only the rotor (the magnets, their steel can, the
rim and the tyre) spins; the windings and the iron core are fixed to the axle.

``robot.wheel.spinning_mass_fraction`` f moves (1 - f) of the wheel link's mass onto a link
``{side}_wheel_stator`` welded to the shin at the wheel's axle:

* the stator is a uniform disc of the drawn stator's size (radius r_s = 0.045 m, width
  w = 0.02 m): spin inertia 1/2 m_s r_s^2, across the axle m_s (3 r_s^2 + w^2) / 12, with
  m_s = (1 - f) m;
* the rotor keeps the rest: mass f m and the link's inertia less the stator's (an annulus
  around it, so still a physically valid inertia: its two moments across the axle add up to
  more than its spin moment).

Both centres of mass sit on the axle, so the total mass, the centre of mass and the two
bodies' composite inertia are the maker's; only what spins changes. At f = 0.4 the spin
inertia is 0.0099 kg m^2 (79 % of the lumped figure): the stator is small, so most of the
spin inertia is the rotor's even when most of the mass is not. f = 1 (the default) is the
maker's file unchanged: the split rests on the motor's construction, not on a measured
rotor, so the maker's figure stays until one is measured.
"""

from __future__ import annotations

import re

#: The drawn stator's radius and width (models/diablo.urdf, ``left_wheel_motor_stator``), m.
STATOR_RADIUS_M = 0.045
STATOR_WIDTH_M = 0.02
SIDES = ("left", "right")


def _link_block(text: str, name: str) -> tuple[int, int]:
    start = text.index(f'<link name="{name}"')
    return start, text.index("</link>", start) + len("</link>")


def split_wheel_model(text: str, fraction: float) -> str:
    """The model file ``text`` with each wheel link split (module docstring); ``fraction``
    1 returns it unchanged."""
    if fraction == 1.0:
        return text
    for side in SIDES:
        start, end = _link_block(text, f"{side}_wheel")
        block = text[start:end]
        mass = float(re.search(r'<mass value="([^"]+)"', block).group(1))
        inertia = {k: float(v) for k, v in re.findall(r'(i[xyz]{2})="([^"]+)"', block)}
        m_s = (1.0 - fraction) * mass
        across = m_s * (3.0 * STATOR_RADIUS_M**2 + STATOR_WIDTH_M**2) / 12.0
        stator = {"ixx": across, "ixy": 0.0, "ixz": 0.0, "iyy": across, "iyz": 0.0,
                  "izz": 0.5 * m_s * STATOR_RADIUS_M**2}
        rotor = {k: inertia[k] - stator[k] for k in inertia}
        new = re.sub(r'<mass value="[^"]+"', f'<mass value="{fraction * mass!r}"', block, count=1)
        for k, v in rotor.items():
            new = re.sub(rf'{k}="[^"]+"', f'{k}="{v!r}"', new, count=1)
        text = text[:start] + new + text[end:]
        joint_start = text.index(f'<joint name="{side}_wheel_joint"')
        joint = text[joint_start:text.index("</joint>", joint_start)]
        origin = re.search(r'<origin [^>]*/>', joint).group(0)
        parent = re.search(r'<parent link="([^"]+)"', joint).group(1)
        values = " ".join(f'{k}="{v!r}"' for k, v in stator.items())
        link = (f'\n  <link name="{side}_wheel_stator">\n    <inertial>\n'
                f'      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                f'      <mass value="{(1.0 - fraction) * mass!r}"/>\n'
                f'      <inertia {values}/>\n    </inertial>\n  </link>\n'
                f'  <joint name="{side}_wheel_stator_joint" type="fixed">\n'
                f'    <parent link="{parent}"/>\n    <child link="{side}_wheel_stator"/>\n'
                f'    {origin}\n  </joint>')
        _, end = _link_block(text, f"{side}_wheel")
        text = text[:end] + link + text[end:]
    return text
