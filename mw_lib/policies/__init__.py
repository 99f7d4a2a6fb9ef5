"""Policies: the trained low-level policy (`low_level`), its TorchScript export (`export`), the GRF
estimator (`grf_estimator`), the modulator's relative-phase layer (`modulator_network`) and where
the shipped checkpoints live and how they load (`registry`). The high-level policy is
`mw_lib.policies.high_level.HighLevelPolicy`."""
