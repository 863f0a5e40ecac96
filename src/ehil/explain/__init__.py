"""Explainability (paper Sections II-C-3 and III-D): the logical graph of a pour, failure
prediction before execution, failure traces after it, and Grad-CAM on F1's and F2's decisions."""
