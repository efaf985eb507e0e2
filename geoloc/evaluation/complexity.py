"""Complexity of a model: parameters, size, forward time per query and peak memory (the paper's Table).

``measure_complexity`` times what answering one query costs: the panorama embedding and the map
embedding of one location (``embed_panorama`` + ``embed_map``), in eval mode without gradients.
- time: the median over ``repeats`` timed forwards after ``warmup`` untimed ones, divided by the batch
  size (the published script divided by its batch of 24; the paper's table is at batch 1); ``min_ms``
  beside it is steadier on a shared machine;
- peak memory: on CUDA ``torch.cuda.max_memory_allocated`` during one forward (weights included, as the
  published script read it); on CPU the model's tensors plus the peak of the allocations the forward
  makes, from the profiler's memory events (torch has no CPU ``max_memory_allocated``).
  ``peak_memory_per_query_mb`` divides it by the batch size, as the published script did (it measured
  at batch 24, which is how its "memory" can be smaller than the model).
Sizes are in MiB: ``size_mb`` the state bytes, ``cuda_size_mb`` the paper's measure (CUDA memory after
``model.to``), measured on CUDA and modelled elsewhere (``geoloc.models.parameters``).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Mapping

import torch
from torch import nn

from geoloc.models.parameters import MIB, cuda_size_mb, model_size_mb, module_tensor_bytes, parameter_count

MAP_KEYS = ("points", "labels", "xyz")


def _forward(model: nn.Module, inputs: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    pano = model.embed_panorama(inputs["panorama"])
    extra = {k: inputs.get(k) for k in MAP_KEYS} if getattr(model, "uses_points", False) else {}
    return pano, model.embed_map(inputs["tile"], **extra)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _cpu_forward_peak_bytes(model: nn.Module, inputs: Mapping[str, torch.Tensor]) -> int:
    """Peak of the bytes a forward allocates on the CPU (running sum of the profiler's memory events)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], profile_memory=True) as prof:
        _forward(model, inputs)
    events = sorted(
        (e.start_ns(), e.nbytes())
        for e in prof.profiler.kineto_results.events()
        if e.name() == "[memory]" and e.device_type() == torch.autograd.DeviceType.CPU
    )
    running = peak = 0
    for _, nbytes in events:
        running += nbytes
        peak = max(peak, running)
    return peak


def measure_complexity(
    model: nn.Module,
    example_inputs: Mapping[str, torch.Tensor],
    device: str | torch.device,
    warmup: int = 5,
    repeats: int = 20,
) -> dict[str, float | int | str]:
    """Parameters, sizes (MiB), median forward time per query (ms) and peak memory (MiB) on ``device``.

    ``example_inputs``: the batch keys of docs/architecture.md without the view axis -- ``panorama``
    (B, 3, Hp, Wp), ``tile`` (B, 3, S, S) and, for models with points, ``points``, ``labels``, ``xyz``
    (B, N, ...). The model is moved to ``device`` and left there, in eval mode.
    """
    device = torch.device(device)
    model.eval()
    on_cpu = all(t.device.type == "cpu" for t in [*model.parameters(), *model.buffers()])
    if device.type == "cuda" and on_cpu:  # measure what model.to allocates, as the paper did
        torch.cuda.empty_cache()
        before = torch.cuda.memory_allocated(device)
        model.to(device)
        _sync(device)
        model_bytes = torch.cuda.memory_allocated(device) - before
        cuda_mb = model_bytes / MIB
    else:
        model.to(device)
        model_bytes = sum(module_tensor_bytes(model))
        cuda_mb = cuda_size_mb(model)
    inputs = {k: v.to(device) for k, v in example_inputs.items() if torch.is_tensor(v)}
    batch = int(inputs["panorama"].shape[0])
    times = []
    with torch.inference_mode():
        for i in range(warmup + repeats):
            _sync(device)
            start = time.perf_counter()
            _forward(model, inputs)
            _sync(device)
            if i >= warmup:
                times.append(time.perf_counter() - start)
        if device.type == "cuda":
            resident = torch.cuda.memory_allocated(device)
            torch.cuda.reset_peak_memory_stats(device)
            _forward(model, inputs)
            _sync(device)
            peak = torch.cuda.max_memory_allocated(device)
            activation = peak - resident
        else:
            activation = _cpu_forward_peak_bytes(model, inputs)
            peak = model_bytes + sum(v.numel() * v.element_size() for v in inputs.values()) + activation
    batch_ms = statistics.median(times) * 1000.0
    return {
        "params": parameter_count(model),
        "size_mb": round(model_size_mb(model), 2),
        "cuda_size_mb": round(cuda_mb, 2),
        "median_ms": batch_ms / batch,
        "min_ms": min(times) * 1000.0 / batch,
        "batch_ms": batch_ms,
        "peak_memory_mb": peak / MIB,
        "peak_memory_per_query_mb": peak / MIB / batch,
        "activation_memory_mb": activation / MIB,
        "batch_size": batch,
        "device": str(device),
    }
