"""The model-variant sweep: each variant's models differ from the training model in exactly the
swept parameter."""

import numpy as np
import pytest

from mw_lib.errors import MwError
from mw_lib.evaluation import model_variants as mv
from mw_lib.tasks.phase_tracking import BatchedPhaseTracking, NO_RANDOMIZATION, TaskConfig

# MjModel fields each variant may change.
FIELDS = {"foot_condim": {"geom_condim"}, "impratio": {"opt.impratio"},
          "joint_damping": {"dof_damping"}, "joint_armature": {"dof_armature"},
          "joint_frictionloss": {"dof_frictionloss"}, "pd_gain_scale": {"actuator_gainprm", "actuator_biasprm"}}


def _fields(m) -> dict:
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        try:
            v = getattr(m, name)
        except Exception:
            continue
        if isinstance(v, np.ndarray) and v.dtype != object:
            out[name] = v.copy()
    for name in dir(m.opt):
        if not name.startswith("_"):
            v = getattr(m.opt, name)
            if isinstance(v, (int, float, np.ndarray)):
                out[f"opt.{name}"] = np.array(v, copy=True)
    return out


class _Env:
    """The two attributes apply_variant reads, on one compiled model."""

    def __init__(self):
        env = BatchedPhaseTracking(1, TaskConfig(randomization=NO_RANDOMIZATION), seed=0)
        self.models, self.layout = env.models, env.layout
        self._nominal_gain, self._nominal_bias = env._nominal_gain, env._nominal_bias


@pytest.mark.parametrize("name,value", mv.VARIANTS)
def test_variant_changes_exactly_its_parameter(name, value):
    base = _fields(_Env().models[0])
    env = _Env()
    mv.apply_variant(env, name, value)
    new = _fields(env.models[0])
    changed = {k for k in base if not np.array_equal(base[k], new[k])}
    assert changed == FIELDS[name], changed
    assert value != mv.nominal_value(name)


def test_variant_values_land_where_they_should():
    env = _Env()
    mv.apply_variant(env, "foot_condim", 6)
    m = env.models[0]
    assert set(m.geom_condim[env.layout.foot_geoms]) == {6}
    assert m.geom_condim[env.layout.floor_geom] != 6 or 6 == 3
    env = _Env()
    gain0 = env.models[0].actuator_gainprm[:, 0].copy()
    mv.apply_variant(env, "pd_gain_scale", 1.2)
    np.testing.assert_allclose(env.models[0].actuator_gainprm[:, 0], 1.2 * gain0)
    env = _Env()
    mv.apply_variant(env, "joint_damping", 2.0)
    np.testing.assert_allclose(env.models[0].dof_damping[6:], 2.0)
    assert np.all(env.models[0].dof_damping[:6] == 0)


def test_unknown_variant_is_refused():
    with pytest.raises(MwError, match="unknown model variant"):
        mv.apply_variant(_Env(), "gravity", 3.0)
