"""collabtask.net."""
