"""``trainer.precision: auto``: bf16 autocast only where the hardware runs it fast, else full precision.

On a CPU without bf16 matrix instructions (no AMX, no AVX512-BF16: most laptops and many servers) bf16
autocast is emulated and a demo training step takes twice as long as in float32 (docs/performance.md), so
the demo scale asks for ``auto`` and geoloc-train, make demo and the benchmarks resolve it here.
"""

from __future__ import annotations

AUTO = "auto"


def bf16_available() -> bool:
    """Whether bf16 autocast runs fast here: a GPU with bf16, or a CPU with AMX or AVX512-BF16 instructions."""
    import torch

    if torch.cuda.is_available():
        return bool(torch.cuda.is_bf16_supported())
    cpu = getattr(torch, "cpu", None)
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    return any(bool(getattr(cpu, name, lambda: False)()) for name in checks)


def choose_precision(setting: object) -> str:
    """``auto`` (or null) -> ``bf16-mixed`` where bf16 runs fast (``bf16_available``), else ``32-true``; any other
    Lightning precision as given."""
    if setting in (None, "", AUTO):
        return "bf16-mixed" if bf16_available() else "32-true"
    return str(setting)
