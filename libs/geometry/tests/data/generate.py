# Writes calib.npy, the valid file the .npy reader's fuzz tests mutate (src/npy.rs):
#   .venv/bin/python libs/geometry/tests/data/generate.py
import pathlib

import numpy as np

ext = np.array([[0., 0., -1., 1.2], [1., 0., 0., 0.], [0., -1., 0., 0.2], [0., 0., 0., 1.]])
np.save(
    pathlib.Path(__file__).with_name("calib.npy"),
    {1: {"int": np.array([[615.5, 0., 321.25], [0., 612.75, 239.5], [0., 0., 1.]]),
         "dist_coeff": np.array([0.11, -0.25, 0.001, -0.002, 0.07]),
         "ext": ext}},
    allow_pickle=True,
)
