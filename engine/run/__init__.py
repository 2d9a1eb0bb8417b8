"""The run layer: running a scene (settings, stops, the one watch), the stable step, static mode, result files."""
