"""Models of DIABLO's hardware: the M1502D motors and the sensors."""
