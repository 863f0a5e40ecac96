"""Evaluation: offline (Table III) now; closed-loop success rates in the world later."""
