"""Controller design (design.py) and the controller LeafSystems."""
