"""planners.anticipation: the numpy forward pass episodes run computes the torch model's function
(planners.occant.OccAntModel, the reference), its checkpoint errors, and that loading the shipped
model for episodes does not import torch."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from mapping.cells import EXPLORED, MARKED, OBSTACLE
from planners.anticipation import AnticipationNet, OccAntConfig, anticipation_from_payload
from planners.occant import OccAntModel, occant_payload

N = 61


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def numpy_state(model: OccAntModel) -> dict:
    return {k: v.detach().numpy().copy() for k, v in model.state_dict().items()}


def depth_windows(rng: np.random.Generator, count: int) -> np.ndarray:
    """Depth-like windows: a seen wedge of floor in front of the camera (bottom middle) ending at a wall
    row, with scattered obstacle cells."""
    out = np.zeros((count, 2, N, N), dtype=np.uint8)
    rows, cols = np.mgrid[:N, :N]
    for w in out:
        reach = rng.integers(10, 50)
        wedge = (N - 1 - rows <= reach) & (np.abs(cols - N // 2) <= (N - rows) * rng.uniform(0.4, 1.0))
        w[EXPLORED][wedge] = MARKED
        w[OBSTACLE][(N - 1 - rows == reach) & wedge] = MARKED
        w[OBSTACLE][wedge & (rng.random((N, N)) < 0.03)] = MARKED
    return out


@pytest.mark.parametrize("widths,seed", [((12, 24, 48), 0), ((4, 8, 16), 1), ((12, 24, 48), 2)])
def test_numpy_forward_equals_the_torch_model(widths, seed):
    torch.manual_seed(seed)
    model = OccAntModel(OccAntConfig(widths=widths)).eval()
    with torch.no_grad():  # biases as large as the weights, so every layer's bias path matters
        for name, p in model.named_parameters():
            if name.endswith("bias"):
                p.uniform_(-0.5, 0.5)
    net = AnticipationNet(model.config, numpy_state(model))
    rng = np.random.default_rng(seed)
    windows = np.concatenate([depth_windows(rng, 4), (rng.random((2, 2, N, N)) < 0.3).astype(np.uint8) * MARKED])
    want = model.probabilities(windows)
    got = net.probabilities(windows)
    assert got.shape == want.shape == (6, 2, N, N) and got.dtype == np.float32
    assert np.abs(got - want).max() < 1e-5
    assert 0.05 < want.std()  # a non-trivial function, not a constant both sides agree on
    one = net.probabilities(windows[0])
    assert one.shape == (2, N, N) and np.array_equal(one, got[0])
    # The cell rules see the same probabilities: identical windows except where a probability lies
    # within float rounding of a threshold.
    a, b = net.anticipate(windows), model.anticipate(windows)
    near = np.abs(want - model.config.occupied_threshold) < 1e-5
    assert np.array_equal(a[~near], b[~near])
    a, b = net.anticipate(windows, 0.9), model.anticipate(windows, 0.9)
    near = np.abs(want - 0.9) < 1e-5
    assert np.array_equal(a[~near], b[~near])


def test_input_shape_errors_name_the_expected_shape():
    net = AnticipationNet(OccAntConfig(), numpy_state(OccAntModel()))
    with pytest.raises(ValueError, match=r"shape \(3, 61, 61\), expected \(2, 61, 61\)"):
        net.anticipate(np.zeros((3, N, N), dtype=np.uint8))
    with pytest.raises(ValueError, match="expected"):
        net.probabilities(np.zeros((2, 60, 60), dtype=np.uint8))


def test_payload_errors_are_one_line_and_name_the_weight():
    torch.manual_seed(0)
    payload = occant_payload(OccAntModel())
    payload["state_dict"] = {k: v.numpy() for k, v in payload["state_dict"].items()}
    assert isinstance(anticipation_from_payload(payload), AnticipationNet)
    missing = {**payload, "state_dict": {k: v for k, v in payload["state_dict"].items() if k != "dec1.0.bias"}}
    with pytest.raises(ValueError, match=r"does not match the OccAnt model: dec1.0.bias is None, \(12,\) expected"):
        anticipation_from_payload(missing)
    wrong = {**payload, "config": {**payload["config"], "widths": [8, 16, 32]}}
    with pytest.raises(ValueError, match=r"does not match the OccAnt model: enc1.0.weight is \(12, 8, 3, 3\)"):
        anticipation_from_payload(wrong)
    nan_head = np.full((8, 12, 1, 1), np.nan, np.float32)
    nan = {**payload, "state_dict": {**payload["state_dict"], "head.weight": nan_head}}
    with pytest.raises(ValueError, match="head.weight holds NaN or infinite values"):
        anticipation_from_payload(nan)
    with pytest.raises(ValueError, match="does not match the OccAnt model: .*config keys"):
        anticipation_from_payload({**payload, "config": {"size_cells": 61}})
    with pytest.raises(ValueError, match="does not match the OccAnt model"):
        anticipation_from_payload({"config": payload["config"]})


def test_episodes_load_the_shipped_model_without_torch():
    code = ("import sys, numpy as np\n"
            "from activenav.navigation import load_occant_checkpoint\n"
            "net = load_occant_checkpoint()\n"
            "w = np.zeros((2, 61, 61), np.uint8); w[1, 40:, 20:41] = 255; w[0, 40, 20:41] = 255\n"
            "out = net.anticipate(w, 0.9)\n"
            "print(type(net).__name__, out.shape, 'torch' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "AnticipationNet (2, 61, 61) False"
