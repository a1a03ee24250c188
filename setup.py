"""What pyproject.toml cannot say: the packages, with the robot model folder ``models/`` (at
the repository root) shipped as the package ``diablo_drake.models``, so that the model loads
from a wheel as from an editable install (``diablo_drake.model.robot.MODELS_DIR``)."""

from setuptools import find_namespace_packages, setup

setup(
    packages=[*find_namespace_packages(include=["diablo_drake", "diablo_drake.*"]),
              "diablo_drake.models"],
    package_dir={"diablo_drake.models": "models"},
)
