import numpy as np

from controllers.sac.checkpoints import load_actor_arrays, weights_path
from controllers.sac.inference import SacActor


def test_numpy_actor_equals_sb3_predict(sac_model, sac_weights_dir):
    actor = SacActor.for_seed(0, sac_weights_dir)
    rng = np.random.default_rng(0)
    states = rng.normal(0, 1, (500, 4)) * np.array([0.6, 0.15, 0.8, 0.4])
    states[:50] *= 20  # far outside the training box: saturated actions
    for x in states:
        ref, _ = sac_model.predict(x.astype(np.float32), deterministic=True)
        assert abs(actor.act(x) - float(ref[0])) < 1e-6


def test_exported_actor_is_compact(sac_weights_dir):
    path = weights_path(0, sac_weights_dir)
    assert path.stat().st_size < 1_000_000
    arrays = load_actor_arrays(path)
    assert arrays["w0"].shape == (256, 4) and arrays["w1"].shape == (256, 256) and arrays["w2"].shape == (1, 256)


def test_actions_stay_in_the_actuator_box(sac_weights_dir):
    actor = SacActor.for_seed(0, sac_weights_dir)
    for x in np.random.default_rng(1).normal(0, 100, (200, 4)):
        assert -0.4 <= actor.act(x) <= 0.4
