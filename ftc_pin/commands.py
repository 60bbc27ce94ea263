"""Registry of the CLI sub-commands that live beside their code (reproduce, simulate, ...)."""

REGISTRY: list = []
