"""The beat-activation ensemble: the mean of its members' probabilities, whole-sequence and
streamed alike, its folder round trip, the members it refuses, and the build that records where
each member came from."""

import json

import numpy as np
import pytest

from mw_lib.errors import CheckpointError
from mw_lib.music.activation import (ENSEMBLE_FILE, ActivationModel, EnsembleActivationModel,
                                     TCNConfig, build_torch_model)


def tiny(causal=True, seed=0, diff_input=True, n_blocks=4, sidecar=None):
    """A small TCN with random weights drawn from `seed` (the torch initialisation's shapes)."""
    cfg = TCNConfig(causal=causal, dropout=0.0, channels=8, n_blocks=n_blocks, diff_input=diff_input)
    shapes = {k: v.shape for k, v in build_torch_model(cfg).state_dict().items()}
    rng = np.random.default_rng(seed)
    return ActivationModel(cfg, {k: 0.3 * rng.standard_normal(s) for k, s in shapes.items()}, sidecar)


def frames(n=160, seed=3):
    return np.random.default_rng(seed).standard_normal((n, 64)).astype(np.float32)


def test_ensemble_is_the_mean_of_its_members_probabilities():
    a, b = tiny(seed=1), tiny(seed=2)
    x = frames()
    pa, pb = a.activations(x), b.activations(x)
    assert not np.allclose(pa, pb, atol=1e-3)  # two different networks
    ens = EnsembleActivationModel({"a": a, "b": b})
    assert np.allclose(ens.activations(x), (pa + pb) / 2, atol=1e-6)
    # The logits are those of the mean probability; one member alone is that member.
    assert np.allclose(1 / (1 + np.exp(-ens.logits(x))), (pa + pb) / 2, atol=1e-5)
    assert np.allclose(EnsembleActivationModel({"a": a}).activations(x), pa, atol=1e-6)


def test_causal_ensemble_streams_exactly_and_ignores_the_future():
    ens = EnsembleActivationModel({"a": tiny(seed=1), "b": tiny(seed=2, n_blocks=3)})
    x = frames()
    y = x.copy()
    y[120:] = 4.0  # only the future of frame 119 changes
    assert np.allclose(ens.activations(x)[:120], ens.activations(y)[:120], atol=1e-6)
    stream = ens.stream()
    assert np.allclose(np.array([stream.step(f) for f in x]), ens.activations(x), atol=1e-5)
    with pytest.raises(CheckpointError, match="causal"):
        EnsembleActivationModel({"a": tiny(causal=False), "b": tiny(causal=False, seed=2)}).stream()


def test_members_of_one_architecture_stream_as_one_stack():
    from mw_lib.music.activation import StreamingStack

    a, b, c = tiny(seed=1), tiny(seed=2), tiny(seed=4, n_blocks=3)
    x = frames()
    stream = EnsembleActivationModel({"a": a, "b": b, "c": c}).stream()
    assert [s.n_models for s in stream._stacks] == [2, 1]  # a and b batched, c alone
    stack = StreamingStack([a, b])
    each = np.array([stack.step_all(f) for f in x])  # (T, 2 models, 2 outputs)
    assert np.allclose(each[:, 0], a.activations(x), atol=1e-5)
    assert np.allclose(each[:, 1], b.activations(x), atol=1e-5)
    with pytest.raises(CheckpointError, match="share one architecture"):
        StreamingStack([a, c])
    with pytest.raises(CheckpointError, match="at least one model"):
        StreamingStack([])


def test_ensemble_refuses_members_that_do_not_fit_together():
    with pytest.raises(CheckpointError, match="causal=False"):
        EnsembleActivationModel({"a": tiny(), "b": tiny(causal=False)})
    with pytest.raises(CheckpointError, match="diff_input=False"):
        EnsembleActivationModel({"a": tiny(), "b": tiny(diff_input=False)})
    with pytest.raises(CheckpointError, match="at least one"):
        EnsembleActivationModel({})
    inner = EnsembleActivationModel({"a": tiny()})
    with pytest.raises(CheckpointError, match="itself an ensemble"):
        EnsembleActivationModel({"a": tiny(), "e": inner})


def test_ensemble_folder_round_trip_through_activation_model_load(tmp_path):
    ens = EnsembleActivationModel({"a": tiny(seed=1), "b": tiny(seed=2)}, {"kind": "beat_ensemble"})
    ens.save(tmp_path / "e")
    assert json.loads((tmp_path / "e" / ENSEMBLE_FILE).read_text())["members"] == ["a", "b"]
    back = ActivationModel.load(tmp_path / "e")  # the one loader dispatches on ensemble.json
    assert isinstance(back, EnsembleActivationModel) and back.sidecar == {"kind": "beat_ensemble"}
    x = frames()
    assert np.allclose(back.activations(x), ens.activations(x), atol=1e-6)
    (tmp_path / "e" / ENSEMBLE_FILE).write_text(json.dumps({"members": ["a"], "combine": "max"}))
    with pytest.raises(CheckpointError, match="unknown combine rule 'max'"):
        ActivationModel.load(tmp_path / "e")
    (tmp_path / "e" / ENSEMBLE_FILE).write_text("{not json")
    with pytest.raises(CheckpointError, match="not an ensemble record"):
        ActivationModel.load(tmp_path / "e")
    (tmp_path / "e" / ENSEMBLE_FILE).write_text(json.dumps({"members": ["a", "gone"]}))
    with pytest.raises(CheckpointError, match="no beat activation model"):
        ActivationModel.load(tmp_path / "e")


def test_build_ensemble_records_its_members_and_the_command(tmp_path):
    from mw_lib.music.train_beats import build_ensemble

    for name, seed in (("m1", 1), ("m2", 2)):
        tiny(seed=seed, sidecar={"variant": "online", "git_commit": f"c{seed}", "n_train": 100 * seed,
                                 "chosen_epoch": 5, "seed": seed, "validation_f": 0.5,
                                 "wall_clock_s": 10.0, "command": "train"}).save(tmp_path / name)
    out = tmp_path / "ens"
    (out).mkdir()
    (out / "hmm.json").write_text("{}")  # a stale decoder of an earlier build is removed
    ens = build_ensemble({"m1": tmp_path / "m1", "m2": tmp_path / "m2"}, "online", out)
    side = json.loads((out / "sidecar.json").read_text())
    assert side["kind"] == "beat_ensemble" and side["n_train"] == 200
    assert [m["git_commit"] for m in side["members"]] == ["c1", "c2"]
    assert "--ensemble m1=" in side["command"] and f"--out {out}" in side["command"]
    assert not (out / "hmm.json").exists()
    x = frames()
    want = (ActivationModel.load(tmp_path / "m1").activations(x)
            + ActivationModel.load(tmp_path / "m2").activations(x)) / 2
    assert np.allclose(ActivationModel.load(out).activations(x), want, atol=1e-6)
    assert np.allclose(ens.activations(x), want, atol=1e-6)
    with pytest.raises(CheckpointError, match="not online|offline model"):
        tiny(causal=False, sidecar={"variant": "offline"}).save(tmp_path / "off")
        build_ensemble({"m1": tmp_path / "m1", "off": tmp_path / "off"}, "online", out)
    with pytest.raises(CheckpointError, match="at least two"):
        build_ensemble({"m1": tmp_path / "m1"}, "online", out)


def test_retrain_shipped_retrains_each_member_from_its_config_and_rebuilds(tmp_path, monkeypatch):
    """TRAIN = True in notebook 01: an ensemble's members are retrained from their own sidecars'
    configs into their source folders and the ensemble rebuilt from them (the training and the
    choices on validation replaced by stand-ins that record their calls)."""
    from mw_lib.music import beatdata
    from mw_lib.music import train_beats as tb

    calls = []

    def fake_train(cfg, out_dir, progress=True, log_dir=None, **kw):
        calls.append((cfg.n_train, cfg.seed, str(out_dir)))
        m = tiny(seed=cfg.seed + 10, sidecar={"variant": "online", "config": tb.dataclasses.asdict(cfg),
                                                "n_train": cfg.n_train, "git_commit": "new"})
        m.save(out_dir)
        return m

    monkeypatch.setattr(tb, "train", fake_train)
    monkeypatch.setattr(tb, "select_decoder", lambda *a, **k: calls.append("decoder"))
    monkeypatch.setattr(tb, "fit_meter", lambda folder, v, tr, val, *a, **k: calls.append(("meter", tr)))
    monkeypatch.setattr(beatdata, "validation_examples", lambda *a, **k: [])
    monkeypatch.setattr(beatdata, "build_split", lambda split, n, **k: f"{split}:{n}")
    monkeypatch.setattr(tb, "CHECKPOINT_DIR", tmp_path / "ship")
    monkeypatch.setattr(tb, "REPO_ROOT", tmp_path)
    for name, n_train, seed in (("a", 2040, 1), ("b", 2280, 2)):
        cfg = tb.BeatTrainConfig(variant="online", n_train=n_train, seed=seed)
        tiny(seed=seed, sidecar={"variant": "online", "config": tb.dataclasses.asdict(cfg), "n_train": n_train,
                                 "git_commit": "old"}).save(tmp_path / name)
        (tmp_path / name / "hmm.json").write_text("{}")
    tb.build_ensemble({"a": tmp_path / "a", "b": tmp_path / "b"}, "online", tmp_path / "ship" / "online")
    dest = tb.retrain_shipped("online", progress=False)
    assert calls[:2] == [(2040, 1, str(tmp_path / "a")), (2280, 2, str(tmp_path / "b"))]
    assert calls[2:] == ["decoder", ("meter", "train:2280")]  # the largest training split
    assert not (tmp_path / "a" / "hmm.json").exists()  # chosen for the old weights
    side = tb.json.loads((dest / "sidecar.json").read_text())
    assert [m["git_commit"] for m in side["members"]] == ["new", "new"]
    x = frames()
    want = (tiny(seed=11).activations(x) + tiny(seed=12).activations(x)) / 2
    assert np.allclose(ActivationModel.load(dest).activations(x), want, atol=1e-6)
