# EHIL paced by the fill (ehil.policy.methods.EhilFillPaced, issue 12): ehil_fill_dagger's networks and stop;
# before the stop, the state is the fill reading's (not F2's) and F1 may slow down or leave only within
# 5 points of the capacity of the stop (F1 and F2 read a target not empty at the start as a finished pour).
# F3 on f(.), B(.), M(.) and the rest of Algorithm 2 are ehil_fill_dagger's.
name: ehil_fill_paced
