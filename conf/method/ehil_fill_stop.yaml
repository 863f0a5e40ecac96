# EHIL with a stop read from the fill (ehil.policy.methods.EhilFillStop, issue 12): a fill network
# (stage train_fill) reads V / V_all from the target's view, and while pouring the phase becomes slowing
# down once the target is as full as the demonstrators' was when they began to slow down. F1, F2, F3 on
# f(.), B(.), M(.) and the rest of Algorithm 2 are the paper's EHIL's.
name: ehil_fill_stop
