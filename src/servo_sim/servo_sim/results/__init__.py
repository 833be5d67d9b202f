"""A run directory (run.json, the bag, logs), whichever way the run was made."""
