# The hierarchy: F1 -> F2 (from F1) -> F3 on f(.) of F2.
name: ehil
