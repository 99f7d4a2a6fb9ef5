"""Training: PPO of the low-level phase tracker (`low_level`), its fine-tuning on the estimated or
constant G (`grf`), PPO of the high-level phase modulator (`high_level`) and the choice of the
shipped modulator among seeds (`modulator_selection`)."""
