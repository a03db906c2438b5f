"""The study's teacher call makes the demos ``teach --simulated`` makes, and extends them."""

from __future__ import annotations

import numpy as np

from analysis.teacher import teach_simulated
from pvp.dataset import open_dataset
from workbench.cli import main


def test_study_teacher_matches_the_teach_command_and_keeps_the_first_demos(tmp_path):
    by_command = tmp_path / "teach.hdf5"
    argv = ["teach", "--simulated", "--episodes", "1", "--seed", "3", "--out", str(by_command)]
    assert main(argv) == 0
    ours = tmp_path / "study.hdf5"
    assert teach_simulated(ours, 1, 3) == 1
    a, b = open_dataset(by_command), open_dataset(ours)
    assert a.meta == b.meta
    assert np.array_equal(a.episode(0).actions, b.episode(0).actions)
    first = b.episode(0).actions.copy()
    assert teach_simulated(ours, 2, 3) == 2  # extended, not rewritten
    assert np.array_equal(open_dataset(ours).episode(0).actions, first)
