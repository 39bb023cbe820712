"""Fixtures shared by the test folders."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def room(tmp_path_factory) -> str:
    """An empty 8 x 6 m room as a ROS map (5 cm cells, a 20 cm wall ring); its scene id."""
    import cv2

    folder = tmp_path_factory.mktemp("room")
    img = np.full((120, 160), 254, np.uint8)
    img[:4], img[-4:], img[:, :4], img[:, -4:] = 0, 0, 0, 0
    cv2.imwrite(str(folder / "room.pgm"), img)
    (folder / "room.yaml").write_text("image: room.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                      "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return f"rosmap:{folder / 'room.yaml'}"


@pytest.fixture
def one_torch_thread():
    """One torch thread for the test (modules that need it: `pytestmark = pytest.mark.usefixtures(
    "one_torch_thread")`): on a loaded 2-core machine two spinning OpenMP threads run tiny batches
    10-100x slower."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
