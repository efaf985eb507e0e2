"""Parameter counts per branch and model size, as ``geoloc-summary`` and the complexity table report them.

Two sizes, both in MiB (2^20 bytes):
- ``model_size_mb``: the bytes of the model's state (parameters and persistent buffers, i.e. what
  ``state_dict`` saves). ``geoloc-summary`` reports this one.
- ``cuda_size_mb``: what ``torch.cuda.memory_allocated()`` reads right after ``model.to("cuda")`` -- the
  paper's "Size (MB)" (its evaluation script prints exactly that). It is the same tensors plus the CUDA
  caching allocator's rounding, which ``cuda_allocated_bytes`` models, so it can be computed without a
  GPU; on a GPU the complexity benchmark also measures it.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn

MIB = 1 << 20
BRANCHES = ("panorama", "tile", "point", "fusion")

# PyTorch's CUDA caching allocator at its default settings (c10/cuda/CUDACachingAllocator.cpp).
MIN_BLOCK = 512  # every request is rounded up to a multiple of this
SMALL_SIZE = 1 << 20  # requests up to 1 MiB come from the small pool
SMALL_SEGMENT = 2 << 20  # ... in 2 MiB segments
LARGE_SEGMENT = 20 << 20  # larger requests below 10 MiB get 20 MiB segments
MIN_LARGE_ALLOC = 10 << 20
ROUND_LARGE = 2 << 20  # requests of 10 MiB and more: segments rounded up to 2 MiB


def parameter_count(module: nn.Module | None) -> int:
    """Number of parameters of ``module`` (0 for None)."""
    return 0 if module is None else sum(p.numel() for p in module.parameters())


def state_bytes(model: nn.Module) -> int:
    """Bytes of the parameters and persistent buffers (what ``state_dict`` saves)."""
    return sum(t.numel() * t.element_size() for t in model.state_dict().values() if torch.is_tensor(t))


def model_size_mb(model: nn.Module) -> float:
    """``state_bytes`` in MiB."""
    return state_bytes(model) / MIB


def module_tensor_bytes(module: nn.Module, seen: set[int] | None = None, persistent_only: bool = False) -> list[int]:
    """Bytes of every parameter and buffer in the order ``module.to(device)`` moves them.

    ``Module._apply`` visits the children first (in registration order), then the module's own
    parameters, then its buffers; a tensor shared by two modules moves once (``seen``).
    """
    seen = set() if seen is None else seen
    out: list[int] = []
    for child in module.children():
        out += module_tensor_bytes(child, seen, persistent_only)
    tensors = list(module._parameters.values())
    tensors += [b for name, b in module._buffers.items()
                if not (persistent_only and name in module._non_persistent_buffers_set)]
    for tensor in tensors:
        if tensor is not None and id(tensor) not in seen:
            seen.add(id(tensor))
            out.append(tensor.numel() * tensor.element_size())
    return out


def cuda_allocated_bytes(sizes: Iterable[int]) -> int:
    """``torch.cuda.memory_allocated()`` after allocating tensors of ``sizes`` bytes in order, none freed.

    Requests are rounded up to 512 B; up to 1 MiB they are carved from 2 MiB segments, larger ones from
    20 MiB segments (below 10 MiB) or from segments rounded up to 2 MiB, best fit among the free tails.
    A large block is split only when more than 1 MiB would remain; otherwise the remainder is allocated
    with it and counts.
    """
    allocated = 0
    small_tails: list[int] = []
    large_tails: list[int] = []
    for size in sizes:
        request = max(MIN_BLOCK, -(-size // MIN_BLOCK) * MIN_BLOCK)
        if request <= SMALL_SIZE:
            fits = [i for i, tail in enumerate(small_tails) if tail >= request]
            if fits:
                small_tails[min(fits, key=small_tails.__getitem__)] -= request
            else:
                small_tails.append(SMALL_SEGMENT - request)
            allocated += request
            continue
        fits = [i for i, tail in enumerate(large_tails) if tail >= request]
        if fits:
            block = large_tails.pop(min(fits, key=large_tails.__getitem__))
        elif request < MIN_LARGE_ALLOC:
            block = LARGE_SEGMENT
        else:
            block = -(-request // ROUND_LARGE) * ROUND_LARGE
        if block - request > SMALL_SIZE:
            large_tails.append(block - request)
            allocated += request
        else:
            allocated += block
    return allocated


def cuda_size_mb(model: nn.Module) -> float:
    """The paper's model size: CUDA memory allocated by ``model.to("cuda")``, in MiB, without a GPU."""
    return cuda_allocated_bytes(module_tensor_bytes(model)) / MIB


def summarize(model: nn.Module) -> dict[str, int | float]:
    """{panorama, tile, point, fusion, total, size_mb} of a GeolocModel."""
    counts = dict(model.branch_parameters())
    out: dict[str, int | float] = {branch: int(counts.get(branch, 0)) for branch in BRANCHES}
    out["total"] = parameter_count(model)
    out["size_mb"] = round(model_size_mb(model), 2)
    return out
