# ehil_fill_tilt_back whose tilt follows the stream where F3 misreads the pour (ehil.policy.methods.EhilFillStreamTilt,
# issue 12): slowing down's first 0.48 s tilt back at least at the slowest demonstrator's mean rate then (-0.0515
# rad/s), and below 0.787 rad a fill read rising slower than any demonstration's (0.040 of the capacity in 12 frames)
# tilts the cup on at M(.)'s upper bound. The networks and other rules are ehil_fill_tilt_back's.
name: ehil_fill_stream_tilt
