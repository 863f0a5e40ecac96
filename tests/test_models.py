"""The networks: the paper's trunk, F2's initialisation from F1, f(.) as F3's input."""

import torch

from ehil.models.networks import ActionNet, BCNet, FeatureTrunk, PhaseNet, StateNet


def tiny_trunk():
    return FeatureTrunk((8, 16, 16, 32), (1, 1, 1, 1), 8, 5)


def test_resnet34_trunk_has_33_convolutions_and_a_feature_vector():
    trunk = FeatureTrunk()
    assert trunk.n_convs == 33 and trunk.out_features == 512
    assert trunk(torch.zeros(1, 3, 96, 128)).shape == (1, 512)


def test_blocks_downsample_with_stride_2_where_the_map_shrinks():
    trunk = tiny_trunk()
    shapes = []
    x = trunk.stem(torch.zeros(1, 3, 96, 128))
    for block in trunk.stages:
        x = block(x)
        shapes.append(tuple(x.shape[2:]))
    assert shapes == [(24, 32), (12, 16), (6, 8), (3, 4)]


def test_heads_have_the_right_outputs():
    x = torch.randn(2, 3, 48, 64)
    assert PhaseNet(tiny_trunk(), (32,))(x).shape == (2, 4)
    state = StateNet(tiny_trunk(), (32, 16), 10, shared=1)
    assert state(x).shape == (2, 10) and state.embed(x).shape == (2, 32) == (2, state.embed_features)
    assert ActionNet(32, (16, 8))(state.embed(x)).shape == (2,)
    assert BCNet(tiny_trunk(), (16, 8))(x).shape == (2,)


def test_state_net_starts_from_phase_net_weights():
    torch.manual_seed(0)
    phase = PhaseNet(tiny_trunk(), (32,))
    state = StateNet(tiny_trunk(), (32, 16), 10, shared=1)
    copied = state.init_from_phase(phase)
    assert "embed_fc.0.weight" in copied and any(k.startswith("trunk.stem") for k in copied)
    for k, v in phase.trunk.state_dict().items():
        assert torch.equal(state.trunk.state_dict()[k], v), k
    assert torch.equal(state.embed_fc[0].weight, phase.fc[0].weight)
    assert not torch.equal(state.out.weight[:4], phase.out.weight)  # the classifier is new
