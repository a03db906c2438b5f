"""The clock every placing episode shares: the paper's policy rate, release and horizon."""

from __future__ import annotations

POLICY_DT = 0.2  # s: the paper's policy period (5 Hz), of demos, teaching and rollouts
POLICY_RATE_HZ = 1.0 / POLICY_DT
RELEASE_STEPS = 5  # the paper's N: open-gripper steps that end a demo, and a rollout
HORIZON = 100  # policy steps before a rollout is cut off: 20 s, twice the longest demo
