"""Datasets in other tools' formats: LeRobotDataset v3.0 (:mod:`pvp.export.lerobot`)."""
