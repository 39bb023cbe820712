"""planners.occant: shapes, the anticipate() cell rules, the inferable region, checkpoint round trip
and its errors, and that a few optimizer steps on synthetic windows reduce the masked BCE."""

import numpy as np
import pytest
import torch

from mapping.cells import EMPTY, EXPLORED, MARKED, OBSTACLE
from planners.anticipation import OccAntConfig, inferable_mask
from planners.occant import OccAntModel, occant_from_payload, occant_payload

N = 61


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def window(seen_rows=slice(40, 61), seen_cols=slice(20, 41), wall_row=40) -> np.ndarray:
    """A depth-like window: a seen rectangle of floor whose far edge is an obstacle row."""
    w = np.zeros((2, N, N), dtype=np.uint8)
    w[EXPLORED, seen_rows, seen_cols] = MARKED
    w[OBSTACLE, wall_row, seen_cols] = MARKED
    return w


def saturated(bias: float) -> OccAntModel:
    """A model whose probabilities are sigmoid(bias) everywhere (all weights zero)."""
    torch.manual_seed(0)
    model = OccAntModel()
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
        model.head.bias.fill_(bias)
    return model.eval()


def test_forward_and_anticipate_shapes():
    model = OccAntModel().eval()
    logits = model(torch.zeros(3, 2, N, N))
    assert logits.shape == (3, 2, N, N)
    one = model.anticipate(window())
    assert one.shape == (2, N, N) and one.dtype == np.uint8
    many = model.anticipate(np.stack([window(), window(wall_row=45)]))
    assert many.shape == (2, 2, N, N) and many.dtype == np.uint8
    assert model.probabilities(window()).shape == (2, N, N)
    with pytest.raises(ValueError, match="expected"):
        model.anticipate(np.zeros((3, N, N), dtype=np.uint8))
    with pytest.raises(ValueError, match="expected"):
        model.anticipate(np.zeros((2, 60, 60), dtype=np.uint8))


def test_inferable_mask_is_a_disc_of_the_radius():
    seen = np.zeros((N, N), dtype=bool)
    seen[30, 30] = True
    mask = inferable_mask(seen, radius_m=1.2, resolution_m=0.08)  # 15 cells
    r, c = np.mgrid[:N, :N]
    expected = (r - 30) ** 2 + (c - 30) ** 2 <= 15 ** 2
    assert np.array_equal(mask, expected)
    assert mask.sum() == 709  # Gauss circle count N(15)
    assert not inferable_mask(np.zeros((N, N)), 1.2, 0.08).any()


def test_anticipate_all_occupied_model_follows_the_cell_rules():
    w = window()
    out = saturated(+20.0).anticipate(w)  # P = 1 everywhere
    seen = w[EXPLORED] != 0
    region = inferable_mask(seen, OccAntConfig().inferable_radius_m, 0.08)
    # Explored: exactly the inferable region (depth-seen cells included), at full confidence.
    assert np.array_equal(out[EXPLORED] != 0, region)
    assert set(np.unique(out[EXPLORED])) == {EMPTY, MARKED}
    # Obstacles: depth obstacles plus every unseen cell of the region; seen free floor stays free.
    assert np.array_equal(out[OBSTACLE] != 0, (w[OBSTACLE] != 0) | (region & ~seen))
    seen_free = seen & (w[OBSTACLE] == 0)
    assert not out[OBSTACLE][seen_free].any()


def test_anticipate_all_free_model_returns_the_depth_window():
    w = window()
    out = saturated(-20.0).anticipate(w)  # P = 0 everywhere: nothing anticipated
    assert np.array_equal(out, w)


def test_anticipate_encodes_confidence_as_uint8():
    out = saturated(0.4).anticipate(window())  # P = sigmoid(0.4) = 0.5987
    expected = round(float(torch.sigmoid(torch.tensor(0.4))) * 255)  # 153
    unseen = (window()[EXPLORED] == 0) & (out[EXPLORED] != 0)
    assert unseen.any() and set(np.unique(out[EXPLORED][unseen])) == {expected}
    assert set(np.unique(out[OBSTACLE][out[OBSTACLE] != MARKED])) <= {EMPTY, expected}


def test_payload_round_trip_and_mismatch():
    torch.manual_seed(3)
    model = OccAntModel(OccAntConfig(widths=(4, 8, 16), occupied_threshold=0.4))
    loaded = occant_from_payload(occant_payload(model, meta={"epochs": 2}))
    assert loaded.config == model.config and not loaded.training
    assert loaded.checkpoint_meta == {"epochs": 2}
    x = torch.rand(2, 2, N, N).round()
    with torch.no_grad():
        assert torch.equal(loaded(x), model(x))
    payload = occant_payload(model)
    payload["config"] = {**payload["config"], "widths": [8, 16, 32]}
    with pytest.raises(ValueError, match="checkpoint does not match the OccAnt model"):
        occant_from_payload(payload)
    with torch.no_grad():
        next(model.parameters()).view(-1)[0] = float("nan")
    with pytest.raises(ValueError, match="does not match the OccAnt model: .* NaN or infinite"):
        occant_from_payload(occant_payload(model))


def test_few_steps_reduce_masked_bce_on_synthetic_windows():
    """Label = the seen rectangle extended 10 rows further: learnable from the input."""
    from torch.nn.functional import binary_cross_entropy_with_logits as bce

    rng = np.random.default_rng(0)
    xs, ys = [], []
    for _ in range(16):
        top = int(rng.integers(20, 50))
        x = window(seen_rows=slice(top, N), wall_row=top) != 0
        y = np.zeros_like(x)
        y[EXPLORED, max(top - 10, 0):, 20:41] = True
        y[OBSTACLE, max(top - 10, 0), 20:41] = True
        xs.append(x)
        ys.append(y)
    x = torch.from_numpy(np.array(xs, dtype=np.float32))
    y = torch.from_numpy(np.array(ys, dtype=np.float32))
    torch.manual_seed(0)
    model = OccAntModel()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(25):
        loss = bce(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


def test_a_model_for_another_window_geometry_is_refused_by_the_explorer():
    import numpy as np

    from mapping.grid import GridSpec
    from planners.occant_nav import OccAntExplorer

    model = OccAntModel(OccAntConfig(widths=(4, 8, 16), resolution_m=0.05))  # the mapper's cells are 0.08 m
    with pytest.raises(ValueError, match="anticipation model works on 61-cell windows of 0.05 m cells, the "
                                         "mapper's local map has 61 cells of 0.08 m"):
        OccAntExplorer(model, np.random.default_rng(0), GridSpec(rows=200, cols=200))
