"""The simulator's process: ``python -m faea.server.child --fd N`` (started by `faea.server.worker.handle.Worker`)."""

from faea.server.child.serve import main

main()
