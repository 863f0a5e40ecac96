# ehil_fill_lead with the fill network after a third round of data aggregation (ehil.policy.methods.
# EhilFillLeadDagger3, issue 12): stage aggregate_fill3 keeps the states ehil_fill_lead visits on the training
# scenes, in Table IV's situations too, labelled with the true fill; stage train_fill_dagger3 trains round 2's
# network on all three rounds' frames and the demonstrations. The rules and their settings are ehil_fill_lead's.
name: ehil_fill_lead_dagger3
