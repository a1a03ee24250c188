"""The head variation's one conversion (robot.head_options, robot.varied_model_text): the
station's plant, the MuJoCo mirror's plant and the MJCF's model text all get the same head,
checked against the nominal model file read straight from models/."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")  # diablo_drake.mujoco imports it

from diablo_drake.config import load_config  # noqa: E402
from diablo_drake.model import robot  # noqa: E402
from diablo_drake.mujoco.model import drake_plant, urdf_text  # noqa: E402
from diablo_drake.station import build_station  # noqa: E402

NOMINAL_URDF = Path(__file__).resolve().parents[1] / "models" / "diablo.urdf"
SCALE, OFFSET = 1.2, (0.01, 0.0, 0.02)


def _varied():
    return load_config("balance", {"robot": {"head_mass_scale": SCALE,
                                             "head_com_offset_m": list(OFFSET)}}, warn=False)


def _head_inertial(text):
    """(mass, CoM in the head frame) of the URDF text's head link."""
    (head,) = [link for link in ET.fromstring(text).findall("link")
               if link.get("name") == "head"]
    inertial = head.find("inertial")
    com = [float(v) for v in inertial.find("origin").get("xyz").split()]
    return float(inertial.find("mass").get("value")), np.array(com)


def _plant_head(plant, handles):
    inertia = handles.head.default_spatial_inertia()
    return inertia.get_mass(), inertia.get_com()


def test_nominal_config_gives_the_nominal_model_file():
    config = load_config("balance", warn=False)
    options = robot.head_options(config.robot)
    assert options == {"head_mass_scale": 1.0, "head_com_offset_m": (0.0, 0.0, 0.0),
                       "spinning_mass_fraction": 1.0}
    assert robot.varied_model_text(**options) is None  # add_diablo loads MODEL_URL
    assert urdf_text(config) == NOMINAL_URDF.read_text()


def test_varied_head_is_the_same_in_urdf_text_station_and_drake_plant():
    config = _varied()
    options = robot.head_options(config.robot)
    assert options == {"head_mass_scale": SCALE, "head_com_offset_m": OFFSET,
                       "spinning_mass_fraction": 1.0}
    assert all(type(v) is float for v in options["head_com_offset_m"])

    text = urdf_text(config)
    assert text == robot.varied_model_text(**options)
    assert text != NOMINAL_URDF.read_text()
    mass0, com0 = _head_inertial(NOMINAL_URDF.read_text())
    mass, com = _head_inertial(text)
    expected_com = com0 + np.array(OFFSET)
    assert mass == pytest.approx(SCALE * mass0, rel=1e-12)
    np.testing.assert_allclose(com, expected_com, atol=1e-12)

    station = build_station(config)
    plant, _, handles = drake_plant(config)
    for built in ((station.plant, station.robot), (plant, handles)):
        m, c = _plant_head(*built)
        assert m == pytest.approx(SCALE * mass0, rel=1e-12)
        np.testing.assert_allclose(c, expected_com, atol=1e-12)
