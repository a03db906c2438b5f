"""Registers the workbench's tasks with Gymnasium: import this module, then ``make`` them.

>>> import gymnasium, pvp.envs
>>> env = gymnasium.make("pvp/PlaceDish-v0")

``pvp/PlaceDish-v0`` places a plate in the dish rack; ``pvp/SetTable-v0`` sets the table (the
bowl on the dinner plate, the cup on the coaster). Both are
:class:`pvp.evaluation.env.PlaceEnv`; keyword arguments of ``make`` go to it (``kind``,
``query``, ``rollout``, ``frames``, ``render_mode``). The environment ends its own episodes
at the rollout horizon, so no time limit is wrapped around it.
"""

from __future__ import annotations

import gymnasium as gym

from pvp.tasks import TASK_TABLE

ENV_IDS = {task.env_id: task.name for task in TASK_TABLE.values()}

for _id, _task in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(
            _id,
            entry_point="pvp.evaluation.env:PlaceEnv",
            kwargs={"task": _task},
            max_episode_steps=None,
            disable_env_checker=False,
        )
