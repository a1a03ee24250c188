"""The DIABLO's model files (``diablo.urdf``, ``package.xml`` of the Drake package
``diablo_drake_models``), installed as the package ``diablo_drake.models`` (see setup.py)."""
