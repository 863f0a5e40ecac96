# The baseline: ResNet trunk + FC layers, end to end, pixels -> pouring angle.
name: bc
