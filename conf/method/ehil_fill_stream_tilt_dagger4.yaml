# ehil_fill_stream_tilt with its fill network after a fourth round of data aggregation
# (ehil.policy.methods.EhilFillStreamTiltDagger4, issue 12): stage aggregate_fill4 keeps ehil_fill_stream_tilt's
# visits on round 3's network in the training scenes, in Table IV's situations too, labelled with the true fill;
# stage train_fill_dagger4 trains round 3's network on the demonstrations and all four rounds' frames.
name: ehil_fill_stream_tilt_dagger4
