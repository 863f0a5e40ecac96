# EHIL with F2 reading the target's view (data.target_view: the target's region of the frame at about the
# camera's resolution) instead of the whole frame at 128x96 (ehil.policy.methods.EhilTargetView, issue 12).
# F1, F3 on the paper's F2's f(.), B(.), M(.) and Algorithm 2 are the paper's EHIL's.
name: ehil_target_view
