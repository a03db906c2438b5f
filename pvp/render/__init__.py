"""Pictures of the simulated world for people: sensor readings made visible, the overview."""
