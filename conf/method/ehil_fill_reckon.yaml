# ehil_fill_stall with a reckoned stop (ehil.policy.methods.EhilFillReckon, issue 12): the fill network compresses
# the level near the brim, so above 0.9 of the capacity the stop goes by the fill reckoned along the line through
# the last second of readings below 0.9 (a constant-rate estimate); the reading's own stop and the stall stop stay.
# The rest is ehil_fill_stall's.
name: ehil_fill_reckon
