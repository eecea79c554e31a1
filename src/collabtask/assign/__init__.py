"""collabtask.assign."""
