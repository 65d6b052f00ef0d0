"""
The stress of station rows that nobody takes is evaluated later, in batches, to the same bits.

``StructuralTopics.encode_one`` keeps the station rows of a step whose ``loads/…`` and
``sensor/…`` topics have no subscriber, and evaluates them ``STRESS_BATCH`` at a time (or when
the stress is read): the last and the peak stress of /diagnostics must be those of an
evaluation on every station step.
"""
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.exit.exit_stepper import make_runner
from hydroelastic_ros.io.encoding.exit_topics import load_model
from hydroelastic_ros.io.encoding.structural_topics import STRESS_BATCH, StructuralTopics
from hydroelastic_ros.io.files.params import load_params
from hydroelastic_ros.io.files.paths import default_basis_path
import numpy as np


def test_deferred_stress_equals_the_stress_of_every_station_step():
    stepper = Stepper(load_model(str(default_basis_path())), load_params(None))
    cfg = stepper.config
    now = StructuralTopics(stepper, world=cfg.world_frame, body=cfg.body_frame)
    later = StructuralTopics(stepper, world=cfg.world_frame, body=cfg.body_frame)
    assert now.has_stress and now.load_names
    r = make_runner(stepper, t0_ns=0)
    rng = np.random.default_rng(3)
    kept, seen = [], []

    def emit(k, t_ns, out):
        w = r.current_wrench()
        args = (k, t_ns, out.p, out.q, out.nu, out.eta, out.eta_dot, w)
        topics = dict(now.encode_one(*args))            # every topic: evaluated at once
        assert not now._stress_rows
        assert dict(later.encode_one(*args, want={})) == {}   # nothing taken: kept
        kept.append(len(later._stress_rows))
        if any(t.startswith('loads/') for t in topics):
            seen.append(dict(now.last_stress))

    for i in range(12):
        r.submit(cfg.body_frame, rng.normal(0.0, 400.0, 6), r.t_of(r.state.step + 37))
        r.advance_to(r.state.step + 250, emit)
    while kept[-1] < 3:                    # end with a part batch of a few rows kept
        r.advance_to(r.state.step + 1, emit)
    assert len(seen) > 2 * STRESS_BATCH
    assert max(kept) == STRESS_BATCH - 1 and 0 < kept[-1] < STRESS_BATCH   # batches, a rest
    assert max(now.peak_stress.values()) > 0.0
    # reading the stress evaluates the rest: the same bits as one row at a time
    assert later.last_stress == now.last_stress == seen[-1]
    assert later.peak_stress == now.peak_stress
    assert not later._stress_rows
