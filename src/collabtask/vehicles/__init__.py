"""collabtask.vehicles."""
