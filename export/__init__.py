"""Checkpoint -> C header (ffm_export), the checkpoint format (ffm_checkpoint), seeded initial checkpoints."""
