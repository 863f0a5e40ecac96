# The baseline: ResNet trunk + FC layers, end to end, pixels -> pouring angle (ehil.policy.methods.Bc).
name: bc
