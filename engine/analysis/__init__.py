"""The analysis layer: linear statics (dense and sparse), the structure check, the event-to-event plastic path."""
