# ehil_fill_lead_dagger3 whose slowing down may tilt the cup back below the tilts the demonstrators slowed down
# at (ehil.policy.methods.EhilFillTiltBack, issue 12): M(.)'s per-phase theta clamp no longer holds a fuller
# source than theirs tilted while its stream runs on. The networks and other rules are ehil_fill_lead_dagger3's.
name: ehil_fill_tilt_back
