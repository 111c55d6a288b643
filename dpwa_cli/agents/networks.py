"""The small MLPs every agent uses, initialised from an explicit generator, plus a numpy forward.

All policies are ``state_dim -> [hidden ReLU] -> n_actions`` MLPs (392 -> 100 -> 300 in the paper;
the sizes come from the env's spaces) stored with ``nn.Sequential`` keys (``0.weight``,
``0.bias``, ``2.weight``, ``2.bias``), so a supervised policy loads into the PPO actor and any
agent's checkpoint loads into :func:`greedy_policy`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import nn

from dpwa_cli.errors import DpwaError
from dpwa_cli.seeding import torch_generator

__all__ = ["greedy_policy", "init_linear_", "mlp", "numpy_forward", "numpy_weights", "policy_net"]


def init_linear_(weight: torch.Tensor, bias: torch.Tensor, generator: torch.Generator) -> None:
    """PyTorch's default ``nn.Linear`` initialisation, drawn from ``generator`` (not the global RNG)."""
    with torch.no_grad():
        nn.init.kaiming_uniform_(weight, a=math.sqrt(5), generator=generator)
        bound = 1.0 / math.sqrt(weight.shape[1])
        nn.init.uniform_(bias, -bound, bound, generator=generator)


def mlp(sizes: Sequence[int], generator: torch.Generator) -> nn.Sequential:
    """``Linear, ReLU, Linear, ...`` with ``len(sizes) - 1`` linear layers (no output activation)."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        # skip_init: build without touching the global RNG, then initialise from `generator`
        linear = torch.nn.utils.skip_init(nn.Linear, n_in, n_out)
        init_linear_(linear.weight, linear.bias, generator)
        layers.append(linear)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def numpy_weights(state_dict: Mapping[str, torch.Tensor]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W^T, b) numpy pairs per linear layer; views when the tensors are contiguous CPU float32."""
    keys = sorted({k.rsplit(".", 1)[0] for k in state_dict}, key=int)
    return [
        (state_dict[f"{k}.weight"].detach().numpy().T, state_dict[f"{k}.bias"].detach().numpy())
        for k in keys
    ]


def numpy_forward(weights: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """Forward one state (or a batch) through ReLU MLP ``weights``; ~10x faster than torch for one row."""
    h = x.astype(np.float32)
    for i, (w_t, b) in enumerate(weights):
        h = h @ w_t + b
        if i < len(weights) - 1:
            np.maximum(h, 0.0, out=h)
    return h


def policy_net(state_dict: Mapping[str, torch.Tensor], source: str,
               dims: tuple[int, int] | None = None) -> nn.Sequential:
    """Rebuild the MLP a policy ``state_dict`` describes; DpwaError naming ``source`` if it is not
    one, or if its (input, output) sizes are not ``dims``."""
    try:
        keys = sorted({k.rsplit(".", 1)[0] for k in state_dict}, key=int)
        sizes = [state_dict[f"{keys[0]}.weight"].shape[1]]
        sizes += [state_dict[f"{k}.weight"].shape[0] for k in keys]
        net = mlp(sizes, torch_generator(0))
        net.load_state_dict(state_dict)
    except (KeyError, ValueError, IndexError, RuntimeError, AttributeError) as err:
        raise DpwaError(f"{source}: not a policy state_dict ({err})") from None
    if dims is not None and (sizes[0], sizes[-1]) != tuple(dims):
        raise DpwaError(f"{source}: expected a {dims[0]}->{dims[1]} policy, got {sizes}")
    return net


def greedy_policy(state_dict: Mapping[str, torch.Tensor], source: str = "policy"):
    """``obs -> argmax`` over the outputs (Q-values or logits) of a policy ``state_dict``."""
    weights = numpy_weights(policy_net(state_dict, source).state_dict())

    def act(obs: np.ndarray) -> int:
        return int(numpy_forward(weights, obs).argmax())

    return act
