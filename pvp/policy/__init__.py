"""Placing policies learnt from demonstrations by behaviour cloning (wrist frames -> actions)."""
