"""Registry of the CLI sub-commands that live beside their code (reproduce, simulate, ...)."""

from . import arm_runs, benchmark, reproduce

REGISTRY: list = [reproduce.register, arm_runs.register, benchmark.register]
