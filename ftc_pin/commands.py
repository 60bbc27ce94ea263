"""Registry of the CLI sub-commands that live beside their code (reproduce, simulate, ...)."""

from . import arm_runs, benchmark, campaign, native_kernel, reproduce, snapshot_cmd, tune

REGISTRY: list = [reproduce.register, arm_runs.register, snapshot_cmd.register, benchmark.register,
                  campaign.register, tune.register, native_kernel.register]
