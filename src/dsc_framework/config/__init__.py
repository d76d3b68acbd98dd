"""Scenario files (TOML): reading, validation, and running one scenario."""
