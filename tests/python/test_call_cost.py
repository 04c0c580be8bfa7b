"""The fixed cost of a call: what `simulate` returns is made when first used, and
behaves as if it had been made at once."""

from __future__ import annotations

import copy
import pickle

import numpy as np

import thermodem as td
from thermodem._run import ARRAYS


def short_run() -> td.Run:
    return td.simulate(td.Scene.paper(), t_end=1e-8, dt=1e-9)


def test_arrays_are_made_when_first_used() -> None:
    run = short_run()
    assert "_frames" in run.__dict__ and "position" not in run.__dict__
    assert run.position.shape == (2, 2, 3)
    assert "_frames" not in run.__dict__
    assert run.time[-1] == 1e-8 and list(run.step) == [0, 10]
    assert run.wall_force.shape == (2, 0, 3) and run.angular_velocity.shape == (2, 2, 3)
    assert run.image.shape == (2, 2, 3)


def test_summary_is_made_when_first_asked_for_and_is_a_new_dict_each_time() -> None:
    run = short_run()
    first = run.summary()
    assert first["steps"] == 10 and first["stepper"] == "rk4"
    first["steps"] = -1
    assert run.summary()["steps"] == 10
    assert "10 steps" in repr(run)


def test_copies_pickles_and_saved_runs_carry_the_arrays_and_summary(tmp_path) -> None:
    run = short_run()
    for other in (copy.deepcopy(short_run()), pickle.loads(pickle.dumps(short_run()))):
        assert other == run
        assert np.array_equal(other.velocity, run.velocity)
        assert other.summary()["final_velocities"] == run.summary()["final_velocities"]
    back = td.load_run(run.save(tmp_path / "r.npz"))
    assert back.summary() == run.summary()
    assert all(np.array_equal(getattr(back, k), getattr(run, k)) for k in ARRAYS)
