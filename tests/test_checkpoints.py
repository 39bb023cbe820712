"""Checkpoint files (activenav.io.checkpoint): written atomically with their format, read back by
the owner of the format, and every bad file is one CheckpointError naming it."""

import pytest
import torch

from activenav.errors import CheckpointError
from activenav.io.checkpoint import read_checkpoint, write_checkpoint
from activenav.navigation import load_occant_model, save_occant_model
from planners.anticipation import OccAntConfig
from planners.occant import OccAntModel


def test_write_then_read_with_and_without_torch(tmp_path):
    path = tmp_path / "c.pt"
    write_checkpoint(path, "kind-v1", {"step": 7, "w": torch.arange(6, dtype=torch.float32).view(2, 3)})
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temporary file left
    payload = read_checkpoint(path, "kind-v1", "a kind")
    assert payload["format"] == "kind-v1" and payload["step"] == 7
    assert torch.equal(payload["w"], torch.arange(6, dtype=torch.float32).view(2, 3))
    arrays = read_checkpoint(path, "kind-v1", "a kind", without_torch=True)
    assert arrays["w"].tolist() == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]
    with pytest.raises(CheckpointError, match=r"c\.pt: not an other checkpoint \(format is not 'other-v1'\)"):
        read_checkpoint(path, "other-v1", "an other")


@pytest.mark.parametrize("without_torch", [False, True])
def test_missing_and_truncated_files_are_one_line(tmp_path, without_torch):
    with pytest.raises(CheckpointError, match="none.pt: no such checkpoint file"):
        read_checkpoint(tmp_path / "none.pt", "kind-v1", "a kind", without_torch)
    path = tmp_path / "cut.pt"
    write_checkpoint(path, "kind-v1", {"w": torch.zeros(1000)})
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="cut.pt: not a readable checkpoint") as err:
        read_checkpoint(path, "kind-v1", "a kind", without_torch)
    assert "\n" not in str(err.value)


def test_occant_model_file_round_trip_and_errors(tmp_path):
    torch.manual_seed(3)
    model = OccAntModel(OccAntConfig(widths=(4, 8, 16), occupied_threshold=0.4))
    path = tmp_path / "m.pt"
    save_occant_model(path, model, meta={"epochs": 2})
    loaded = load_occant_model(path)
    assert loaded.config == model.config and loaded.checkpoint_meta == {"epochs": 2}
    x = torch.rand(2, 2, 61, 61).round()
    with torch.no_grad():
        assert torch.equal(loaded(x), model(x))
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "something-else"}, foreign)
    with pytest.raises(CheckpointError, match="foreign.pt: not an OccAnt checkpoint"):
        load_occant_model(foreign)
    mismatched = tmp_path / "mismatched.pt"
    payload = torch.load(path, weights_only=True)
    payload["config"]["widths"] = [8, 16, 32]
    torch.save(payload, mismatched)
    with pytest.raises(CheckpointError, match="mismatched.pt: checkpoint does not match the OccAnt model"):
        load_occant_model(mismatched)
