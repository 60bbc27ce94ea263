"""An ftc_pin controller plugin: its laws register when ftc_pin imports ``.laws``."""
