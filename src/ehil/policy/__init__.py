"""The policies (paper Section II-D): each method as one object (``methods``: EHIL, BC and
their variants, in a registry), and EHIL's control law, small and torch-free: transition
determination B(.) (``transition``), the safety constraints M(.) (``constraints``) and
Algorithm 2's controller (``controller``)."""
