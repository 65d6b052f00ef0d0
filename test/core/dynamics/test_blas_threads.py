"""The model's matrices do not depend on the BLAS thread count (core/dynamics/blas.py)."""
from __future__ import annotations

import os
import subprocess
import sys

CODE = r"""
import hashlib
import numpy as np
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.loads.structural import StructuralOutputs
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import default_basis_path
from hydroelastic_ros.io.files.params import load_params
import dataclasses
cfg = dataclasses.replace(load_params(None), sensor_station_names=('imu',),
                          sensor_station_x=(0.5,))
st = Stepper(load_basis(str(default_basis_path())), cfg)
o = StructuralOutputs(st)
h = hashlib.sha256()
for a in (st._resid, st.psi, st.tip_rows, st.tip_resid_thrust, o.model.sensor_matrix,
          o.model.load_matrix, o.markers.load_matrix, o.markers.sensor_matrix):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def _digest(threads: int) -> str:
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads))
    r = subprocess.run([sys.executable, '-c', CODE], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_stepper_and_structural_matrices_are_the_same_bits_for_any_thread_count():
    # a threaded OpenBLAS sums the large products of the set-up in another order: without
    # one_blas_thread the residual flexibility differs in its last bits between 1 and 2
    # threads, and a replay no longer equals the live node run with another thread count
    assert _digest(1) == _digest(2) == _digest(4)
