"""Command-line tools: each is a `main(argv) -> int` callable from tests without a subprocess."""
