# The hierarchy: F1 -> F2 (from F1) -> F3 on f(.) of F2; B(.), M(.), Algorithm 2 online.
# name: a method registered in ehil.policy.methods; a variant is a registered subclass and a file like this one.
name: ehil
