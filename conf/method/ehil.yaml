# The hierarchy: F1 -> F2 (from F1) -> F3 on f(.) of F2; B(.), M(.), Algorithm 2 online.
# name: a method registered in ehil.policy.methods (the fill-paced presets beside it name their algorithm and rules).
name: ehil
