"""Warm starts of the end-to-end navigation network (`train-nav --init-from`): a joint-action or a
fixed-camera network that starts as a trained one-view fixed-camera network and acts as it does,
the inputs it adds (the camera's offset from the body, the camera policy's inputs) unread at first."""

from __future__ import annotations

from dataclasses import asdict, replace

import torch

from activenav.endtoend.actions import ACTION_SPACES, FIXED_TO_JOINT, JOINT_ACTIONS, offset_bins
from activenav.endtoend.camera_inputs import CROP_NET
from activenav.endtoend.nets import NavNet, NavNetConfig

CAMERA_VARIANT_LOGIT_OFFSET = -3.0
"""Logit of a joint action that moves the camera apart from the body, relative to its body
motion's fixed-camera action, in a network started from a fixed-camera one (`joint_from_fixed`):
e^-3, the two camera variants of a motion take ~9% of its probability at the start."""


def _gru_inputs(c: NavNetConfig) -> list[tuple[str, int]]:
    """The GRU's input blocks (name, width) in the order `NavNet.encode` and `NavNet.forward_obs` concatenate them."""
    blocks = [("visual", len(c.views) * c.visual_features), ("goal", c.goal_embedding), ("action", c.action_embedding)]
    if c.camera_offsets:
        blocks.append(("offset", c.offset_embedding))
    if c.camera_inputs:
        blocks += [("crop", CROP_NET.map_features), ("heading", CROP_NET.heading_embedding)]
    if c.map_cells:
        blocks.append(("map", c.map_features))
    return blocks


def dropped_inputs(start: NavNetConfig, config: NavNetConfig) -> list[str]:
    """The inputs a network of `start` reads that one of `config` would not (a warm start from it
    must keep them all): "camera offset", "camera policy's inputs"."""
    return [name for name, read, kept in (("camera offset", start.camera_offsets, config.camera_offsets),
                                          ("camera policy's inputs", start.camera_inputs, config.camera_inputs))
            if read and not kept]


def _warm_started(fixed: NavNet, config: NavNetConfig) -> NavNet:
    """A network of `config` with `fixed`'s encoder, goal embedding, map (multion), camera-offset
    embedding and camera-input encoders (those `fixed` has), GRU and critic; the GRU's input weights
    of the inputs `fixed` lacks start zero (unread). Its actor and action embedding are the caller's.
    ValueError when `config` drops an input `fixed` reads."""
    c = fixed.config
    if dropped_inputs(c, config):
        raise ValueError(f"a warm start keeps every input of the network it starts from "
                         f"({', '.join(dropped_inputs(c, config))})")
    net = NavNet(config)
    for name in ("encoder", "goal_embed", "critic", *(("map",) if c.map_cells else ()),
                 *(("offset_embed",) if c.camera_offsets else ()),
                 *(("crop_convs", "crop_fc", "heading_embed") if c.camera_inputs else ())):
        getattr(net, name).load_state_dict(getattr(fixed, name).state_dict())
    net.gru.weight_hh.copy_(fixed.gru.weight_hh)
    net.gru.bias_ih.copy_(fixed.gru.bias_ih)
    net.gru.bias_hh.copy_(fixed.gru.bias_hh)
    net.gru.weight_ih.zero_()
    columns, start = {}, 0
    for name, width in _gru_inputs(config):
        columns[name], start = slice(start, start + width), start + width
    start = 0
    for name, width in _gru_inputs(c):
        net.gru.weight_ih[:, columns[name]] = fixed.gru.weight_ih[:, start:start + width]
        start += width
    return net


def _check_start(fixed: NavNet) -> None:
    c = fixed.config
    if (c.camera, c.views) != ("fixed", ("front",)) or c.camera_offsets not in (0, offset_bins("joint")):
        raise ValueError("a warm start is from a one-view fixed-camera network")


@torch.no_grad()
def joint_from_fixed(fixed: NavNet, variant_logit_offset: float = CAMERA_VARIANT_LOGIT_OFFSET,
                     camera_inputs: bool = False) -> NavNet:
    """A joint-action network that starts as the fixed-camera network `fixed` (its warm start,
    `train-nav --camera joint --init-from`): the same encoder, embeddings, map (multion), GRU and
    critic; joint action FIXED_TO_JOINT[a] takes the actor row and the previous-action embedding
    of fixed action a, the other joint actions of the same body motion the same row with
    `variant_logit_offset` (default CAMERA_VARIANT_LOGIT_OFFSET) added to its bias and that
    motion's embedding; the camera-offset input (unless `fixed` reads it: a model trained with
    random pans) and, with `camera_inputs`, the camera policy's inputs (unless `fixed` reads them)
    start unread (their GRU input weights zero). So, fed the same frames (and poses) and the joint counterparts of the
    same previous actions, it has the fixed network's recurrent state and value, and its logits
    of the FIXED_TO_JOINT actions are the fixed network's."""
    _check_start(fixed)
    joint = _warm_started(fixed, NavNetConfig(**{**asdict(fixed.config), "camera": "joint",
                                                 "num_actions": ACTION_SPACES["joint"],
                                                 "camera_offsets": offset_bins("joint"),
                                                 "camera_inputs": camera_inputs}))
    for j, (nav, _) in enumerate(JOINT_ACTIONS):
        source = int(nav)  # the fixed-camera action of the same body motion (actions.simulator_action)
        variant = FIXED_TO_JOINT[nav] != j
        joint.actor.weight[j] = fixed.actor.weight[source]
        joint.actor.bias[j] = fixed.actor.bias[source] + (variant_logit_offset if variant else 0.0)
        joint.action_embed.weight[j] = fixed.action_embed.weight[source]
    return joint


@torch.no_grad()
def fixed_from_fixed(fixed: NavNet, camera_offsets: bool = False, camera_inputs: bool = False) -> NavNet:
    """The fixed-camera network `fixed`, reading the camera's offset from the body (`camera_offsets`:
    the start of a run with random pans, `train-nav --random-pan`) and the camera policy's inputs
    (`camera_inputs`) too, those it does not read yet unread at first (their GRU input weights
    zero): the start of a fixed-camera run with `--init-from`. Fed the same frames it acts as
    `fixed`; with neither input added it is a copy (a run that trains `fixed` on)."""
    _check_start(fixed)
    c = fixed.config
    net = _warm_started(fixed, replace(c, camera_offsets=offset_bins("joint") if camera_offsets else c.camera_offsets,
                                       camera_inputs=camera_inputs or c.camera_inputs))
    net.actor.load_state_dict(fixed.actor.state_dict())
    net.action_embed.load_state_dict(fixed.action_embed.state_dict())
    return net
