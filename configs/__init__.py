"""Gearbox configs shipped with gearwatch (one TOML file per gear pair)."""
