"""`platform strategy`: which engagement order is best for a given shooter (Monte-Carlo on the batch integrator)."""
