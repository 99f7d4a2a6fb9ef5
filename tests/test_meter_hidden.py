"""The hidden-state level evidence (recipe v15, mw_lib.music.meter_hidden) on hand-built cases."""

import numpy as np
import pytest

from mw_lib.music import meter_hidden
from mw_lib.music.activation import ActivationModel, EnsembleActivationModel, TCNConfig, build_torch_model


def test_standardized_columns_have_zero_mean_and_unit_spread():
    rng = np.random.default_rng(0)
    h = rng.normal(3.0, [0.5, 4.0, 10.0], size=(400, 3))
    z = meter_hidden.standardized(h)
    assert np.allclose(z.mean(axis=0), 0.0, atol=1e-9)
    assert np.allclose(z.std(axis=0), 1.0, atol=1e-4)


def test_raw_features_by_hand():
    # 1000 frames, beats every 60 frames from 30: channel 0 fires on the beats only, channel 1 on
    # the beats and the half-beats, channel 2 on the beats and both thirds.
    beats = np.arange(30, 1000, 60.0)
    z = np.zeros((1000, 3))
    z[beats.astype(int), :] = 1.0
    z[(beats + 30).astype(int)[:-1], 1] = 1.0
    z[(beats + 20).astype(int)[:-1], 2] = 1.0
    z[(beats + 40).astype(int)[:-1], 2] = 1.0
    x = meter_hidden.raw_features(beats, z)
    at, half, thirds = x[:3], x[3:6], x[6:9]
    assert np.allclose(at, 1.0)
    assert np.allclose(half, [1.0, 0.0, 1.0])    # only channel 1 is as strong on the half-beat
    assert np.allclose(thirds, [1.0, 1.0, 0.0])  # only channel 2 is as strong on the thirds
    assert np.isnan(meter_hidden.raw_features(np.array([30.0]), z)).all()
    assert x.size == 3 * (1 + len(meter_hidden.CONTRASTS))


def test_projection_finds_the_axis_of_spread_and_names_bad_input():
    rng = np.random.default_rng(1)
    t = rng.normal(size=(300, 1))
    x = np.hstack([t, -t, 0.01 * rng.normal(size=(300, 1))])  # spread along (1, -1, 0)
    p = meter_hidden.fit_projection(x, 1)
    axis = p.components[0] / np.linalg.norm(p.components[0])
    assert abs(abs(axis @ np.array([1, -1, 0]) / np.sqrt(2)) - 1.0) < 0.05
    assert np.allclose(p(p.mean), 0.0)
    assert meter_hidden.Projection.from_dict(p.to_dict())(x[:5]) == pytest.approx(p(x[:5]))
    with pytest.raises(ValueError, match="3 values, the projection was fit on 3|2 values"):
        p(x[:, :2])
    with pytest.raises(ValueError, match="n = 4 components"):
        meter_hidden.fit_projection(x, 4)
    assert meter_hidden.names(2) == ("hidden_pc1", "hidden_pc2")


def _tiny(seed):
    import torch

    cfg = TCNConfig(channels=4, n_blocks=2, n_in=5)
    torch.manual_seed(seed)
    module = build_torch_model(cfg)
    for p in module.parameters():
        torch.nn.init.normal_(p, std=0.5)
    return ActivationModel.from_torch(cfg, module)


def test_hidden_is_what_the_output_layer_reads_and_ensembles_stack_members():
    a, b = _tiny(0), _tiny(1)
    x = np.random.default_rng(2).normal(size=(50, 5)).astype(np.float32)
    h = a.hidden(x)
    assert h.shape == (50, 4)
    head = h @ a.w["head.weight"][:, :, 0].T + a.w["head.bias"]
    assert np.allclose(head, a.logits(x), atol=1e-5)
    ens = EnsembleActivationModel({"a": a, "b": b})
    assert np.allclose(ens.hidden(x), np.hstack([h, b.hidden(x)]))


def test_time_stretch_by_hand_and_tta_maps_back_to_the_original_frames():
    from mw_lib.music.activation import time_stretched, tta_activations

    x = np.arange(10, dtype=np.float32)[:, None] * np.ones((1, 3), np.float32)
    assert np.allclose(time_stretched(x, 2.0)[:, 0], [0, 2, 4, 6, 8])          # twice as fast
    assert np.allclose(time_stretched(x, 0.5)[:5, 0], [0, 0.5, 1, 1.5, 2])     # half as fast
    assert time_stretched(x, 0.5).shape == (20, 3)
    with pytest.raises(ValueError, match="positive factor"):
        time_stretched(x, 0.0)
    a = _tiny(0)
    f = np.random.default_rng(5).normal(size=(80, 5)).astype(np.float32)
    assert np.allclose(tta_activations(a, f, factors=(1.0,)), a.activations(f), atol=1e-6)
    out = tta_activations(a, f, factors=(0.9, 1.0, 1 / 0.9))
    assert out.shape == (80, 2) and np.all((out > 0) & (out < 1))
