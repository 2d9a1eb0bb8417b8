"""FPM Studio rendering: reads (model, state), never writes simulation data."""
