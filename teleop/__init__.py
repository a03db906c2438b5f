"""Kinesthetic teaching: a person (or a simulated one) guides the arm through mink IK and
the impedance controller, and the demonstrations are recorded as PvP's are."""
