"""collabtask.protocol."""
