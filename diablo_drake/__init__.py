"""diablo-drake: the DIABLO wheeled bipedal robot and its control stack as Drake diagrams."""

__version__ = "0.1.0"
