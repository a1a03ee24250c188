"""Controller design (design.py) and the controller LeafSystems; the control-law protocol
(:mod:`diablo_drake.control.law`: :class:`ControlLaw`, the layouts a law reads and the design
helpers it needs), re-exported here."""

from diablo_drake.control.law import (
    ACTUATORS,
    BALANCE_STATE,
    COMMAND,
    EFFORTS,
    ESTIMATE,
    BalanceGains,
    ControlLaw,
    Coordinate,
    SidePair,
    as_array,
    balance_design,
    balance_gains,
    balance_trim,
    clamp,
    robot_geometry,
    value_of,
)

__all__ = ["ACTUATORS", "BALANCE_STATE", "COMMAND", "EFFORTS", "ESTIMATE", "BalanceGains",
           "ControlLaw", "Coordinate", "SidePair", "as_array", "balance_design",
           "balance_gains", "balance_trim", "clamp", "robot_geometry", "value_of"]
