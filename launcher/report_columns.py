"""The columns of a batch's report: the field names of ``runs.csv`` (one row per task × seed),
``summary.csv`` (per category) and ``tasks.csv`` (per task), in order. `faea.launcher.report` fills
them, `faea.launcher.report_page` shows them (under its readable `LABELS`)."""

RUN_COLUMNS = [
    "benchmark", "task", "category", "seed", "status", "success", "stop_reason", "tries", "tries_to_success",
    "tool_calls", "tool_errors", "operator_notes", "turns", "input_tokens", "output_tokens", "cost_usd", "minutes", "agent",
    "model", "prompt", "steps", "folder",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "category", "runs", "tasks", "seeds", "solved", "failed", "errored", "unfinished", "success_rate",
    "success_rate_seed_mean", "success_rate_seed_ci95", "tries_to_success_mean", "tool_calls_per_run",
    "turns_per_run", "output_tokens_per_run", "cost_usd_per_run", "minutes_per_run", "steps_to_success_median",
]  # fmt: skip
# Per task (a policy's evaluation reads best this way): the summary's measures of each task's runs.
TASK_COLUMNS = [
    "task", "runs", "seeds", "solved", "failed", "errored", "success_rate", "success_rate_seed_ci95",
    "steps_to_success_median", "tries_to_success_mean", "tool_calls_per_run", "minutes_per_run",
]  # fmt: skip
