"""The physics prior in the student's own units: the model acceleration as a map of the observation.

The model acceleration of REFERENCE §5 is linear in the tracking error before it is clipped to A
(``model_accel.py``). In the student's units (normalised observation ``o_n``, unit action ``u``)
it is therefore ``u_prior = clip(M o_n, -1, 1)`` with a fixed (6, 12) matrix ``M`` (zero on
``d_wp`` and ``psi_wp``). :class:`rtl_locomotion.student.agent.Agent` uses it for the
``prior_weight`` term of the actor loss, which keeps runtime learning near the physics model
unless the critic clearly prefers otherwise.
"""
from __future__ import annotations

import numpy as np

from rtl_locomotion.locomotion_config import LocomotionConfig, load_locomotion_config
from rtl_locomotion.model_accel import model_accel
from rtl_locomotion.student.normalization import E_SLICE, Normalization

PROBE = 1e-3   # a small unit step: well inside A, so the clip of model_accel is not active


def prior_matrix(norm: Normalization, loc: LocomotionConfig | None = None) -> np.ndarray:
    """``M`` (6, 12) with ``u_prior = clip(M o_n, -1, 1)`` inside the observation clip range."""
    loc = loc or load_locomotion_config()
    n_obs = len(norm.obs.scale)
    m = np.zeros((len(norm.action.scale), n_obs))
    for j in range(E_SLICE.start, E_SLICE.stop):
        o = np.zeros(n_obs)
        o[j] = PROBE * norm.obs.scale[j]
        a = model_accel(o[E_SLICE], loc.model_accel, loc.action_set)
        m[:, j] = norm.action.to_unit(a) / PROBE
    return m
