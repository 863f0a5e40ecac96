# ehil_fill_stream_tilt in which only the fill ends pouring (ehil.policy.methods.EhilFillEndsPour, issue 12): F1's
# slowing down and leaving are held back while the fill is read below the stop (margin 0, not 0.05), so the
# fill, reckoned, lead or stall stop ends it. The networks and other rules are ehil_fill_stream_tilt's.
name: ehil_fill_ends_pour
