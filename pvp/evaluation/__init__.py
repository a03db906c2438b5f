"""Evaluating placing policies by rollouts in the simulation, judged by the placement test."""
