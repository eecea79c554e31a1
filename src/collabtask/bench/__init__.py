"""collabtask.bench."""
