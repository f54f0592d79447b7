"""The flight loop seen from Python: the launcher, the LCM fault proxy, benches of the loop."""
