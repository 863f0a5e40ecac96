# @package _global_
# What `dvc repro` runs: the paper's demonstration set at a resolution 2-core machines train on.
profile: default
