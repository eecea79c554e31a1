"""collabtask.sim."""
