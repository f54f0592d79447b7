"""Reading ffm flight logs (LCM event logs): decoding, per-run metrics, summaries."""
