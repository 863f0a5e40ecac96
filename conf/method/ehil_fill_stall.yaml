# ehil_fill_paced with a stall stop (ehil.policy.methods.EhilFillStall, issue 12): while pouring, once the fill
# read has risen in the pour and is at least half, a mean of 12 readings less than 1 point of the capacity above
# the 12 before (the level no longer rising: overflowing) moves the phase to slowing down. The rest is
# ehil_fill_paced's.
name: ehil_fill_stall
