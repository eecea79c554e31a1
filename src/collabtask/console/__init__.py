"""collabtask.console."""
