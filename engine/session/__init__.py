"""The session layer: the window's live edits and run control."""
