"""The task environments, one per file: attitude tracking, flip and hover recovery."""
