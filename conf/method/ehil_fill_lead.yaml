# ehil_fill_reckon_dagger2 with the lead stop (ehil.policy.methods.EhilFillLead, issue 12): while pouring, the
# fill and what the rate read brings in 0.28 s more (what arrived after the demonstrators began to slow down) reach
# the demonstrators' final fill; the stall stop only above 0.75 read. The networks are ehil_fill_reckon_dagger2's.
name: ehil_fill_lead
