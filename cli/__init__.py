"""The `faea` command line: serve a task over MCP, list and check tasks, replay, run agents."""
