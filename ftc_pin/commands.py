"""Registry of the CLI sub-commands that live beside their code (reproduce, simulate, ...)."""

from . import arm_runs, benchmark, reproduce, snapshot_cmd

REGISTRY: list = [reproduce.register, arm_runs.register, snapshot_cmd.register, benchmark.register]
